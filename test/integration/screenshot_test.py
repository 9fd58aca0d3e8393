#!/usr/bin/python3
"""rostest of scripts/screenshot (test/integration/screenshot.test): this node publishes a
small coloured surfel cloud on surfel/surfels (latched PointCloud2: a red, a green and a blue
wall of a box), occupied voxels on octomap/occupied, a frontier cluster on octomap/frontiers
and planner markers (a yellow line strip
and orange points) on planner/markers, writes a flown path, then runs scripts/screenshot with
real rviz under Xvfb and checks that each PNG exists, has the asked size and shows the data:
enough pixels off the background, distinct colours, and the walls', the path's and the
markers' own colours where rviz drew them. Then the failure paths: a view without data is
reported missing by name (exit 1, the other views still saved), and an Xvfb or an rviz that
cannot start is an exit 2 naming it, within the time limit.
"""
import os
import struct
import subprocess
import sys
import tempfile
import time
import unittest

import numpy as np
import rospy
from geometry_msgs.msg import Point
from sensor_msgs.msg import PointCloud2, PointField
from std_msgs.msg import ColorRGBA
from visualization_msgs.msg import Marker, MarkerArray

REPO = os.path.normpath(os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", ".."))
sys.path.insert(0, os.path.join(REPO, "scripts"))
import screenshot as shot  # noqa: E402

SCREENSHOT = os.path.join(REPO, "scripts", "screenshot")
SIZE = (480, 320)
# Each run's limit on every wait (the machine may be loaded): generous, never reached when
# things work.
TIMEOUT_S = "90"
WALLS = {"red": (230, 30, 30), "green": (30, 220, 30), "blue": (40, 60, 240)}


def walls_cloud():
    """Three 4 x 3 m walls of a box around the origin (x = 2, y = 2, x = -2), 5 cm apart, each
    in one colour: x y z rgb (float32, rgb packed as PCL does)."""
    rows = []
    s = np.arange(-2.0, 2.0, 0.05)
    h = np.arange(0.0, 3.0, 0.05)
    for (name, fixed, value) in (("red", 0, 2.0), ("green", 1, 2.0), ("blue", 0, -2.0)):
        r, g, b = WALLS[name]
        rgb = struct.unpack("<f", struct.pack("<I", (r << 16) | (g << 8) | b))[0]
        for u in s:
            for z in h:
                p = [u, u, z]
                p[fixed] = value
                rows.append((p[0], p[1], z, rgb))
    data = np.asarray(rows, np.float32)
    msg = PointCloud2()
    msg.header.frame_id = "world"
    msg.height, msg.width = 1, len(rows)
    msg.fields = [PointField(n, 4 * i, PointField.FLOAT32, 1) for i, n in enumerate("xyz")]
    msg.fields.append(PointField("rgb", 12, PointField.FLOAT32, 1))
    msg.is_bigendian = False
    msg.point_step, msg.row_step = 16, 16 * len(rows)
    msg.is_dense = True
    msg.data = data.tobytes()
    return msg


def occupied_cloud():
    """A 2 x 2 x 2 m block of 0.2 m voxel centres: x y z."""
    g = np.arange(-1.0, 1.0, 0.2) + 0.1
    pts = np.array([(x, y, z + 1.0) for x in g for y in g for z in g], np.float32)
    msg = PointCloud2()
    msg.header.frame_id = "world"
    msg.height, msg.width = 1, len(pts)
    msg.fields = [PointField(n, 4 * i, PointField.FLOAT32, 1) for i, n in enumerate("xyz")]
    msg.point_step, msg.row_step = 12, 12 * len(pts)
    msg.is_dense = True
    msg.data = pts.tobytes()
    return msg


def frontier_markers():
    """One frontier cluster as volumetric_node sends it: DELETEALL, then a magenta cube list
    (0.2 m cubes) on top of the block of occupied voxels."""
    out = MarkerArray()
    clear = Marker()
    clear.header.frame_id = "world"
    clear.ns, clear.action = "frontiers", Marker.DELETEALL
    out.markers.append(clear)
    m = Marker()
    m.header.frame_id = "world"
    m.ns, m.id, m.type, m.action = "frontiers", 0, Marker.CUBE_LIST, Marker.ADD
    m.pose.orientation.w = 1.0
    m.scale.x = m.scale.y = m.scale.z = 0.2
    m.color = ColorRGBA(1.0, 0.0, 1.0, 1.0)
    for x in np.arange(-0.9, 1.0, 0.2):
        for y in np.arange(-0.9, 1.0, 0.2):
            m.points.append(Point(x, y, 2.1))
    out.markers.append(m)
    return out


def planner_markers():
    """A yellow line strip (the tour) and orange points (clusters)."""
    out = MarkerArray()
    for i, (ns, kind, colour) in enumerate((("tour", Marker.LINE_STRIP, (1.0, 0.9, 0.1)),
                                            ("clusters", Marker.POINTS, (1.0, 0.6, 0.0)))):
        m = Marker()
        m.header.frame_id = "world"
        m.ns, m.id, m.type, m.action = ns, 0, kind, Marker.ADD
        m.pose.orientation.w = 1.0
        m.scale.x = m.scale.y = m.scale.z = 0.15
        m.color = ColorRGBA(colour[0], colour[1], colour[2], 1.0)
        for k in range(24):
            a = 2.0 * np.pi * k / 24.0
            m.points.append(Point(4.0 * np.cos(a), 4.0 * np.sin(a), 1.0 + i))
        out.markers.append(m)
    return out


def colour_pixels(rgb, colour, tolerance=60):
    """Pixels within tolerance (max over R, G, B) of colour."""
    return int((np.abs(rgb.astype(int) - np.asarray(colour)).max(axis=2) < tolerance).sum())


def run_screenshot(out, views, extra_env=None, timeout_s=TIMEOUT_S, extra_args=()):
    env = dict(os.environ, PATH="/usr/bin:" + os.environ.get("PATH", ""))
    env.update(extra_env or {})
    t0 = time.time()
    r = subprocess.run([SCREENSHOT, "--out", out, "--views", views, "--size",
                        "%dx%d" % SIZE, "--timeout-s", timeout_s] + list(extra_args), env=env,
                       capture_output=True, text=True, timeout=300)
    return r, time.time() - t0


def write_path(path):
    """A square flown path around the walls (trajectory.csv's format), 10 m across."""
    with open(path, "w") as f:
        f.write("t_s,x_m,y_m,z_m\n")
        for t, (x, y) in enumerate(((-5, -5), (5, -5), (5, 5), (-5, 5), (-5, -4))):
            f.write("%d,%d,%d,1.5\n" % (t, x, y))


class ScreenshotTest(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        rospy.init_node("screenshot_test", disable_signals=True)
        cls.pubs = [rospy.Publisher("surfel/surfels", PointCloud2, queue_size=1, latch=True),
                    rospy.Publisher("octomap/occupied", PointCloud2, queue_size=1, latch=True),
                    rospy.Publisher("octomap/frontiers", MarkerArray, queue_size=1, latch=True),
                    rospy.Publisher("planner/markers", MarkerArray, queue_size=1, latch=True)]
        for pub, msg in zip(cls.pubs, (walls_cloud(), occupied_cloud(), frontier_markers(),
                                       planner_markers())):
            pub.publish(msg)

    def setUp(self):
        self.tmp = tempfile.TemporaryDirectory(prefix="amvs_screenshot_test_")
        self.addCleanup(self.tmp.cleanup)
        self.out = self.tmp.name

    def image(self, name):
        from PIL import Image
        path = os.path.join(self.out, name + ".png")
        self.assertTrue(os.path.isfile(path), "%s not written" % path)
        im = Image.open(path)
        self.assertEqual(im.size, SIZE)
        return np.asarray(im.convert("RGB"))

    def test_the_model_and_the_path_are_drawn_by_rviz(self):
        csv = os.path.join(self.out, "trajectory.csv")
        write_path(csv)
        r, wall_s = run_screenshot(self.out, "model,trajectory", extra_args=["--path", csv])
        self.assertEqual(r.returncode, 0, r.stdout + r.stderr)
        print("screenshot: model and trajectory in %.1f s" % wall_s)
        model = self.image("model")
        self.assertGreater(shot.content_pixels(model), 3000)
        self.assertGreaterEqual(shot.distinct_colours(model), 3)  # flat colours: no anti-aliasing
        # All three walls are seen from the south-east (the blue one through the gap).
        for name, colour in WALLS.items():
            self.assertGreater(colour_pixels(model, colour), 300, name)
        # From above: the path (rviz's Path display, 255 200 0) around the walls.
        trajectory = self.image("trajectory")
        self.assertGreater(colour_pixels(trajectory, (255, 200, 0), 40), 300)
        self.assertGreater(colour_pixels(trajectory, WALLS["green"]), 100)

    def test_the_map_and_the_markers_are_drawn_a_view_without_data_named(self):
        # No --path: the trajectory view has nothing to draw; the others still do.
        r, _ = run_screenshot(self.out, "octomap,planner,trajectory")
        self.assertEqual(r.returncode, 1, r.stdout + r.stderr)
        self.assertIn("trajectory missing: no flown path (--path trajectory.csv)", r.stdout)
        self.assertFalse(os.path.exists(os.path.join(self.out, "trajectory.png")))
        # The occupied block (grey-blue boxes, shaded) with the magenta frontier on its top.
        octomap = self.image("octomap")
        self.assertGreater(shot.content_pixels(octomap), 3000)
        self.assertGreater(colour_pixels(octomap, (150, 160, 185), 50), 1000)
        self.assertGreater(colour_pixels(octomap, (255, 0, 255), 80), 500)
        planner = self.image("planner")
        self.assertGreater(colour_pixels(planner, (255, 230, 25)), 100)  # the tour
        self.assertGreater(colour_pixels(planner, (255, 153, 0), 40), 50)  # the clusters

    def test_no_xvfb_is_exit_2_naming_it(self):
        r, wall_s = run_screenshot(self.out, "model", {"AMVS_XVFB": "/bin/false"})
        self.assertEqual(r.returncode, 2, r.stdout + r.stderr)
        self.assertIn("Xvfb failed to start", r.stdout)
        self.assertLess(wall_s, 60.0)
        self.assertEqual(os.listdir(self.out), [])

    def test_rviz_that_cannot_start_is_exit_2_naming_it(self):
        r, wall_s = run_screenshot(self.out, "model", {"AMVS_RVIZ": "/bin/false"})
        self.assertEqual(r.returncode, 2, r.stdout + r.stderr)
        self.assertIn("rviz failed to start (exit 1)", r.stdout)
        self.assertLess(wall_s, 60.0)


if __name__ == "__main__":
    import rostest
    rostest.rosrun("active_mvs", "screenshot_rviz", ScreenshotTest)
