#!/usr/bin/python3
"""rostest: lockstep/hold_after_done_s of mav_simulator (0.5 s in simulator_hold.test). The
planner's done, stamped with the sim time of its decision, stops sim time 0.5 s after that
stamp (sim/status: paused, "holding"); a status of another state lifts the hold; a done that
comes later than its hold stops sim time at once."""
import sys
import unittest

import rospy
import rostest

import status_wait
from active_mvs.msg import MissionStatus

HOLD_S = 0.5  # lockstep/hold_after_done_s in simulator_hold.test
TICK_S = 0.01  # the physics tick (config/simulator.yaml: 100 Hz)


class HoldAfterDoneTest(unittest.TestCase):
    def setUp(self):
        self.sim = status_wait.LockstepSim()
        self.clock = self.sim.clock
        self.planner_pub = rospy.Publisher("planner/status", MissionStatus, queue_size=10)

    def now(self):
        return self.clock[0].to_sec()

    def planner(self, state, stamp_s):
        msg = MissionStatus(state=state)
        msg.header.stamp = rospy.Time.from_sec(stamp_s)
        self.planner_pub.publish(msg)

    def held_at(self):
        """Waits until sim time stands still (no change over 1 wall s); returns it."""
        last = [None]

        def still():
            t = self.now()
            same = last[0] is not None and t == last[0]
            last[0] = t
            return same
        self.assertTrue(status_wait.wait_for(still, 20.0, step_s=1.0), "sim time never stopped")
        return self.now()

    def holding_said(self):
        return any(s.state == MissionStatus.STATE_PAUSED and "holding" in s.message
                   for s in self.sim.since(0))

    def test_done_stops_sim_time_after_the_hold(self):
        self.assertTrue(status_wait.wait_for(
            lambda: self.planner_pub.get_num_connections() > 0 and self.clock[0] is not None,
            30.0))
        self.assertTrue(status_wait.wait_for(lambda: self.now() > 1.0, 20.0))
        # Done, decided at a sim time ahead of now: sim time goes on to that plus the hold.
        decided = self.now() + 2.0
        self.planner(MissionStatus.STATE_DONE, decided)
        held = self.held_at()
        self.assertGreaterEqual(held, decided + HOLD_S - TICK_S - 1e-6)
        self.assertLessEqual(held, decided + HOLD_S + 1e-6)
        self.assertTrue(status_wait.wait_for(self.holding_said, 10.0),
                        "sim/status did not say it holds")
        # Another state lifts the hold.
        self.planner(MissionStatus.STATE_EXPLORING, held)
        self.assertTrue(status_wait.wait_for(lambda: self.now() > held + 1.0, 20.0),
                        "sim time did not go on after the hold was lifted")
        # A done stamped long ago (1 ms: a zero stamp would mean now): sim time stops at once,
        # not in the past.
        late_from = self.now()
        self.planner(MissionStatus.STATE_FAILED, 0.001)
        held2 = self.held_at()
        self.assertGreaterEqual(held2, late_from)
        self.assertLess(held2, late_from + 5.0)


if __name__ == "__main__":
    rospy.init_node("simulator_hold_test")
    rostest.rosrun("active_mvs", "simulator_hold", HoldAfterDoneTest, sys.argv)
