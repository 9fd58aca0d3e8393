#!/usr/bin/python3
"""rostest: the failure paths of the nodes and tools. Every node started with an invalid
parameter (an impossible value, or a value of the wrong type) exits with code 1 and names
the parameter (the simulator's are in simulator_test.py); poisson_mesh and eval_model exit 2
on bad usage, 1 on bad input or a failed reconstruction / evaluation, 0 on success."""
import os
import struct
import subprocess
import sys
import tempfile
import unittest

import roslib.packages
import rospy
import rostest

# (node, private parameter, value, text the output must contain)
BAD_PARAMETERS = [
    ("slam_node", "keyframe_interval", "0", "frame_interval"),
    ("slam_node", "keyframe_interval", "three", "keyframe_interval"),
    ("depth_node", "max_pending", "0", "max_pending"),
    ("depth_node", "filter/patch_half_px", "one", "filter/patch_half_px"),
    ("surfel_node", "publish_period_s", "-1.0", "publish_period_s"),
    ("surfel_node", "publish_min_weight", "heavy", "publish_min_weight"),
    ("volumetric_node", "reinit_clouds", "0", "reinit_clouds"),
    ("volumetric_node", "bbox/min", "[1.0, 2.0]", "bbox/min"),
    ("planner_node", "goal_tolerance_m", "-1.0", "goal_tolerance_m"),
    # Valid values, but no exploration box: there is no default, the box is the scene's.
    ("volumetric_node", "log_every_n", "5", "no exploration box"),
    ("planner_node", "start_delay_s", "1.0", "bounding_box is not set"),
    ("pipeline_monitor_node", "publish_rate_hz", "0.0", "publish_rate_hz"),
    ("pipeline_monitor_node", "publish_rate_hz", "abc", "publish_rate_hz"),
    # A misspelt name is an error that names it (it started the node with the default).
    ("depth_node", "num_sorces", "3", "unknown parameter ~num_sorces"),
    ("slam_node", "keyframe_intervall", "5", "unknown parameter ~keyframe_intervall"),
    ("surfel_node", "max_surfel", "10", "unknown parameter ~max_surfel"),
    ("pipeline_monitor_node", "rate_hz", "2.0", "unknown parameter ~rate_hz"),
]


def executable(name):
    found = roslib.packages.find_node("active_mvs", name)
    if not found:
        raise AssertionError("no executable %s in active_mvs" % name)
    return found[0]


def run(args, timeout_s=30):
    return subprocess.run(args, capture_output=True, text=True, timeout=timeout_s)


def write_points_ply(path, points, normals=None):
    """An ASCII PLY of points, with normals when given."""
    with open(path, "w") as f:
        f.write("ply\nformat ascii 1.0\nelement vertex %d\n" % len(points))
        f.write("property float x\nproperty float y\nproperty float z\n")
        if normals is not None:
            f.write("property float nx\nproperty float ny\nproperty float nz\n")
        f.write("end_header\n")
        for i, p in enumerate(points):
            values = list(p) + (list(normals[i]) if normals is not None else [])
            f.write(" ".join("%.6f" % v for v in values) + "\n")


def write_square_mesh_ply(path, size_m):
    """A size_m x size_m square in z = 0, two triangles, binary."""
    s = float(size_m)
    vertices = [(0, 0, 0), (s, 0, 0), (s, s, 0), (0, s, 0)]
    with open(path, "wb") as f:
        f.write(b"ply\nformat binary_little_endian 1.0\nelement vertex 4\n"
                b"property float x\nproperty float y\nproperty float z\n"
                b"element face 2\nproperty list uchar int vertex_indices\nend_header\n")
        for v in vertices:
            f.write(struct.pack("<3f", *v))
        for tri in ((0, 1, 2), (0, 2, 3)):
            f.write(struct.pack("<B3i", 3, *tri))


def sphere(n, radius):
    """n points spread over a sphere (a Fibonacci lattice), with their outward normals."""
    import math
    points, normals = [], []
    golden = math.pi * (3.0 - math.sqrt(5.0))
    for i in range(n):
        z = 1.0 - 2.0 * (i + 0.5) / n
        r = math.sqrt(1.0 - z * z)
        a = golden * i
        nrm = (r * math.cos(a), r * math.sin(a), z)
        normals.append(nrm)
        points.append(tuple(radius * c for c in nrm))
    return points, normals


