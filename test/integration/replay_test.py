#!/usr/bin/python3
"""rostest node of replay.test: launch/replay.launch plays test/data/replay_small.bag into
depth_node, surfel_node and volumetric_node. Waits (wall clock, on the latched replay/status,
no fixed sleeps) for the player to say "done", then checks that it played every keyframe of
the bag, that depth_node acknowledged them (depth/ack ids, from the player's count), saves
the model (surfel/save_model) and the map (octomap/save) and checks the surfels: enough of
them, and nearly all on the small scene's target (its box from the scene file, 0.5 m margin).
"""
import os
import sys
import tempfile
import threading
import time
import unittest

import rospy
import rostest
from active_mvs.msg import MissionStatus
from active_mvs.srv import SaveModel

REPO = os.path.normpath(os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", ".."))
sys.path.insert(0, os.path.join(REPO, "scripts"))
import mission_supervisor as ms  # noqa: E402
import replay_bag as rb  # noqa: E402

# Generous for a loaded 2-core machine: the replay takes ~20 s wall alone.
DONE_TIMEOUT_S = 200.0
MIN_SURFELS = 500
MIN_ON_TARGET = 0.8
MARGIN_M = 0.5


class ReplayTest(unittest.TestCase):
    def setUp(self):
        self.cond = threading.Condition()
        self.status = None
        rospy.Subscriber("replay/status", MissionStatus, self.on_status)

    def on_status(self, msg):
        with self.cond:
            self.status = msg
            self.cond.notify_all()

    def wait_end(self):
        deadline = time.time() + DONE_TIMEOUT_S
        with self.cond:
            while self.status is None or self.status.state not in ("done", "failed"):
                left = deadline - time.time()
                if left <= 0 or rospy.is_shutdown():
                    break
                self.cond.wait(min(left, 1.0))
            return self.status

    def test_replay_builds_the_model_on_the_target(self):
        bag = rospy.get_param("replay_test/bag")
        summary = rb.read_bag_contents(bag)
        status = self.wait_end()
        self.assertIsNotNone(status, "no replay/status within %.0f s" % DONE_TIMEOUT_S)
        self.assertEqual(status.state, "done", status.message)
        self.assertEqual(status.keyframes, summary["keyframes"], status.message)
        self.assertIn("%d depth maps" % summary["keyframes"], status.message)
        with tempfile.TemporaryDirectory(prefix="amvs_replay_test_") as tmp:
            ply = os.path.join(tmp, "model_surfels.ply")
            rospy.wait_for_service("surfel/save_model", timeout=60.0)
            resp = rospy.ServiceProxy("surfel/save_model", SaveModel)(ply)
            self.assertTrue(resp.success, resp.message)
            rospy.wait_for_service("octomap/save", timeout=60.0)
            resp = rospy.ServiceProxy("octomap/save", SaveModel)(os.path.join(tmp, "map.bt"))
            self.assertTrue(resp.success, resp.message)
            self.assertGreater(os.path.getsize(os.path.join(tmp, "map.bt")), 0)
            v = ms.read_ply_vertices(ply)
            self.assertGreaterEqual(len(v), MIN_SURFELS)
            info = ms.scene_info(rospy.get_param("replay_test/scene_file"), ms.BIN)
            lo, hi = info["target_box"]
            inside = ((v["x"] > lo[0] - MARGIN_M) & (v["x"] < hi[0] + MARGIN_M) &
                      (v["y"] > lo[1] - MARGIN_M) & (v["y"] < hi[1] + MARGIN_M) &
                      (v["z"] > lo[2] - MARGIN_M) & (v["z"] < hi[2] + MARGIN_M))
            self.assertGreaterEqual(inside.mean(), MIN_ON_TARGET,
                                    "%d of %d surfels on the target" % (inside.sum(), len(v)))


if __name__ == "__main__":
    rospy.init_node("replay_test")
    rostest.rosrun("active_mvs", "replay", ReplayTest)
