# A keyframe selected by slam_node: the reference image for depth estimation.
Header header
uint32 id
# T_world_camera, camera in the optical convention (z forward, x right, y down).
geometry_msgs/Pose pose
# Left image of the stereo pair.
sensor_msgs/Image image
sensor_msgs/CameraInfo camera_info
# Keyframes sharing map points with this one, and how many points each shares.
uint32[] covisible_ids
uint32[] covisible_weights
