#!/usr/bin/python3
"""rostest: planner_node ends in its failed state with a message that says why, and commands
nothing it should not. circular: the box (6 x 6 x 4 m) less the 4 m margin leaves no ring, so
the first plan fails: `failed`, the message names the margin and the semi-axes, no trajectory.
ours: the map stays empty (no depth map ever reaches volumetric_node), so after the one
look-around allowed nothing is known: `failed`, "the depth maps build no map". In both, the
state stays failed while poses keep coming (the node handles them: a NaN pose sent after the
failure is counted in the failed status)."""
import sys
import threading
import time
import unittest

import rospy
import rostest
from geometry_msgs.msg import PoseStamped
from rosgraph_msgs.msg import Clock
from trajectory_msgs.msg import MultiDOFJointTrajectory

from active_mvs.msg import MissionStatus
from status_wait import clock_and_pose

WALL_LIMIT_S = 25.0


class Planner:
    """One planner_node under namespace ns: its statuses and trajectories."""

    def __init__(self, ns):
        self.lock = threading.Lock()
        self.statuses = []
        self.trajectories = []
        rospy.Subscriber(ns + "/planner/status", MissionStatus, self.on_status, queue_size=100)
        rospy.Subscriber(ns + "/command/trajectory", MultiDOFJointTrajectory, self.on_traj,
                         queue_size=100)
        self.pose_pub = rospy.Publisher(ns + "/slam/pose", PoseStamped, queue_size=100)

    def on_status(self, msg):
        with self.lock:
            self.statuses.append(msg)

    def on_traj(self, msg):
        with self.lock:
            self.trajectories.append(msg)

    def failed(self):
        with self.lock:
            return [s for s in self.statuses if s.state == MissionStatus.STATE_FAILED]


class PlannerFailedTest(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        cls.clock_pub = rospy.Publisher("/clock", Clock, queue_size=10)
        cls.t = 1.0  # one clock for both tests: it never goes back


    def connect(self, planner):
        deadline = time.time() + 20.0
        while time.time() < deadline and (planner.pose_pub.get_num_connections() == 0 or
                                           self.clock_pub.get_num_connections() == 0 or
                                           not planner.statuses):
            time.sleep(0.05)
        self.assertTrue(planner.statuses, "no planner/status")
        self.assertEqual(planner.statuses[-1].state, MissionStatus.STATE_WAITING)

    def send_pose(self, planner, x, y, z, nan=False):
        """Advances the clock by 0.1 s and sends the vehicle's pose at that time."""
        PlannerFailedTest.t += 0.1
        clock, pose = clock_and_pose(PlannerFailedTest.t, x, y, z, nan)
        self.clock_pub.publish(clock)
        planner.pose_pub.publish(pose)

    def fly_until(self, planner, position, condition):
        """Sends poses (one per 20 ms of wall time) until condition() holds."""
        deadline = time.time() + WALL_LIMIT_S
        while time.time() < deadline and not condition():
            self.send_pose(planner, *position)
            time.sleep(0.02)
        return condition()

    def check_stays_failed(self, planner, position):
        # A NaN pose after the failure: the failed status that counts it shows that the node
        # went on handling poses and stayed failed.
        self.send_pose(planner, *position, nan=True)
        self.assertTrue(self.fly_until(planner, position, lambda: any(
            "rejected poses 1" in s.message for s in planner.failed())),
            "no failed status counting the NaN pose")
        with planner.lock:
            after = planner.statuses[next(i for i, s in enumerate(planner.statuses)
                                          if s.state == MissionStatus.STATE_FAILED):]
        for s in after:
            self.assertEqual(s.state, MissionStatus.STATE_FAILED, s.message)

    def test_circular_box_too_small_for_the_margin(self):
        planner = Planner("circular")
        self.connect(planner)
        start = (3.0, 3.0, 1.0)
        self.assertTrue(self.fly_until(planner, start, planner.failed), "never failed")
        failed = planner.failed()[0]
        self.assertIn("less the margin 4 m", failed.message)
        self.assertIn("semi-axes -1 x -1 m", failed.message)
        self.assertEqual(failed.flight_time_s, 0.0)
        self.check_stays_failed(planner, start)
        with planner.lock:
            self.assertEqual(planner.trajectories, [], "a trajectory although planning failed")

    def test_ours_map_that_stays_empty(self):
        planner = Planner("ours")
        self.connect(planner)
        start = (0.0, -6.0, 1.5)  # scenes/small.yaml's start
        self.assertTrue(self.fly_until(planner, start, planner.failed), "never failed: %s" %
                        (planner.statuses[-1].message if planner.statuses else None))
        failed = planner.failed()[0]
        self.assertIn("after 1 look-arounds: the depth maps build no map", failed.message)
        self.assertEqual(failed.explored_fraction, 0.0)
        self.check_stays_failed(planner, start)


if __name__ == "__main__":
    rospy.init_node("planner_failed_test")
    rostest.rosrun("active_mvs", "planner_failed", PlannerFailedTest, sys.argv)
