#!/bin/bash
# Records test/integration/data/depth_replay_small.bag, the keyframes that depth_replay.test
# feeds to depth_node: the simulator on the small scene at 256x160 px flies sideways past the
# house at 0.5 m/s from x = -3 to 3.5 (ground truth, no noise) and slam_node in ground-truth
# mode makes a keyframe every 8 frames (0.4 m). Run from a built workspace:
#   bash test/integration/data/record_depth_replay_bag.sh
# (takes ~30 s; the bag is small enough to keep in git).
set -euo pipefail
source "$(dirname "$0")/../../../scripts/env.sh"
amvs_source_devel
out="${AMVS_ROOT}/test/integration/data/depth_replay_small.bag"
export ROS_MASTER_URI=http://127.0.0.1:11399
roscore -p 11399 >/dev/null 2>&1 &
core=$!
trap 'kill $(jobs -p) 2>/dev/null || true; wait 2>/dev/null || true' EXIT
sleep 3
rosparam set /use_sim_time true
lib="${AMVS_WS}/devel/lib/active_mvs"
"${lib}/mav_simulator_node" __name:=mav_simulator _scene:="${AMVS_ROOT}/scenes/small.yaml" \
  _urdf:="${AMVS_ROOT}/urdf/hexacopter.urdf" _real_time_factor:=1.0 _image_width_px:=256 \
  _image_height_px:=160 _publish_depth:=false >/dev/null 2>&1 &
"${lib}/slam_node" __name:=slam_node _mode:=ground_truth _keyframe_interval:=8 >/dev/null 2>&1 &
sleep 2
/usr/bin/python3 - <<'PY'
import math, time, rospy
from geometry_msgs.msg import Transform
from trajectory_msgs.msg import MultiDOFJointTrajectory, MultiDOFJointTrajectoryPoint
rospy.init_node("record_commander")
pub = rospy.Publisher("command/trajectory", MultiDOFJointTrajectory, queue_size=1, latch=True)
traj = MultiDOFJointTrajectory()
for x in (-3.0, 3.5):
    t = Transform()
    t.translation.x, t.translation.y, t.translation.z = x, -6.5, 2.0
    t.rotation.z, t.rotation.w = math.sin(math.pi / 4), math.cos(math.pi / 4)  # face +y
    traj.points.append(MultiDOFJointTrajectoryPoint(transforms=[t]))
time.sleep(1.0)
pub.publish(traj)
time.sleep(9.0)  # at x = -3 and turning back before the first recorded keyframe
PY
rosbag record --lz4 -l 15 -O "${out}" slam/keyframe &
rec=$!
wait "${rec}"
echo "recorded ${out}"
rosbag info "${out}"