class NodeFailuresTest(unittest.TestCase):
    def test_every_node_exits_1_naming_an_invalid_parameter(self):
        for i, (node, param, value, expected) in enumerate(BAD_PARAMETERS):
            with self.subTest(node=node, param=param):
                # A node name of its own, so nothing else on this master is disturbed.
                out = run([executable(node), "__name:=bad_%s_%d" % (node, i),
                           "_%s:=%s" % (param, value)])
                self.assertEqual(out.returncode, 1, out.stdout + out.stderr)
                self.assertIn(expected, out.stdout + out.stderr)

    def test_poisson_mesh_exit_codes(self):
        tool = executable("poisson_mesh")
        with tempfile.TemporaryDirectory() as tmp:
            out_ply = os.path.join(tmp, "mesh.ply")
            points, normals = sphere(3000, 1.0)
            good = os.path.join(tmp, "sphere.ply")
            write_points_ply(good, points, normals)
            no_normals = os.path.join(tmp, "no_normals.ply")
            write_points_ply(no_normals, points)
            few = os.path.join(tmp, "few.ply")
            write_points_ply(few, points[:5], normals[:5])
            usage = [[tool], [tool, good], [tool, good, out_ply, "--depth", "six"],
                     [tool, good, out_ply, "--colour", "1"]]
            for args in usage:
                with self.subTest(args=args[1:]):
                    result = run(args)
                    self.assertEqual(result.returncode, 2, result.stdout + result.stderr)
            bad_input = [([tool, os.path.join(tmp, "missing.ply"), out_ply], "missing.ply"),
                         ([tool, no_normals, out_ply], "no vertex normals"),
                         ([tool, few, out_ply], "fewer than 10"),
                         ([tool, good, out_ply, "--depth", "30"], "depth"),
                         ([tool, good, os.path.join(tmp, "no_dir", "mesh.ply"), "--depth", "5"],
                          "no_dir")]
            for args, expected in bad_input:
                with self.subTest(args=args[1:]):
                    result = run(args)
                    self.assertEqual(result.returncode, 1, result.stdout + result.stderr)
                    self.assertIn(expected, result.stderr)
            self.assertFalse(os.path.exists(out_ply))
            result = run([tool, good, out_ply, "--depth", "5"])
            self.assertEqual(result.returncode, 0, result.stdout + result.stderr)
            self.assertIn("triangles", result.stdout)
            self.assertTrue(os.path.getsize(out_ply) > 0)

    def test_eval_model_exit_codes(self):
        tool = executable("eval_model")
        with tempfile.TemporaryDirectory() as tmp:
            gt = os.path.join(tmp, "gt")
            os.mkdir(gt)
            write_square_mesh_ply(os.path.join(gt, "target_mesh.ply"), 4.0)
            grid = [(0.05 + 0.1 * i, 0.05 + 0.1 * j, 0.5) for i in range(40) for j in range(40)]
            write_points_ply(os.path.join(gt, "target_points.ply"),
                             [(x, y, 0.0) for x, y, _ in grid])
            model = os.path.join(tmp, "model.ply")
            write_points_ply(model, grid)  # the square, 0.5 m above it
            away = os.path.join(tmp, "away.ply")
            write_points_ply(away, [(50.0, 50.0, 50.0), (-50.0, 0.0, 1.0)])
            usage = [[tool], [tool, model], [tool, model, gt, "--json"],
                     [tool, model, gt, "--spacing", "fine"], [tool, model, gt, "--colour", "1"]]
            for args in usage:
                with self.subTest(args=args[1:]):
                    result = run(args)
                    self.assertEqual(result.returncode, 2, result.stdout + result.stderr)
            bad_input = [([tool, os.path.join(tmp, "missing.ply"), gt], "missing.ply"),
                         ([tool, model, os.path.join(tmp, "no_gt")], "no_gt"),
                         ([tool, away, gt], "all cropped"),
                         ([tool, model, gt, "--max-distance", "-1"], "max_distance"),
                         ([tool, model, gt, "--json", os.path.join(tmp, "no_dir", "m.json")],
                          "cannot write")]
            for args, expected in bad_input:
                with self.subTest(args=args[1:]):
                    result = run(args)
                    self.assertEqual(result.returncode, 1, result.stdout + result.stderr)
                    self.assertIn(expected, result.stderr)
            json_path = os.path.join(tmp, "metrics.json")
            result = run([tool, model, gt, "--json", json_path])
            self.assertEqual(result.returncode, 0, result.stdout + result.stderr)
            last = result.stdout.strip().splitlines()[-1]
            self.assertTrue(last.startswith("eval: "), last)
            self.assertIn("accuracy_mean_m=0.5", last)
            self.assertTrue(os.path.getsize(json_path) > 0)


if __name__ == "__main__":
    rospy.init_node("node_failures_test")
    rostest.rosrun("active_mvs", "node_failures", NodeFailuresTest, sys.argv)
