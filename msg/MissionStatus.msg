# The states of planner/status, sim/status and monitor/status (C++ and Python share these
# names; the nodes and the supervisor match them through these constants only).
# The planner: waiting for a first pose, flying (a baseline's path), exploring, inspecting,
# done, failed.
string STATE_WAITING=waiting
string STATE_FLYING=flying
string STATE_EXPLORING=exploring
string STATE_INSPECTING=inspecting
string STATE_DONE=done
string STATE_FAILED=failed
# The simulator: flying along a trajectory, hovering at its end, paused by the lockstep gate,
# failed after a collision (STATE_FLYING, STATE_HOVERING, STATE_PAUSED, STATE_FAILED).
string STATE_HOVERING=hovering
string STATE_PAUSED=paused
# The pipeline monitor: waiting for a first keyframe, then running (STATE_WAITING,
# STATE_RUNNING).
string STATE_RUNNING=running
# header.stamp: the sim time the status describes; the planner's done: that of the pose at which
# it decided (the simulator's lockstep/hold_after_done_s counts from it).
Header header
# One of the STATE_ constants above, of the publishing node's set.
string state
float32 explored_fraction
float32 path_length_m
float32 flight_time_s
uint32 keyframes
uint32 surfels
string message
