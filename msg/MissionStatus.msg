Header header
# State of the mission or node, e.g. "idle", "exploring", "done", "failed".
string state
float32 explored_fraction
float32 path_length_m
float32 flight_time_s
uint32 keyframes
uint32 surfels
string message
