# planner_node's answer to slam/pose, for the simulator's lockstep with the planner
# (mav_simulator lockstep/max_planner_images_behind, docs/simulator.md): every slam/pose up to
# `stamp` has been processed, and by then `trajectories` command/trajectory messages had
# been published in all. stamp 0: the planner is connected to slam/pose and ready.
time stamp
uint32 trajectories
