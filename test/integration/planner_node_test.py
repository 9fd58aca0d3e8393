#!/usr/bin/python3
"""rostest of planner_node in circular mode: it waits for slam/pose, sends one trajectory of
rings inside the bounding box once start_delay_s of sim time has passed, follows the
vehicle along it (this test plays the vehicle by publishing slam/pose along the waypoints)
and says "done" on planner/status at the end; a NaN pose is rejected without harm. What
must not have happened yet (a command before start_delay_s, "done" halfway) is checked once
a status counts a NaN pose sent after the poses in question, not after a sleep."""
import math
import sys
import threading
import time
import unittest

import rospy
import rostest
from geometry_msgs.msg import PoseStamped
from rosgraph_msgs.msg import Clock
from active_mvs.msg import MissionStatus
from status_wait import clock_and_pose
from trajectory_msgs.msg import MultiDOFJointTrajectory

BOX_MIN = (-32.0, -28.0, 0.0)
BOX_MAX = (32.0, 28.0, 36.0)


class PlannerTest(unittest.TestCase):
    def setUp(self):
        self.lock = threading.Lock()
        self.trajectories = []
        self.statuses = []
        rospy.Subscriber("command/trajectory", MultiDOFJointTrajectory, self.on_traj)
        rospy.Subscriber("planner/status", MissionStatus, self.on_status)
        self.clock_pub = rospy.Publisher("/clock", Clock, queue_size=10)
        self.pose_pub = rospy.Publisher("slam/pose", PoseStamped, queue_size=100)
        self.t = 1.0

    def on_traj(self, msg):
        with self.lock:
            self.trajectories.append(msg)

    def on_status(self, msg):
        with self.lock:
            self.statuses.append(msg)

    def send_pose(self, x, y, z, nan=False):
        self.t += 0.1
        clock, pose = clock_and_pose(self.t, x, y, z, nan)
        self.clock_pub.publish(clock)
        self.pose_pub.publish(pose)

    def tick_until(self, cond, timeout=10.0):
        """Advances /clock alone (the vehicle stays put) until cond() holds: the status
        timer runs on sim time."""
        deadline = time.time() + timeout
        while time.time() < deadline:
            with self.lock:
                if cond():
                    return True
            self.t += 0.1
            self.clock_pub.publish(Clock(clock=rospy.Time.from_sec(self.t)))
            time.sleep(0.02)
        return False

    def wait_for(self, cond, timeout=10.0):
        deadline = time.time() + timeout
        while time.time() < deadline:
            with self.lock:
                if cond():
                    return True
            time.sleep(0.02)
        return False

    def test_circular_mission(self):
        deadline = time.time() + 20.0
        while time.time() < deadline and (self.pose_pub.get_num_connections() == 0 or
                                           self.clock_pub.get_num_connections() == 0):
            time.sleep(0.05)
        self.assertTrue(self.wait_for(lambda: self.statuses and self.statuses[-1].state == MissionStatus.STATE_WAITING))
        start = (4.0, -26.0, 2.0)
        self.send_pose(*start, nan=True)  # rejected, counted
        # start_delay_s = 2: nothing before 2 s of sim time after the first pose.
        for _ in range(10):
            self.send_pose(*start)
            time.sleep(0.02)
        # A NaN pose last: once a status counts it, the node has handled the poses before it
        # (one connection, one callback queue), and a command sent for them would have come.
        self.send_pose(*start, nan=True)
        self.assertTrue(self.tick_until(lambda: self.statuses and
                                        "rejected poses 2" in self.statuses[-1].message))
        with self.lock:
            self.assertEqual(self.statuses[-1].state, MissionStatus.STATE_WAITING)
            self.assertEqual(self.trajectories, [], "commanded before start_delay_s")
        for _ in range(20):
            self.send_pose(*start)
            time.sleep(0.02)
        self.assertTrue(self.wait_for(lambda: self.trajectories), "no trajectory")
        traj = self.trajectories[0]
        pts = [p.transforms[0].translation for p in traj.points]
        self.assertGreater(len(pts), 100)
        for p in pts:
            for v, lo, hi in zip((p.x, p.y, p.z), BOX_MIN, BOX_MAX):
                self.assertTrue(lo < v < hi, "waypoint outside the box: %s" % p)
        heights = sorted(set(round(p.z, 6) for p in pts))
        self.assertEqual(heights, [9.0, 21.6])
        self.assertTrue(self.wait_for(lambda: self.statuses[-1].state == MissionStatus.STATE_FLYING))
        self.assertGreater(self.statuses[-1].path_length_m, 300.0)
        # Halfway along, not done; at the end of the second ring, done.
        for p in pts[: len(pts) // 2]:
            self.send_pose(p.x, p.y, p.z)
            time.sleep(0.003)
        p = pts[len(pts) // 2 - 1]
        self.send_pose(p.x, p.y, p.z, nan=True)  # handled after the poses before it
        self.assertTrue(self.tick_until(lambda: "rejected poses 3" in self.statuses[-1].message))
        with self.lock:
            self.assertEqual(self.statuses[-1].state, MissionStatus.STATE_FLYING)
        for p in pts[len(pts) // 2:]:
            self.send_pose(p.x, p.y, p.z)
            time.sleep(0.003)
        self.assertTrue(self.wait_for(lambda: self.statuses[-1].state == "done"),
                        "not done: %s" % self.statuses[-1])
        self.assertGreater(self.statuses[-1].flight_time_s, 0.0)
        with self.lock:
            self.assertEqual(len(self.trajectories), 1)


if __name__ == "__main__":
    rospy.init_node("planner_node_test")
    rostest.rosrun("active_mvs", "planner_node_circular", PlannerTest, sys.argv)
