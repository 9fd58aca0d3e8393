#!/usr/bin/python3
"""Unit test of scripts/screenshot.py without ROS and without a display: the per-view rviz
configs made from the committed rviz/active_mvs.rviz, the camera fit, the content test of a
picture, the flown path's CSV, the arguments, and Xvfb's start and its failures (fake Xvfb
programs). test/integration/screenshot.test runs the real thing.

  /usr/bin/python3 test/unit/test_screenshot.py      (make test runs it through rosunit)
"""
import math
import os
import stat
import sys
import tempfile
import time
import unittest

import numpy as np

REPO = os.path.normpath(os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", ".."))
sys.path.insert(0, os.path.join(REPO, "scripts"))
import screenshot as shot  # noqa: E402


def project(points, focal, distance, yaw, pitch, size):
    """Pixel coordinates (u right, v up, from the centre, in half-heights) of points seen by
    rviz's orbit camera: at focal + distance * (cos p cos y, cos p sin y, sin p), looking at
    focal, vertical field of view FOVY_RAD."""
    eye = np.asarray(focal) + distance * np.array([
        math.cos(pitch) * math.cos(yaw), math.cos(pitch) * math.sin(yaw), math.sin(pitch)])
    forward = (np.asarray(focal) - eye) / distance
    right = np.array([-math.sin(yaw), math.cos(yaw), 0.0])
    up = np.cross(right, forward)
    rel = np.asarray(points, float) - eye
    z = rel @ forward
    t = math.tan(shot.FOVY_RAD / 2.0)
    return (rel @ right) / z / (t * size[0] / size[1]), (rel @ up) / z / t


class ViewConfigTest(unittest.TestCase):
    def setUp(self):
        self.base = shot.load_base(shot.BASE_CONFIG)

    def test_every_view_builds_from_the_committed_config(self):
        for name, view in shot.VIEWS.items():
            cfg = shot.view_config(self.base, view, [1.0, 2.0, 3.0], 25.0, (640, 400))
            displays = cfg["Visualization Manager"]["Displays"]
            enabled = sorted(d["Name"] for d in displays if d["Enabled"])
            self.assertEqual(enabled, sorted(view.displays), name)
            orbit = cfg["Visualization Manager"]["Views"]["Current"]
            self.assertEqual(orbit["Class"], "rviz/Orbit")
            self.assertEqual(orbit["Focal Point"], {"X": 1.0, "Y": 2.0, "Z": 3.0})
            self.assertEqual((orbit["Distance"], orbit["Yaw"], orbit["Pitch"]),
                             (25.0, view.yaw_rad, view.pitch_rad))
            self.assertEqual(cfg["Panels"], [])
            self.assertEqual((cfg["Window Geometry"]["Width"], cfg["Window Geometry"]["Height"]),
                             (640, 400))
            self.assertEqual(cfg["Visualization Manager"]["Global Options"]["Background Color"],
                             "48; 48; 48")
            # Each display a view needs subscribes to the topic the view waits for.
            topics = {d.get("Topic") or d.get("Marker Topic") for d in displays if d["Enabled"]}
            self.assertTrue(set(view.required) <= topics, (name, topics))
        # The base itself is untouched (rviz's own live view keeps its displays).
        self.assertTrue(next(d for d in self.base["Visualization Manager"]["Displays"]
                             if d["Name"] == "Grid")["Enabled"])

    def test_a_display_the_config_lacks_is_named(self):
        view = shot.View(("Surfels", "Mesh"), ("surfel/surfels",), (), 0.0, 0.5)
        with self.assertRaisesRegex(ValueError, "no display 'Mesh'"):
            shot.view_config(self.base, view, [0, 0, 0], 10.0, (100, 100))

    def test_written_config_reads_back(self):
        import yaml
        with tempfile.TemporaryDirectory() as tmp:
            path = os.path.join(tmp, "v.rviz")
            cfg = shot.view_config(self.base, shot.VIEWS["octomap"], [0, 0, 1], 9.0, (300, 200))
            shot.write_yaml(cfg, path)
            with open(path) as f:
                self.assertEqual(yaml.safe_load(f), cfg)

    def test_not_an_rviz_config(self):
        with tempfile.TemporaryDirectory() as tmp:
            path = os.path.join(tmp, "x.rviz")
            with open(path, "w") as f:
                f.write("just: a mapping\n")
            with self.assertRaisesRegex(shot.ScreenshotError, "not an rviz config"):
                shot.load_base(path)
            with self.assertRaisesRegex(shot.ScreenshotError, "cannot read the rviz config"):
                shot.load_base(os.path.join(tmp, "none.rviz"))


class FitCameraTest(unittest.TestCase):
    def box(self, lo, hi, n=4000, seed=3):
        rng = np.random.default_rng(seed)
        return rng.uniform(lo, hi, size=(n, 3))

    def test_the_extent_fills_the_image_without_leaving_it(self):
        size = (1280, 800)
        pts = self.box([-18.0, -14.0, 0.0], [18.0, 14.0, 30.0])
        for name, view in shot.VIEWS.items():
            focal, distance = shot.fit_camera([pts], size, view.yaw_rad, view.pitch_rad)
            np.testing.assert_allclose(focal, [0.0, 0.0, 15.0], atol=1.5)
            u, v = project(pts, focal, distance, view.yaw_rad, view.pitch_rad, size)
            self.assertLessEqual(max(np.abs(u).max(), np.abs(v).max()), 1.0, name)
            self.assertGreater(max(np.abs(u).max(), np.abs(v).max()), 0.6, name)

    def test_a_few_strays_do_not_shrink_the_model(self):
        pts = self.box([-5.0, -5.0, 0.0], [5.0, 5.0, 6.0])
        strays = np.array([[400.0, 0.0, 0.0], [0.0, -300.0, 50.0]])
        view = shot.VIEWS["model"]
        clean = shot.fit_camera([pts], (640, 400), view.yaw_rad, view.pitch_rad)
        noisy = shot.fit_camera([np.vstack([pts, strays])], (640, 400), view.yaw_rad,
                                view.pitch_rad)
        np.testing.assert_allclose(noisy[0], clean[0], atol=0.5)
        self.assertAlmostEqual(noisy[1], clean[1], delta=0.1 * clean[1])

    def test_a_path_of_a_few_points_widens_the_view(self):
        # A flown path (a few poses) around a model: all of it in the picture.
        size, view = (640, 400), shot.VIEWS["trajectory"]
        model = self.box([-2.0, -2.0, 0.0], [2.0, 2.0, 3.0])
        path = [(-5.0, -5.0, 1.0), (5.0, -5.0, 2.0), (5.0, 5.0, 3.0), (-5.0, 5.0, 2.0)]
        focal, distance = shot.fit_camera([model, path], size, view.yaw_rad, view.pitch_rad)
        u, v = project(path, focal, distance, view.yaw_rad, view.pitch_rad, size)
        self.assertLessEqual(max(np.abs(u).max(), np.abs(v).max()), 1.0)
        self.assertGreater(max(np.abs(u).max(), np.abs(v).max()), 0.6)

    def test_the_ground_apron_is_left_out(self):
        rng = np.random.default_rng(5)
        ground = np.column_stack([rng.uniform(-30, 30, (20000, 2)), rng.normal(0, 0.03, 20000)])
        house = self.box([-4.0, -3.0, 0.0], [4.0, 3.0, 6.0], n=5000)
        kept = shot.above_ground(np.vstack([ground, house]))
        self.assertGreater(len(kept), 4000)
        self.assertLess(np.abs(kept[:, :2]).max(), 4.01)
        # A flat model (all of it near its lowest points) is kept whole.
        self.assertEqual(len(shot.above_ground(ground)), len(ground))

    def test_no_points(self):
        self.assertEqual(shot.fit_camera([np.zeros((0, 3))], (640, 400), 0.0, 0.5),
                         ([0.0, 0.0, 0.0], 20.0))
        nan = np.full((3, 3), np.nan)
        self.assertEqual(shot.fit_camera([nan, []], (640, 400), 0.0, 0.5),
                         ([0.0, 0.0, 0.0], 20.0))


class PictureTest(unittest.TestCase):
    def test_content_and_colours(self):
        img = np.full((40, 60, 3), shot.BACKGROUND_RGB, np.uint8)
        self.assertEqual(shot.content_pixels(img), 0)
        self.assertEqual(shot.distinct_colours(img), 0)
        img[5:10, 5:10] = (60, 60, 60)  # within the tolerance: still background
        self.assertEqual(shot.content_pixels(img), 0)
        img[10:20, 10:30] = (230, 30, 30)
        img[30:32, 0:60] = (30, 30, 230)
        self.assertEqual(shot.content_pixels(img), 200 + 120)
        self.assertEqual(shot.distinct_colours(img), 2)


    def test_settled(self):
        a = np.full((100, 100, 3), shot.BACKGROUND_RGB, np.uint8)
        a[:50] = (200, 200, 200)  # 5000 drawn pixels
        b = a.copy()
        b[60, :40] = (255, 0, 0)  # 40 new ones: 0.8 %, a live model growing
        self.assertTrue(shot.settled(a, b, shot.content_pixels(b)))
        b[70, :20] = (0, 255, 0)  # 60 of 5060: more than 1 %
        self.assertFalse(shot.settled(a, b, shot.content_pixels(b)))
        self.assertTrue(shot.settled(a, a, shot.content_pixels(a)))


class DrawableTest(unittest.TestCase):
    def test_drawable(self):
        import types
        ros = types.SimpleNamespace(
            seen={"surfel/surfels": 1, "octomap/occupied": 1, "planner/markers": 0,
                  shot.PATH_TOPIC: 1, "octomap/frontiers": 2},
            points={"surfel/surfels": np.zeros((5, 3)), "octomap/occupied": np.zeros((0, 3)),
                    shot.PATH_TOPIC: [(0.0, 0.0, 1.0)]})
        self.assertTrue(shot.drawable(ros, "surfel/surfels"))
        self.assertFalse(shot.drawable(ros, "octomap/occupied"))  # an empty map
        self.assertFalse(shot.drawable(ros, "planner/markers"))  # no message
        self.assertFalse(shot.drawable(ros, shot.PATH_TOPIC))  # one pose is no line
        self.assertTrue(shot.drawable(ros, "octomap/frontiers"))  # points not read
        self.assertFalse(shot.drawable(ros, "none"))


class PathCsvTest(unittest.TestCase):
    def write(self, text):
        tmp = tempfile.TemporaryDirectory()
        self.addCleanup(tmp.cleanup)
        path = os.path.join(tmp.name, "trajectory.csv")
        with open(path, "w") as f:
            f.write(text)
        return path

    def test_read(self):
        path = self.write("t_s,x_m,y_m,z_m\n0.000,1.0,-6.0,1.5\n\n2.5,2.0,-6.0,1.75\n")
        self.assertEqual(shot.read_path_csv(path), [(1.0, -6.0, 1.5), (2.0, -6.0, 1.75)])

    def test_bad(self):
        with self.assertRaisesRegex(ValueError, "header"):
            shot.read_path_csv(self.write("x,y,z\n1,2,3\n"))
        with self.assertRaisesRegex(ValueError, "line 3: not four numbers"):
            shot.read_path_csv(self.write("t_s,x_m,y_m,z_m\n0,1,2,3\n1,a,2,3\n"))


class ArgsTest(unittest.TestCase):
    def test_defaults(self):
        args = shot.parse_args([])
        self.assertEqual(args.views, list(shot.VIEWS))
        self.assertEqual(args.size, (1280, 800))
        self.assertEqual(args.timeout_s, 60.0)

    def test_values(self):
        args = shot.parse_args(["--views", "model,octomap", "--size", "640X400", "--timeout-s",
                                "5", "--focal", "1,2,3", "--distance", "30"])
        self.assertEqual((args.views, args.size, args.timeout_s, args.focal, args.distance),
                         (["model", "octomap"], (640, 400), 5.0, [1.0, 2.0, 3.0], 30.0))

    def test_bad_values_exit_2(self):
        for argv in (["--views", "model,mesh"], ["--views", ","], ["--size", "640"],
                     ["--size", "10x10"], ["--timeout-s", "0"], ["--timeout-s", "inf"],
                     ["--focal", "1,2"]):
            with self.assertRaises(SystemExit) as e, \
                    open(os.devnull, "w") as null:
                stderr, sys.stderr = sys.stderr, null
                try:
                    shot.parse_args(argv)
                finally:
                    sys.stderr = stderr
            self.assertEqual(e.exception.code, 2, argv)


class XvfbTest(unittest.TestCase):
    """start_xvfb with stand-ins for Xvfb (AMVS_XVFB): a display, an exit, a hang."""

    def setUp(self):
        self.tmp = tempfile.TemporaryDirectory()
        self.addCleanup(self.tmp.cleanup)
        self.log = open(os.path.join(self.tmp.name, "xvfb.log"), "w")
        self.addCleanup(self.log.close)

    def fake(self, script):
        path = os.path.join(self.tmp.name, "Xvfb")
        with open(path, "w") as f:
            f.write("#!/bin/bash\n" + script)
        os.chmod(path, os.stat(path).st_mode | stat.S_IXUSR)
        os.environ["AMVS_XVFB"] = path
        self.addCleanup(os.environ.pop, "AMVS_XVFB", None)

    def test_display_from_displayfd(self):
        # -displayfd N: the server writes its display number there once it is up.
        self.fake('echo "$*" > "$(dirname "$0")/args"\necho 7 >&$2\nexec sleep 30\n')
        proc, display = shot.start_xvfb((640, 400), 10.0, self.log)
        try:
            self.assertEqual(display, ":7")
            with open(os.path.join(self.tmp.name, "args")) as f:
                args = f.read().split()
            self.assertEqual(args[2:], ["-screen", "0", "640x400x24", "-nolisten", "tcp",
                                        "+extension", "GLX", "-noreset"])
        finally:
            shot.stop(proc)
        self.assertIsNotNone(proc.returncode)

    def test_exit_is_named(self):
        self.fake("exit 1\n")
        t0 = time.time()
        with self.assertRaisesRegex(shot.ScreenshotError, r"Xvfb failed to start: it exited \(1\)"):
            shot.start_xvfb((640, 400), 30.0, self.log)
        self.assertLess(time.time() - t0, 15.0)

    def test_hang_is_bounded(self):
        self.fake("exec sleep 30\n")
        t0 = time.time()
        with self.assertRaisesRegex(shot.ScreenshotError, "no display within 1 s"):
            shot.start_xvfb((640, 400), 1.0, self.log)
        self.assertLess(time.time() - t0, 15.0)

    def test_not_installed(self):
        os.environ["AMVS_XVFB"] = os.path.join(self.tmp.name, "no_such_xvfb")
        self.addCleanup(os.environ.pop, "AMVS_XVFB", None)
        with self.assertRaisesRegex(shot.ScreenshotError, "not installed"):
            shot.start_xvfb((640, 400), 1.0, self.log)


if __name__ == "__main__":
    if any(a.startswith("--gtest_output=xml:") for a in sys.argv):
        import rosunit  # make test: JUnit XML for catkin_test_results
        rosunit.unitrun("active_mvs", "screenshot", "__main__")
    else:
        unittest.main(verbosity=2)
