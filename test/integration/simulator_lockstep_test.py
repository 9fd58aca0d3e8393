#!/usr/bin/python3
"""rostest: the lockstep/timeout_s override of mav_simulator. Two keyframes that nothing
acknowledges pause sim time (max_keyframes_behind 1); after timeout_s of wall time the
simulator goes on, counts the override in sim/status, and never stepped while they were
pending before it (its own status stream says so: every status after the pause carries the
override). The override is one-shot: the next unacknowledged keyframes pause it again."""
import functools
import sys
import time
import unittest

import rospy
import rostest

import status_wait
from status_wait import counter
from active_mvs.msg import Keyframe, MissionStatus

TIMEOUT_S = 1.5  # lockstep/timeout_s in simulator_lockstep.test

# Polled every 10 ms: the pause and its override are timed against TIMEOUT_S.
wait_for = functools.partial(status_wait.wait_for, step_s=0.01)


class LockstepTimeoutTest(unittest.TestCase):
    def setUp(self):
        self.sim = status_wait.LockstepSim()
        self.lock, self.statuses, self.clock = self.sim.lock, self.sim.statuses, self.sim.clock
        self.since = self.sim.since
        self.keyframe_pub = rospy.Publisher("slam/keyframe", Keyframe, queue_size=10)

    def pause(self, ids):
        """Publishes keyframes `ids`; returns (the paused status, the wall time they were sent)."""
        with self.lock:
            n0 = len(self.statuses)
        sent = time.time()
        for i in ids:
            kf = Keyframe(id=i)
            kf.pose.orientation.w = 1.0
            self.keyframe_pub.publish(kf)
        self.assertTrue(wait_for(lambda: any(s.state == MissionStatus.STATE_PAUSED for s in self.since(n0)), 20.0))
        return next(s for s in self.since(n0) if s.state == MissionStatus.STATE_PAUSED), sent, n0

    def test_timeout_overrides_the_gate_once_per_pause(self):
        self.assertTrue(wait_for(lambda: self.keyframe_pub.get_num_connections() > 0 and
                                 self.clock[0] is not None and self.statuses, 30.0))
        paused, sent, n0 = self.pause([0, 1])
        self.assertEqual(counter(paused.message, "lockstep_pending"), 2)
        overrides0 = counter(paused.message, "lockstep_overrides")
        self.assertEqual(overrides0, 0)
        # The override: a status after the pause that counts it.
        self.assertTrue(wait_for(lambda: any(
            counter(s.message, "lockstep_overrides") == 1 for s in self.since(n0)), 20.0),
            "no override after lockstep/timeout_s")
        overridden = time.time()
        # The simulator's wait began after it saw the keyframes, so after we sent them: the
        # override cannot have come sooner than timeout_s after that.
        self.assertGreaterEqual(overridden - sent, TIMEOUT_S)
        self.assertTrue(wait_for(lambda: [s for s in self.since(n0)
                                          if s.header.stamp > paused.header.stamp], 20.0))
        later = [s for s in self.since(n0) if s.header.stamp > paused.header.stamp]
        for s in later:
            self.assertEqual(counter(s.message, "lockstep_overrides"), 1, s.message)
            self.assertEqual(counter(s.message, "lockstep_pending"), 0, s.message)
        self.assertTrue(wait_for(lambda: (self.clock[0] - paused.header.stamp).to_sec() > 0.5,
                                 20.0), "sim time did not go on after the override")
        # One-shot: new keyframes pause it again, and a second override follows.
        paused2, sent2, n2 = self.pause([2, 3])
        self.assertEqual(counter(paused2.message, "lockstep_pending"), 2)
        self.assertEqual(counter(paused2.message, "lockstep_overrides"), 1)
        self.assertTrue(wait_for(lambda: any(
            counter(s.message, "lockstep_overrides") == 2 for s in self.since(n2)), 20.0))
        self.assertGreaterEqual(time.time() - sent2, TIMEOUT_S)


if __name__ == "__main__":
    rospy.init_node("simulator_lockstep_test")
    rostest.rosrun("active_mvs", "simulator_lockstep", LockstepTimeoutTest, sys.argv)
