# A scene from a Gazebo model folder (docs/simulator.md, "Gazebo model folders"): no
# bounding_box and no start_pose, so both default from the target's extent.
name: barn
ground: {size_m: 40, tile_m: 4, color: [0.45, 0.5, 0.35]}
meshes:
  - model: gazebo_models/barn    # its link pose puts it at x = 10; this moves it back
    position: [-10, 0, 0]
