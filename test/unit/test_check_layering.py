#!/usr/bin/python3
"""Unit test of scripts/check_layering.py: the check must fail on each kind of violation
and pass on a clean tree (so the layering rule is a check that can fail)."""
import os
import subprocess
import sys
import tempfile
import unittest

SCRIPT = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "..", "scripts",
                      "check_layering.py")


def run_on(files):
    with tempfile.TemporaryDirectory() as root:
        for rel, text in files.items():
            path = os.path.join(root, rel)
            os.makedirs(os.path.dirname(path), exist_ok=True)
            with open(path, "w") as f:
                f.write(text)
        p = subprocess.run(["/usr/bin/python3", SCRIPT, root], capture_output=True, text=True)
        return p.returncode, p.stderr


class CheckLayeringTest(unittest.TestCase):
    def test_clean_tree_passes(self):
        rc, err = run_on({
            "src/depth/a.cpp": '#include "active_mvs/common/pinhole_camera.h"\n#include <opencv2/core.hpp>\n',
            "src/ros/b.cpp": "#include <ros/ros.h>\n",  # the ROS layer may use ROS
        })
        self.assertEqual(rc, 0, err)

    def test_ros_header_in_core_fails(self):
        rc, err = run_on({"src/depth/a.cpp": "#include <ros/ros.h>\n"})
        self.assertEqual(rc, 1)
        self.assertIn("src/depth/a.cpp:1", err)
        self.assertIn("ROS header", err)

    def test_message_header_in_core_header_fails(self):
        rc, err = run_on({"include/active_mvs/common/x.h": '#include <sensor_msgs/Image.h>\n'})
        self.assertEqual(rc, 1)
        rc, err = run_on({"include/active_mvs/common/x.h": '#include "active_mvs/Keyframe.h"\n'})
        self.assertEqual(rc, 1)
        self.assertIn("generated message", err)

    def test_later_module_fails(self):
        rc, err = run_on({"src/common/a.cpp": '#include "active_mvs/planning/gtsp.h"\n'})
        self.assertEqual(rc, 1)
        self.assertIn("comes after it", err)

    def test_module_order(self):
        # planning comes after eval (its target surfaces mesh through eval's PoissonMesher),
        # so planning may include eval and eval may not include planning.
        rc, err = run_on({"src/planning/a.cpp": '#include "active_mvs/eval/poisson_mesher.h"\n'})
        self.assertEqual(rc, 0, err)
        rc, err = run_on({"src/eval/a.cpp": '#include "active_mvs/planning/gtsp.h"\n'})
        self.assertEqual(rc, 1)
        self.assertIn("comes after it", err)

    def test_ros_layer_in_core_fails(self):
        rc, err = run_on({"src/eval/a.cpp": '#include "active_mvs/ros/conversions.h"\n'})
        self.assertEqual(rc, 1)

    def test_the_real_tree_is_clean(self):
        p = subprocess.run(["/usr/bin/python3", SCRIPT], capture_output=True, text=True)
        self.assertEqual(p.returncode, 0, p.stderr)


if __name__ == "__main__":
    import rosunit
    rosunit.unitrun("active_mvs", "check_layering", CheckLayeringTest)
