#!/usr/bin/python3
"""rostest of planner_node mode `ours` on the small scene in ground-truth depth mode (the
whole mission pipeline, lockstep, small images): the planner explores until no reachable,
viewable frontier is left and says `done` by itself within a limit of sim time (its own
flight time: how long the mission takes does not depend on the machine's load; the wall
limit only stops a test that hangs); the simulator never reports a collision; the saved surfel model covers the house (completeness
at 0.10 m of the model's points against the scene's ground truth, via scene_tool export-gt and
eval_model)."""
import os
import re
import subprocess
import sys
import tempfile
import threading
import time
import unittest

import rospy
import rostest
from active_mvs.msg import MissionStatus
from active_mvs.srv import SaveModel


def binary(name):
    for d in os.environ.get("CMAKE_PREFIX_PATH", "").split(":"):
        p = os.path.join(d, "lib", "active_mvs", name)
        if os.path.isfile(p):
            return p
    raise RuntimeError("no %s in the devel space" % name)


class PlannerOursTest(unittest.TestCase):
    def setUp(self):
        self.lock = threading.Lock()
        self.planner = []
        self.sim_failed = None
        self.max_explored = 0.0
        rospy.Subscriber("planner/status", MissionStatus, self.on_planner)
        rospy.Subscriber("sim/status", MissionStatus, self.on_sim)

    def on_planner(self, msg):
        with self.lock:
            self.planner.append(msg)
            self.max_explored = max(self.max_explored, msg.explored_fraction)

    def on_sim(self, msg):
        with self.lock:
            if msg.state == "failed" and self.sim_failed is None:
                self.sim_failed = msg.message

    def test_explores_the_small_scene_to_done(self):
        limit = rospy.get_param("~wall_limit_s", 480.0)
        t0 = time.time()
        last = None
        while time.time() - t0 < limit:
            with self.lock:
                last = self.planner[-1] if self.planner else None
                failed = self.sim_failed
            self.assertIsNone(failed, "the simulator reported a collision: %s" % failed)
            if last is not None and last.state in (MissionStatus.STATE_DONE,
                                                   MissionStatus.STATE_FAILED):
                break
            time.sleep(0.5)
        wall = time.time() - t0
        self.assertIsNotNone(last, "no planner/status")
        self.assertEqual(last.state, MissionStatus.STATE_DONE,
                         "planner did not finish in %.0f s wall (%.0f s flight): %s (%s)" %
                         (wall, last.flight_time_s, last.state, last.message))
        self.assertLessEqual(last.flight_time_s, rospy.get_param("~flight_limit_s"),
                             "done, but only after %.0f s of flight" % last.flight_time_s)
        sys.stderr.write("planner done after %.0f s wall: %.0f s flight, %.1f m, explored %.2f: %s\n"
                         % (wall, last.flight_time_s, last.path_length_m, last.explored_fraction,
                            last.message))
        self.assertGreater(last.path_length_m, 5.0)
        self.assertGreater(last.explored_fraction, 0.5)
        with self.lock:
            self.assertIsNone(self.sim_failed)
        # The surfel model against the ground truth.
        tmp = tempfile.mkdtemp(prefix="planner_ours_")
        model = os.path.join(tmp, "surfels.ply")
        rospy.wait_for_service("surfel/save_model", 20.0)
        res = rospy.ServiceProxy("surfel/save_model", SaveModel)(model)
        self.assertTrue(res.success, res.message)
        gt = os.path.join(tmp, "gt")
        subprocess.run([binary("scene_tool"), "export-gt", rospy.get_param("~scene_file"), gt,
                        "0.05"], check=True, stdout=subprocess.DEVNULL)
        out = subprocess.run([binary("eval_model"), model, gt], check=True, capture_output=True,
                             text=True).stdout
        line = [l for l in out.splitlines() if l.startswith("eval:")][-1]
        comp = float(re.search(r"completeness_10cm_pct=([0-9.]+)", line).group(1))
        sys.stderr.write("surfel model: %s\n" % line)
        self.assertGreaterEqual(comp, rospy.get_param("~min_completeness_10cm_pct"), line)


if __name__ == "__main__":
    rospy.init_node("planner_ours_test")
    rostest.rosrun("active_mvs", "planner_ours_test", PlannerOursTest, sys.argv)
