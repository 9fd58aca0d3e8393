#!/usr/bin/python3
"""rostest: the mav_simulator contract on the small scene. Checks the stereo images,
camera_info (consistent with a 90 degree camera and the 0.11 m baseline), ground-truth
depth, odometry and tf; that a trajectory outside the bounding box is rejected (the
vehicle holds); that a short trajectory arrives at its goal within the speed limit; and
that lockstep pauses sim time while keyframes are not acknowledged on depth/ack; and that
flying into the house is reported as a collision (mission failed) without passing the wall;
and that a missing or malformed scene or URDF stops the node with exit code 1.

The flight checks share one simulator and build on each other (hover at the start, fly to
the goal, pause, collide), so they are the steps of one test, in that order, not tests that
would depend on running in name order."""
import math
import os
import struct
import subprocess
import sys
import tempfile
import unittest

import roslib.packages

import rospy
import rostest
import tf2_ros
from geometry_msgs.msg import Transform, Twist
from nav_msgs.msg import Odometry
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import CameraInfo, Image
from std_msgs.msg import UInt32
from trajectory_msgs.msg import MultiDOFJointTrajectory, MultiDOFJointTrajectoryPoint

from status_wait import counter, messages_received, wait_for
from active_mvs.msg import Keyframe, MissionStatus

SIMULATOR = "/mav_simulator"  # its node name in simulator.test
WIDTH, HEIGHT = 376, 240
START = (0.0, -6.0, 1.5)  # scenes/small.yaml start_pose
GOAL = (0.5, -5.0, 2.0)


def trajectory(points):
    msg = MultiDOFJointTrajectory()
    for x, y, z, yaw in points:
        t = Transform()
        t.translation.x, t.translation.y, t.translation.z = x, y, z
        t.rotation.z, t.rotation.w = math.sin(0.5 * yaw), math.cos(0.5 * yaw)
        msg.points.append(MultiDOFJointTrajectoryPoint(transforms=[t], velocities=[], accelerations=[]))
    return msg


