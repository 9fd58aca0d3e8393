#!/usr/bin/python3
"""End-to-end test of scripts/mission: a short mission on the `small` scene through the
supervisor, with the whole pipeline in lockstep (mav_simulator, slam_node, depth_node in
ground-truth mode, surfel_node, volumetric_node, planner_node, pipeline_monitor) on a private
ROS master, then the save services, poisson_mesh and eval_model. Checks the results folder
and metrics.json of a flight to the end (with rviz's screenshots), and of a flight stopped by
SIGINT (Ctrl-C) in the air: the model so far is saved and evaluated, with the cause.

188x120 images, a keyframe every 5 frames: about a minute of wall time per mission.

  /usr/bin/python3 test/integration/mission_test.py     (make test runs it after the build)
"""
import json
import os
import re
import signal
import subprocess
import sys
import tempfile
import unittest

REPO = os.path.normpath(os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", ".."))
MISSION = os.path.join(REPO, "scripts", "mission")
ARGS = ["--scene", "small", "--planner", "circular", "--depth", "ground_truth", "--quick",
        "--image-size", "188x120", "--timeout-min", "8"]
NODES = ("mav_simulator", "slam_node", "depth_node", "surfel_node", "volumetric_node",
         "planner_node", "pipeline_monitor")
RESULT_FILES = ("metrics.json", "metrics_model.json", "model_surfels.ply", "model_mesh.ply",
                "octomap.bt", "trajectory.png", "trajectory.csv", "roslaunch.log")


def environment():
    """ROS tools need the Debian python3 first on PATH (a pyenv one may come first)."""
    return dict(os.environ, PATH="/usr/bin:" + os.environ.get("PATH", ""))


def ply_vertices(path):
    with open(path, "rb") as f:
        for raw in f:
            line = raw.decode("ascii", errors="replace").strip()
            m = re.match(r"element vertex (\d+)", line)
            if m:
                return int(m.group(1))
            if line == "end_header":
                break
    return 0


class MissionTest(unittest.TestCase):
    def setUp(self):
        self.tmp = tempfile.TemporaryDirectory(prefix="amvs_mission_test_")
        self.addCleanup(self.tmp.cleanup)
        self.out = os.path.join(self.tmp.name, "results")

    def metrics(self):
        with open(os.path.join(self.out, "metrics.json")) as f:
            return json.load(f)

    def check_saved_and_evaluated(self, metrics):
        for name in RESULT_FILES:
            path = os.path.join(self.out, name)
            self.assertTrue(os.path.isfile(path) and os.path.getsize(path) > 0, name)
        self.assertGreater(ply_vertices(os.path.join(self.out, "model_surfels.ply")), 1000)
        self.assertTrue(metrics["save_model"]["success"], metrics["save_model"])
        self.assertTrue(metrics["save_octomap"]["success"], metrics["save_octomap"])
        self.assertEqual(os.path.basename(metrics["model"]["evaluated"]), "model_mesh.ply")
        self.assertFalse(metrics["collided"])
        for node in NODES:
            self.assertGreater(metrics["node_cpu_s"].get(node, 0.0), 0.0, node)

    def test_a_small_mission_flies_to_the_end_and_is_evaluated(self):
        run = subprocess.run([MISSION] + ARGS + ["--results", self.out], env=environment(),
                             capture_output=True, text=True, timeout=600)
        self.assertEqual(run.returncode, 0, run.stdout[-3000:] + run.stderr[-2000:])
        metrics = self.metrics()
        self.assertEqual(metrics["end"], "planner done")
        self.check_saved_and_evaluated(metrics)
        # Circular on the small scene: two rings around the house, about 2.6 sim minutes.
        self.assertGreater(metrics["flight_time_min"], 2.0)
        self.assertGreater(metrics["path_length_m"], 40.0)
        # True depth: the model lies on the house, and the rings see most of it.
        model = metrics["model"]
        self.assertLess(model["accuracy_mean_m"], 0.05)
        self.assertGreater(model["completeness_10cm_pct"], 80.0)
        # rviz's screenshots, taken before the launch stopped (Circular: no planner markers).
        shots = metrics["screenshots"]
        self.assertEqual(shots["files"], ["model.png", "model_top.png", "octomap.png",
                                          "trajectory.png"], shots)
        self.assertIn("planner missing: nobody publishes planner/markers", shots["message"])

    def test_ctrl_c_in_the_air_saves_and_evaluates_the_model_so_far(self):
        # A progress line every second: the signal comes within a few seconds of flight.
        mission = subprocess.Popen([MISSION] + ARGS + ["--results", self.out, "--progress-s", "1"],
                                   env=environment(), stdout=subprocess.PIPE,
                                   stderr=subprocess.STDOUT, text=True)
        self.addCleanup(lambda: mission.poll() is None and mission.kill())
        lines = []
        # The first progress line with keyframes: the vehicle is flying and mapping.
        for line in mission.stdout:
            lines.append(line)
            if re.search(r"keyframes=[1-9]", line):
                mission.send_signal(signal.SIGINT)
                break
        else:
            self.fail("no progress line with keyframes:\n" + "".join(lines[-40:]))
        rest, _ = mission.communicate(timeout=600)  # saves, screenshots, Poisson, evaluation
        log = "".join(lines) + rest
        # Interrupted before the planner finished: exit status 1, yet everything saved.
        self.assertEqual(mission.returncode, 1, log[-3000:])
        metrics = self.metrics()
        self.assertEqual(metrics["end"], "interrupted by SIGINT")
        self.check_saved_and_evaluated(metrics)
        self.assertLess(metrics["flight_time_min"], 2.0)


if __name__ == "__main__":
    if any(a.startswith("--gtest_output=xml:") for a in sys.argv):
        import rosunit  # make test: JUnit XML for catkin_test_results
        rosunit.unitrun("active_mvs", "mission", "__main__")
    else:
        unittest.main(verbosity=2)
