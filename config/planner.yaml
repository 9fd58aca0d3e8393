# planner_node parameters. Only the paper's "Circular" baseline exists so far. The
# exploration box: ~bounding_box/{min,max}, or a scene YAML loaded under ~scene
# (mission.launch does that).
mode: circular
start_delay_s: 2.0         # sim s after the first slam/pose before the first command
goal_tolerance_m: 0.6      # done within this of the last waypoint
progress_window_m: 2.5
status_rate_hz: 1.0
circular:
  margin_m: 4.0            # rings keep this far inside the bounding box sides
  height_fractions: [0.25, 0.6]  # ring heights, fractions of the box height
  squareness: 4.0          # superellipse exponent (2: ellipse)
  spacing_m: 2.0           # waypoint spacing along a ring
