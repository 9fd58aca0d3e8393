# Updated keyframe poses (T_world_camera), published after every bundle adjustment or loop closure.
Header header
uint32[] ids
geometry_msgs/Pose[] poses
bool loop_closure
