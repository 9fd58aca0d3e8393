#!/usr/bin/python3
"""rostest: the same trajectory command and seed give bit-identical ground-truth poses in
two runs of mav_simulator in lockstep mode. The test plays the SLAM node: it answers every
image with slam/pose (lockstep/max_images_ahead = 1, so the simulator never renders ahead
of it) and sends the trajectory before it answers the image at 0.5 s; in lockstep the simulator
serves commands only right before an image tick the gate has let it step onto, so the
command takes effect at the 0.6 s tick in both runs however the processes are scheduled, once
the simulator has received it: the test answers the 0.5 s image only when the simulator's
own statistics (getBusStats) count the command as received. A seeded random force
disturbance is on, so the seed matters."""
import math
import os
import subprocess
import sys
import threading
import time
import unittest

import rospkg
import roslib.packages
import rospy
import rostest
from geometry_msgs.msg import PoseStamped, Transform
from nav_msgs.msg import Odometry
from sensor_msgs.msg import Image
from trajectory_msgs.msg import MultiDOFJointTrajectory, MultiDOFJointTrajectoryPoint

from status_wait import messages_received

END_S = 6.0
COMMAND_AT_S = 0.5


class Recorder:
    def __init__(self):
        self.lock = threading.Lock()
        self.simulator = None  # the node name of the run
        self.reset()
        self.odometry_sub = rospy.Subscriber("ground_truth/odometry", Odometry, self.on_odometry,
                                             queue_size=2000)
        rospy.Subscriber("stereo/left/image_raw", Image, self.on_image, queue_size=10)
        self.pose_pub = rospy.Publisher("slam/pose", PoseStamped, queue_size=10)
        self.traj_pub = rospy.Publisher("command/trajectory", MultiDOFJointTrajectory,
                                        queue_size=2)

    def reset(self):
        with self.lock:
            self.poses = []
            self.images = 0
            self.commanded = False
            self.connected = False

    def wait_for_connections(self):
        """The simulator starts its clock once our image subscription and slam/pose
        publication are connected, but a ROS connection is made per topic: under load the
        odometry subscription or the simulator's command/trajectory subscription may still
        be connecting when the first image arrives. The simulator waits for our answer to
        that image, so holding the answer until both are connected loses nothing."""
        deadline = time.time() + 20.0
        while time.time() < deadline:
            if (self.odometry_sub.get_num_connections() > 0
                    and self.traj_pub.get_num_connections() > 0):
                self.connected = True
                return
            time.sleep(0.01)

    def on_odometry(self, msg):
        p, q = msg.pose.pose.position, msg.pose.pose.orientation
        with self.lock:
            self.poses.append((msg.header.stamp.to_nsec(), p.x, p.y, p.z, q.w, q.x, q.y, q.z))

    def on_image(self, msg):
        if not self.connected:
            self.wait_for_connections()
        if msg.header.stamp.to_sec() >= COMMAND_AT_S - 1e-9 and not self.commanded:
            self.commanded = True
            t = Transform()
            t.translation.x, t.translation.y, t.translation.z = 0.8, -5.0, 2.2
            t.rotation.z, t.rotation.w = math.sin(0.5 * 1.2), math.cos(0.5 * 1.2)
            traj = MultiDOFJointTrajectory()
            traj.points.append(MultiDOFJointTrajectoryPoint(transforms=[t]))
            before = messages_received(self.simulator, "/command/trajectory")
            self.traj_pub.publish(traj)
            # The simulator waits for our slam/pose: answer once it has the command.
            deadline = time.time() + 20.0
            while (time.time() < deadline and not rospy.is_shutdown()
                   and messages_received(self.simulator, "/command/trajectory") <= before):
                time.sleep(0.005)
        with self.lock:
            self.images += 1
        self.pose_pub.publish(PoseStamped(header=msg.header))


class DeterminismTest(unittest.TestCase):
    def fly(self, recorder, run):
        pkg = rospkg.RosPack().get_path("active_mvs")
        node = roslib.packages.find_node("active_mvs", "mav_simulator_node")[0]
        recorder.reset()
        recorder.simulator = "/determinism_sim_%d" % run
        args = [node, "__name:=determinism_sim_%d" % run,
                "_scene:=" + os.path.join(pkg, "scenes", "small.yaml"),
                "_urdf:=" + os.path.join(pkg, "urdf", "hexacopter.urdf"),
                "_real_time_factor:=0.0", "_image_width_px:=188", "_image_height_px:=120",
                "_publish_depth:=false", "_seed:=5", "_disturbance_force_stddev_N:=0.2",
                "_lockstep/enabled:=true", "_lockstep/max_images_ahead:=1"]
        proc = subprocess.Popen(args, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        try:
            deadline = time.time() + 45.0
            while time.time() < deadline:
                with recorder.lock:
                    if recorder.poses and recorder.poses[-1][0] >= END_S * 1e9:
                        break
                self.assertIsNone(proc.poll(), "the simulator exited")
                time.sleep(0.05)
        finally:
            proc.terminate()
            proc.wait(timeout=20)
        # Let the closed connections go, so that the next run waits for its own: an old
        # connection still counted would let wait_for_connections pass at once.
        deadline = time.time() + 10.0
        while time.time() < deadline and (recorder.odometry_sub.get_num_connections() > 0 or
                                           recorder.traj_pub.get_num_connections() > 0 or
                                           recorder.pose_pub.get_num_connections() > 0):
            time.sleep(0.05)
        with recorder.lock:
            # From the command on (the odometry subscription may connect after the first
            # few messages; the simulator waits on every image from 0.1 s).
            poses = [p for p in recorder.poses if COMMAND_AT_S * 1e9 <= p[0] <= END_S * 1e9]
            self.assertTrue(recorder.connected, "odometry or command/trajectory never connected")
            self.assertTrue(recorder.commanded)
        expected = round((END_S - COMMAND_AT_S) * 100) + 1  # 100 Hz odometry
        self.assertEqual(len(poses), expected, "odometry messages lost")
        return poses

    def test_two_runs_are_bit_identical(self):
        recorder = Recorder()
        a = self.fly(recorder, 1)
        b = self.fly(recorder, 2)
        # It moved (the command was applied) ...
        self.assertGreater(math.dist(a[-1][1:4], a[0][1:4]), 0.3)
        # ... and both runs agree exactly, stamp by stamp.
        self.assertEqual(len(a), len(b))
        for pa, pb in zip(a, b):
            self.assertEqual(pa, pb)


if __name__ == "__main__":
    rospy.init_node("simulator_determinism_test")
    rostest.rosrun("active_mvs", "simulator_determinism", DeterminismTest, sys.argv)
