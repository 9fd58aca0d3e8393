# A reference view planned for a target surface point (PAPER.md section V.C).
uint32 segment
# T_world_camera of the planned reference view (optical frame).
geometry_msgs/Pose reference_view
geometry_msgs/Point target
geometry_msgs/Vector3 normal
