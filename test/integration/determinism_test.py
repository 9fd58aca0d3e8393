#!/usr/bin/python3
"""A mission gives the same keyframes and the same model on a loaded and an idle machine
(issue 15 #7): scripts/mission flies the `small` scene with the Circular planner and REMODE
depth twice, the second time beside a CPU hog (a busy loop on every core). Lockstep holds
the simulator for slam_node's pose of every image and depth_node's answer to every keyframe,
so the load may change the wall time only: the keyframe ids that went into the model
(metrics.json `keyframes`: their count and the SHA-256 of the list) and the saved surfel model
(`save_model.sha256`) must be identical.

188x120 images, a keyframe every 5 frames, no screenshots: one to two minutes per mission.

  /usr/bin/python3 test/integration/determinism_test.py     (after scripts/build; part of
  make test)
"""
import json
import multiprocessing
import os
import subprocess
import sys
import tempfile
import unittest

REPO = os.path.normpath(os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", ".."))
MISSION = os.path.join(REPO, "scripts", "mission")
ARGS = ["--scene", "small", "--planner", "circular", "--depth", "remode", "--quick",
        "--image-size", "188x120", "--timeout-min", "12", "--screenshots", "false"]


def environment():
    """ROS tools need the Debian python3 first on PATH (a pyenv one may come first)."""
    return dict(os.environ, PATH="/usr/bin:" + os.environ.get("PATH", ""))


def start_hog():
    """A busy loop on every core (at least two), as separate processes."""
    count = max(2, multiprocessing.cpu_count())
    return [subprocess.Popen(["/usr/bin/python3", "-c", "while True: pass"])
            for _ in range(count)]


class DeterminismTest(unittest.TestCase):
    def setUp(self):
        self.tmp = tempfile.TemporaryDirectory(prefix="amvs_determinism_test_")
        self.addCleanup(self.tmp.cleanup)

    def fly(self, name):
        out = os.path.join(self.tmp.name, name)
        r = subprocess.run([MISSION] + ARGS + ["--results", out], env=environment(),
                           stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                           timeout=1200)
        self.assertEqual(r.returncode, 0, r.stdout[-3000:])
        with open(os.path.join(out, "metrics.json")) as f:
            metrics = json.load(f)
        self.assertEqual(metrics["end"], "planner done")
        return metrics

    def test_the_same_keyframes_and_model_beside_a_cpu_hog(self):
        quiet = self.fly("quiet")
        hog = start_hog()
        try:
            loaded = self.fly("loaded")
        finally:
            for p in hog:
                p.kill()
                p.wait()
        print("determinism: quiet %.0f s wall, loaded %.0f s wall; %d keyframes; model %s" % (
            quiet["wall_time_s"], loaded["wall_time_s"], quiet["keyframes"]["count"],
            quiet["save_model"]["sha256"][:16]))
        # A real flight: the Circular rings take a keyframe every half second.
        self.assertGreater(quiet["keyframes"]["count"], 100)
        self.assertEqual(loaded["keyframes"], quiet["keyframes"])
        self.assertTrue(quiet["save_model"]["success"])
        self.assertRegex(quiet["save_model"]["sha256"], "^[0-9a-f]{64}$")
        self.assertEqual(loaded["save_model"]["sha256"], quiet["save_model"]["sha256"])
        self.assertEqual(loaded["model"], quiet["model"])


if __name__ == "__main__":
    if any(a.startswith("--gtest_output=xml:") for a in sys.argv):
        import rosunit  # make test: JUnit XML for catkin_test_results
        rosunit.unitrun("active_mvs", "determinism", "__main__")
    else:
        unittest.main(verbosity=2)
