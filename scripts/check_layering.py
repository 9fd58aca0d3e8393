#!/usr/bin/python3
"""Enforces the module dependency rule of docs/architecture.md.

The core modules, in order: common, sim, slam, depth, surfel, volumetric, eval, planning.
A core file (include/active_mvs/<module>/ or src/<module>/) may include only headers of
its own module or of modules listed before it, never a later module, never the ROS
layer (active_mvs/ros/), never generated messages (active_mvs/<Msg>.h), and never a ROS
header (ros/..., sensor_msgs/..., tf2_ros/..., cv_bridge/..., pcl_conversions/..., ...).

Usage: check_layering.py [ROOT]   (ROOT defaults to the package root)
Exit 0 when clean; 1 with one line per violation (file:line: reason) otherwise.
"""
import os
import re
import sys

MODULES = ["common", "sim", "slam", "depth", "surfel", "volumetric", "eval", "planning"]

# Header prefixes that belong to ROS (roscpp, message packages, ROS-only libraries).
ROS_PREFIXES = (
    "ros/", "roscpp/", "rosbag/", "rosconsole/", "rostest/", "rospack/", "roslib/", "xmlrpcpp/",
    "std_msgs/", "std_srvs/", "geometry_msgs/", "sensor_msgs/", "nav_msgs/", "trajectory_msgs/",
    "visualization_msgs/", "rosgraph_msgs/", "actionlib", "tf/", "tf2_ros/", "tf2_msgs/",
    "tf2_geometry_msgs/", "tf2_eigen/", "tf2_sensor_msgs/", "cv_bridge/", "image_transport/",
    "pcl_conversions/", "pcl_ros/", "message_filters/", "nodelet/", "pluginlib/", "rviz/",
    "dynamic_reconfigure/", "diagnostic_updater/", "eigen_conversions/", "octomap_msgs/",
    "octomap_ros/", "urdf/", "interactive_markers/", "topic_tools/",
)

INCLUDE_RE = re.compile(r'^\s*#\s*include\s*[<"]([^>"]+)[>"]')
SOURCE_EXT = (".h", ".hpp", ".hh", ".cpp", ".cc", ".cxx", ".inl", ".ipp")


def violation(module, header):
    """Returns the reason the include is forbidden in `module`, or None."""
    if header.startswith(ROS_PREFIXES):
        return "core module '%s' includes ROS header <%s>" % (module, header)
    if header.startswith("active_mvs/"):
        rest = header[len("active_mvs/"):]
        if "/" not in rest:
            return ("core module '%s' includes generated message header <%s>; convert in the "
                    "ros layer" % (module, header))
        other = rest.split("/", 1)[0]
        if other == "ros":
            return "core module '%s' includes the ROS layer <%s>" % (module, header)
        if other in MODULES and MODULES.index(other) > MODULES.index(module):
            return ("core module '%s' includes <%s> of module '%s', which comes after it"
                    % (module, header, other))
    return None


def core_files(root):
    for module in MODULES:
        for base in (os.path.join(root, "include", "active_mvs", module), os.path.join(root, "src", module)):
            for dirpath, _, names in os.walk(base):
                for name in sorted(names):
                    if name.endswith(SOURCE_EXT):
                        yield module, os.path.join(dirpath, name)


def check(root):
    problems = []
    for module, path in core_files(root):
        with open(path, encoding="utf-8", errors="replace") as f:
            for lineno, line in enumerate(f, 1):
                m = INCLUDE_RE.match(line)
                if not m:
                    continue
                reason = violation(module, m.group(1))
                if reason:
                    problems.append("%s:%d: %s" % (os.path.relpath(path, root), lineno, reason))
    return problems


def main(argv):
    root = argv[1] if len(argv) > 1 else os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    problems = check(root)
    for p in problems:
        print("layering: " + p, file=sys.stderr)
    if problems:
        print("layering: %d violation(s) of the module dependency rule (docs/architecture.md)"
              % len(problems), file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
