#!/usr/bin/python3
"""End-to-end test of scripts/replay: the committed short bag (test/data/replay_small.bag,
60 keyframes of the small scene at 188x120) replayed through the supervisor on a private ROS
master, saved, meshed and evaluated: the results folder, metrics.json (every keyframe played,
the model evaluated, the recorded flight's figures) and exit status 0. Then the bad inputs:
a missing, a truncated and a foreign bag each exit 2 at once, naming what is wrong, with
nothing launched.

  /usr/bin/python3 test/integration/replay_script_test.py     (make test runs it after the build)
"""
import json
import os
import shutil
import subprocess
import sys
import tempfile
import unittest

REPO = os.path.normpath(os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", ".."))
REPLAY = os.path.join(REPO, "scripts", "replay")
BAG = os.path.join(REPO, "test", "data", "replay_small.bag")
RESULT_FILES = ("metrics.json", "metrics_model.json", "model_surfels.ply", "model_mesh.ply",
                "octomap.bt", "trajectory.png", "trajectory.csv", "roslaunch.log")
# Generous for a loaded 2-core machine: the replay takes ~30 s wall alone.
REPLAY_TIMEOUT_S = 400
BAD_INPUT_TIMEOUT_S = 60


def environment():
    """ROS tools need the Debian python3 first on PATH (a pyenv one may come first)."""
    return dict(os.environ, PATH="/usr/bin:" + os.environ.get("PATH", ""))


def run(args, timeout_s):
    return subprocess.run([REPLAY] + args, capture_output=True, text=True, timeout=timeout_s,
                          env=environment())


class ReplayScriptTest(unittest.TestCase):
    def setUp(self):
        self.tmp = tempfile.mkdtemp(prefix="amvs_replay_script_test_")
        self.addCleanup(shutil.rmtree, self.tmp)

    def test_replay_writes_the_model_and_metrics(self):
        out = os.path.join(self.tmp, "replay")
        r = run([BAG, "--scene", "small", "--out", out, "--depth-param", "num_sources=10"],
                REPLAY_TIMEOUT_S)
        self.assertEqual(r.returncode, 0, r.stdout[-3000:] + r.stderr[-2000:])
        for name in RESULT_FILES:
            self.assertTrue(os.path.isfile(os.path.join(out, name)), name)
        with open(os.path.join(out, "metrics.json")) as f:
            m = json.load(f)
        self.assertEqual(m["end"], "replay done")
        self.assertEqual(m["bag"]["keyframes"], 60)
        self.assertEqual(m["replay_status"]["keyframes"], 60)
        self.assertIn("60 depth maps", m["replay_status"]["message"])
        self.assertEqual(m["depth_params"], {"num_sources": 10})
        self.assertTrue(m["save_model"]["success"], m["save_model"])
        self.assertGreater(m["surfels"], 500)
        self.assertEqual(m["model"]["evaluated"], "model_mesh.ply")
        # The first 30 s see the house's south side: little of it, but near it.
        self.assertLess(m["model"]["accuracy_mean_m"], 0.6)
        self.assertGreater(m["model"]["completeness_15cm_pct"], 1.0)
        self.assertGreater(m["flight_time_min"], 0.4)
        self.assertIsNone(m["agreement"])  # no mission's metrics.json beside the bag
        for node in ("depth_node", "surfel_node", "volumetric_node", "bag_player"):
            self.assertIn(node, m["node_cpu_s"])

    def test_bad_bags_exit_2_naming_the_problem(self):
        with open(BAG, "rb") as f:
            data = f.read()
        cut = os.path.join(self.tmp, "cut.bag")
        with open(cut, "wb") as f:
            f.write(data[:len(data) // 2])
        foreign = os.path.join(self.tmp, "foreign.bag")
        subprocess.run(["/usr/bin/python3", "-c", (
            "import rosbag\nfrom std_msgs.msg import String\n"
            "with rosbag.Bag(%r, 'w') as b: b.write('chatter', String(data='hi'))\n") % foreign],
            check=True, env=environment())
        for bag, want in ((os.path.join(self.tmp, "none.bag"), "no bag"),
                          (cut, "cut.bag"),
                          (foreign, "no slam/keyframe (active_mvs/Keyframe) topic")):
            r = run([bag, "--scene", "small", "--out", os.path.join(self.tmp, "out")],
                    BAD_INPUT_TIMEOUT_S)
            self.assertEqual(r.returncode, 2, r.stdout + r.stderr)
            self.assertIn(want, r.stdout)
            self.assertIn("Nothing was replayed", r.stdout)
            self.assertFalse(os.path.exists(os.path.join(self.tmp, "out")))


if __name__ == "__main__":
    if any(a.startswith("--gtest_output=xml:") for a in sys.argv):
        import rosunit  # make test: JUnit XML for catkin_test_results
        rosunit.unitrun("active_mvs", "replay_script", "__main__")
    else:
        unittest.main(verbosity=2)