class SimulatorTest(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        cls.last = {}
        cls.odometry = []
        cls.clock = [None]
        cls.statuses = []
        for topic, kind in [("stereo/left/image_raw", Image), ("stereo/right/image_raw", Image),
                            ("stereo/left/camera_info", CameraInfo),
                            ("stereo/right/camera_info", CameraInfo),
                            ("ground_truth/depth", Image)]:
            rospy.Subscriber(topic, kind, cls.store(topic), queue_size=2)
        rospy.Subscriber("ground_truth/odometry", Odometry, cls.odometry.append, queue_size=1000)
        rospy.Subscriber("/clock", Clock, lambda m: cls.clock.__setitem__(0, m.clock), queue_size=10)
        rospy.Subscriber("sim/status", MissionStatus, cls.statuses.append, queue_size=100)
        cls.traj_pub = rospy.Publisher("command/trajectory", MultiDOFJointTrajectory, queue_size=2)
        cls.keyframe_pub = rospy.Publisher("slam/keyframe", Keyframe, queue_size=10)
        cls.ack_pub = rospy.Publisher("depth/ack", UInt32, queue_size=10)
        cls.tf_buffer = tf2_ros.Buffer()
        cls.tf_listener = tf2_ros.TransformListener(cls.tf_buffer)

    @classmethod
    def store(cls, topic):
        return lambda msg: cls.last.__setitem__(topic, msg)

    def position(self):
        p = self.odometry[-1].pose.pose.position
        return (p.x, p.y, p.z)

    def test_flight_steps_in_order(self):
        self.check_sensors()
        self.check_rejects_a_trajectory_outside_the_box()
        self.check_flies_to_the_goal()
        self.check_lockstep_pauses_sim_time()
        self.check_collision_fails_the_mission()

    def check_sensors(self):
        topics = ["stereo/left/image_raw", "stereo/right/image_raw", "stereo/left/camera_info",
                  "stereo/right/camera_info", "ground_truth/depth"]
        self.assertTrue(wait_for(lambda: all(t in self.last for t in topics) and self.odometry, 40.0),
                        "missing: %s" % [t for t in topics if t not in self.last])
        left, right = self.last["stereo/left/image_raw"], self.last["stereo/right/image_raw"]
        for img in (left, right):
            self.assertEqual((img.width, img.height, img.encoding), (WIDTH, HEIGHT, "mono8"))
            self.assertEqual(len(img.data), WIDTH * HEIGHT)
            self.assertGreater(len(set(img.data[::97])), 10, "image has no texture")
        self.assertEqual(left.header.frame_id, "camera_left_optical")
        self.assertEqual(right.header.frame_id, "camera_right_optical")
        info_l, info_r = self.last["stereo/left/camera_info"], self.last["stereo/right/camera_info"]
        for info in (info_l, info_r):
            self.assertEqual((info.width, info.height), (WIDTH, HEIGHT))
            self.assertAlmostEqual(info.K[0], 0.5 * WIDTH, places=6)  # 90 degree hfov
            self.assertAlmostEqual(info.K[4], info.K[0], places=6)    # square pixels
            self.assertAlmostEqual(info.K[2], 0.5 * (WIDTH - 1), places=6)
        self.assertAlmostEqual(info_r.P[3], -info_r.K[0] * 0.11, places=6)
        depth = self.last["ground_truth/depth"]
        self.assertEqual((depth.width, depth.height, depth.encoding), (WIDTH, HEIGHT, "32FC1"))
        values = struct.unpack("<%df" % (WIDTH * HEIGHT), bytes(depth.data))
        centre = values[(HEIGHT // 2) * WIDTH + WIDTH // 2]
        # The house front (y = -2) seen from y = -6 along +y: about 4 m away.
        self.assertTrue(2.0 < centre < 6.0, "centre depth %f" % centre)
        # Hovering at the start pose.
        p = self.position()
        self.assertLess(math.dist(p, START), 0.05, "odometry %s" % (p,))
        self.assertEqual(self.odometry[-1].header.frame_id, "world")
        self.assertEqual(self.odometry[-1].child_frame_id, "base_link")
        # tf: world -> camera_left_optical, the optical axis along +y and 5 degrees down.
        tf = self.tf_buffer.lookup_transform("world", "camera_left_optical", rospy.Time(0),
                                             rospy.Duration(10.0))
        q = tf.transform.rotation
        # Third column of the rotation matrix (the optical z axis in world).
        zx = 2 * (q.x * q.z + q.w * q.y)
        zy = 2 * (q.y * q.z - q.w * q.x)
        zz = 1 - 2 * (q.x * q.x + q.y * q.y)
        self.assertGreater(zy, 0.99)
        self.assertAlmostEqual(math.asin(-zz), math.radians(5.0), places=2)
        self.assertAlmostEqual(zx, 0.0, places=2)

    def check_rejects_a_trajectory_outside_the_box(self):
        self.assertTrue(wait_for(lambda: self.traj_pub.get_num_connections() > 0, 10.0))
        self.traj_pub.publish(trajectory([(0.0, -5.0, 2.0, 1.57), (100.0, -5.0, 2.0, 1.57)]))
        self.assertTrue(wait_for(lambda: self.statuses and
                                 "trajectories_rejected=1" in self.statuses[-1].message, 20.0),
                        self.statuses[-1].message if self.statuses else "no status")
        self.assertIn("outside the bounding box", self.statuses[-1].message)
        t0 = self.odometry[-1].header.stamp
        self.assertTrue(wait_for(lambda: (self.odometry[-1].header.stamp - t0).to_sec() > 1.0, 20.0))
        self.assertLess(math.dist(self.position(), START), 0.05)

    def check_flies_to_the_goal(self):
        n0 = len(self.odometry)
        self.traj_pub.publish(trajectory([GOAL + (math.pi / 2,)]))

        def arrived():
            o = self.odometry[-1]
            v = o.twist.twist.linear
            return math.dist(self.position(), GOAL) < 0.05 and math.hypot(v.x, v.y, v.z) < 0.05
        self.assertTrue(wait_for(arrived, 45.0), "at %s" % (self.position(),))
        speeds = [math.hypot(o.twist.twist.linear.x, o.twist.twist.linear.y, o.twist.twist.linear.z)
                  for o in self.odometry[n0:]]
        self.assertGreater(max(speeds), 0.3)
        self.assertLess(max(speeds), 0.5 * 1.05)
        self.assertTrue(wait_for(lambda: self.statuses[-1].state == MissionStatus.STATE_HOVERING, 10.0),
                        self.statuses[-1].state)
        self.assertIn("trajectories_accepted=1", self.statuses[-1].message)

    def check_lockstep_pauses_sim_time(self):
        self.assertTrue(wait_for(lambda: self.keyframe_pub.get_num_connections() > 0 and
                                 self.ack_pub.get_num_connections() > 0, 10.0))
        n0 = len(self.statuses)
        for i in (0, 1):
            kf = Keyframe(id=i)
            kf.pose.orientation.w = 1.0
            self.keyframe_pub.publish(kf)
        self.assertTrue(wait_for(lambda: any(s.state == MissionStatus.STATE_PAUSED for s in self.statuses[n0:]), 10.0),
                        self.statuses[-1].state)
        paused = next(s for s in self.statuses[n0:] if s.state == MissionStatus.STATE_PAUSED)
        self.assertEqual(counter(paused.message, "lockstep_pending"), 2)
        paused_at = paused.header.stamp  # the sim time of the tick it stopped after
        # The clock of that tick has come: the simulator is in its wait now.
        self.assertTrue(wait_for(lambda: self.clock[0] is not None and self.clock[0] >= paused_at,
                                 10.0))
        # An ack of an id nobody published (issue 15: it used to acknowledge every id below
        # it, switching lockstep off) releases nothing. Once the simulator has read it, the
        # ack of keyframe 0 comes after it in its queue; that one alone lets it go on
        # (max_keyframes_behind 1) with keyframe 1 still pending.
        received = messages_received(SIMULATOR, "/depth/ack")
        self.ack_pub.publish(UInt32(data=0xFFFFFFFF))
        self.assertTrue(wait_for(lambda: messages_received(SIMULATOR, "/depth/ack") > received,
                                 10.0))
        self.ack_pub.publish(UInt32(data=0))
        self.assertTrue(wait_for(lambda: self.clock[0] is not None and
                                 (self.clock[0] - paused_at).to_sec() > 0.5, 20.0),
                        "sim time did not resume after depth/ack")
        self.assertTrue(wait_for(lambda: self.statuses[-1].header.stamp > paused_at, 10.0))
        # What the simulator reported itself: no status after the pause while both keyframes
        # were pending (it would have one had it stepped on), one wait for the pause, and
        # keyframe 1 still pending: neither ack covered it.
        later = [s for s in self.statuses[n0:] if s.header.stamp > paused_at]
        self.assertTrue(later)
        for s in later:
            self.assertEqual(counter(s.message, "lockstep_pending"), 1, s.message)
            self.assertEqual(counter(s.message, "lockstep_unmatched_acks"), 1, s.message)
            self.assertEqual(counter(s.message, "lockstep_waits"),
                             counter(paused.message, "lockstep_waits"), s.message)
        n1 = len(self.statuses)
        self.ack_pub.publish(UInt32(data=1))
        self.assertTrue(wait_for(lambda: any(counter(s.message, "lockstep_pending") == 0
                                             for s in self.statuses[n1:]), 10.0),
                        self.statuses[-1].message)

    def check_collision_fails_the_mission(self):
        # Through the house front (y = -2): the vehicle stops at the wall, the mission fails.
        self.traj_pub.publish(trajectory([(0.5, 1.0, 2.0, math.pi / 2)]))
        self.assertTrue(wait_for(lambda: self.statuses[-1].state == "failed", 45.0),
                        "%s at %s" % (self.statuses[-1].state, self.position()))
        self.assertIn("collision with the scene", self.statuses[-1].message)
        t0 = self.odometry[-1].header.stamp
        self.assertTrue(wait_for(lambda: (self.odometry[-1].header.stamp - t0).to_sec() > 2.0, 20.0))
        max_y = max(o.pose.pose.position.y for o in self.odometry)
        self.assertLess(max_y, -2.0 - 0.25, "the vehicle went into the wall")

    def test_bad_scene_or_vehicle_exits_non_zero(self):
        node = roslib.packages.find_node("active_mvs", "mav_simulator_node")[0]
        urdf = rospy.get_param("/mav_simulator/urdf")
        with tempfile.TemporaryDirectory() as tmp:
            bad_scene = os.path.join(tmp, "bad.yaml")
            with open(bad_scene, "w") as f:
                f.write("name: bad\nbounding_box: {min: [0, 0], max: [1, 1, 1]}\n")
            bad_urdf = os.path.join(tmp, "bad.urdf")
            with open(bad_urdf, "w") as f:
                f.write(open(urdf).read().replace('motor_time_constant="0.025"', ""))
            cases = [(os.path.join(tmp, "missing.yaml"), urdf, "missing.yaml"),
                     (bad_scene, urdf, "bounding_box.min"),
                     (bad_scene.replace("bad.yaml", "missing.yaml"), bad_urdf, "motor_time_constant")]
            for i, (scene, vehicle, expected) in enumerate(cases):
                # A node name of its own: the simulator under test keeps running.
                out = subprocess.run([node, "__name:=bad_simulator_%d" % i, "_scene:=" + scene,
                                      "_urdf:=" + vehicle], capture_output=True, text=True,
                                     timeout=60)
                self.assertEqual(out.returncode, 1, out.stdout + out.stderr)
                self.assertIn(expected, out.stdout + out.stderr)


if __name__ == "__main__":
    rospy.init_node("simulator_test")
    rostest.rosrun("active_mvs", "simulator_contract", SimulatorTest, sys.argv)
