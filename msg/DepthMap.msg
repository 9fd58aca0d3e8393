# A finished depth map of one reference keyframe (depth_node output).
Header header
uint32 keyframe_id
# T_world_camera of the reference view (optical frame).
geometry_msgs/Pose pose
sensor_msgs/CameraInfo camera_info
# 32FC1, metres along the optical axis, NaN where there is no depth.
sensor_msgs/Image depth
# 32FC1, depth variance in m^2.
sensor_msgs/Image variance
# The reference image.
sensor_msgs/Image image
# mono8 bit field per pixel, see the constants below.
sensor_msgs/Image flags
uint32[] source_ids

uint8 FLAG_CONVERGED=1
uint8 FLAG_INTERPOLATED=2
