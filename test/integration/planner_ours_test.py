#!/usr/bin/python3
"""rostest of planner_node mode `ours` (and, with ~baseline, of the baselines nbv and subcov:
planner_nbv.test, planner_subcov.test) on the small scene in ground-truth depth mode (the
whole mission pipeline, lockstep, small images): the planner explores until no reachable,
viewable frontier is left and says `done` by itself within a limit of sim time (its own
flight time: how long the mission takes does not depend on the machine's load; the wall
limit only stops a test that hangs); the simulator never reports a collision; part 2 flies
(the state `inspecting` is seen, and planner/view_targets carries reference views that look
at their targets from the working distance, inside the box); the saved surfel model covers
the house (completeness at 0.10 m of the model's points against the scene's ground truth, via
scene_tool export-gt and eval_model)."""
import math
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
from active_mvs.msg import MissionStatus, ViewTargets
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
        self.view_targets = []  # the non-empty planner/view_targets messages
        rospy.Subscriber("planner/status", MissionStatus, self.on_planner)
        rospy.Subscriber("sim/status", MissionStatus, self.on_sim)
        rospy.Subscriber("planner/view_targets", ViewTargets, self.on_view_targets)

    def on_view_targets(self, msg):
        with self.lock:
            if msg.targets:
                self.view_targets.append(msg)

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
            states = set(m.state for m in self.planner)
            view_targets = list(self.view_targets)
        if rospy.get_param("~baseline", False):
            self.check_baseline(states, last.message)
        else:
            self.check_view_targets(states, view_targets)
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
        rospy.loginfo("surfel model: %s", line)  # in the node log also when it passes
        self.assertGreaterEqual(comp, rospy.get_param("~min_completeness_10cm_pct"), line)

    def check_baseline(self, states, message):
        """A baseline (nbv, subcov) flew its scan and then planned on the coarse model: the
        final status is that of its second stage and counts the views flown (NBV may find
        nothing worth a view after the scan: then none, and no `inspecting`)."""
        self.assertIn(MissionStatus.STATE_FLYING, states)  # the circular scan
        self.assertRegex(message, r"^(NBV|Sub-Cov)")
        flown = re.search(r"(\d+) views flown", message)
        self.assertIsNotNone(flown, message)
        if int(flown.group(1)) > 0:
            self.assertIn(MissionStatus.STATE_INSPECTING, states)
        sys.stderr.write("baseline: %s views flown\n" % flown.group(1))

    def check_view_targets(self, states, messages):
        """Part 2 flew: inspection paths, and each reference view on planner/view_targets
        looks at its target (the optical axis within the camera's half field of view) from
        the working distance (config/planner.yaml ours/inspection), inside the box."""
        self.assertIn(MissionStatus.STATE_INSPECTING, states)
        self.assertGreater(len(messages), 0, "no reference views on planner/view_targets")
        lo = rospy.get_param("~box_min")
        hi = rospy.get_param("~box_max")
        near = rospy.get_param("/planner_node/ours/inspection/min_distance_m")
        far = rospy.get_param("/planner_node/ours/inspection/max_distance_m")
        count = 0
        for msg in messages:
            self.assertEqual(msg.header.frame_id, "world")
            for t in msg.targets:
                p, q = t.reference_view.position, t.reference_view.orientation
                view = (p.x, p.y, p.z)
                target = (t.target.x, t.target.y, t.target.z)
                for k in range(3):
                    self.assertTrue(lo[k] <= view[k] <= hi[k], "view %s outside the box" % (view,))
                    self.assertTrue(lo[k] - 1.0 <= target[k] <= hi[k] + 1.0, "target %s" % (target,))
                d = [target[k] - view[k] for k in range(3)]
                dist = math.sqrt(sum(x * x for x in d))
                self.assertTrue(near - 0.05 <= dist <= far + 0.05,
                                "reference view %.2f m from its target" % dist)
                # The optical axis (z of the camera frame) rotated into the world.
                axis = (2 * (q.x * q.z + q.w * q.y), 2 * (q.y * q.z - q.w * q.x),
                        1 - 2 * (q.x * q.x + q.y * q.y))
                cos_angle = sum(axis[k] * d[k] for k in range(3)) / dist
                self.assertGreater(cos_angle, math.cos(math.radians(60.0)),
                                   "reference view not looking at its target")
                n = math.sqrt(t.normal.x ** 2 + t.normal.y ** 2 + t.normal.z ** 2)
                self.assertAlmostEqual(n, 1.0, places=3)
                count += 1
        sys.stderr.write("view targets: %d messages, %d reference views\n"
                         % (len(messages), count))


if __name__ == "__main__":
    rospy.init_node("planner_ours_test")
    rostest.rosrun("active_mvs", "planner_ours_test", PlannerOursTest, sys.argv)
