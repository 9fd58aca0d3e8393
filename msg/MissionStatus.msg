# The planner's states (planner/status; C++ and Python share these names).
string STATE_WAITING=waiting
string STATE_FLYING=flying
string STATE_EXPLORING=exploring
string STATE_INSPECTING=inspecting
string STATE_DONE=done
string STATE_FAILED=failed
Header header
# State of the mission or node: one of the STATE_ constants for the planner; the simulator
# and the monitor use their own ("idle", "flying", "hovering", "collided", "ok", ...).
string state
float32 explored_fraction
float32 path_length_m
float32 flight_time_s
uint32 keyframes
uint32 surfels
string message
