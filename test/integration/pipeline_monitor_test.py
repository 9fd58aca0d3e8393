#!/usr/bin/python3
"""rostest: the Python side of the message contract. Publishes a DepthMap and checks
that the pipeline monitor counted it in its MissionStatus."""
import math
import struct
import sys
import time
import unittest

import rospy
import rostest
from sensor_msgs.msg import CameraInfo, Image

from active_mvs.msg import DepthMap, MissionStatus


def make_depth_map(keyframe_id, width=40, height=30):
    f = 0.5 * width  # 90 degree horizontal field of view
    info = CameraInfo(width=width, height=height, distortion_model="plumb_bob", D=[0.0] * 5)
    info.K = [f, 0.0, 0.5 * (width - 1), 0.0, f, 0.5 * (height - 1), 0.0, 0.0, 1.0]
    depth = Image(width=width, height=height, encoding="32FC1", step=4 * width)
    depth.data = struct.pack("<%df" % (width * height), *([2.5] * (width * height - 1) + [math.nan]))
    msg = DepthMap(keyframe_id=keyframe_id, camera_info=info, depth=depth)
    msg.pose.orientation.w = 1.0
    msg.flags = Image(width=width, height=height, encoding="mono8", step=width,
                      data=bytes([DepthMap.FLAG_CONVERGED] * (width * height)))
    return msg


class PipelineMonitorPythonTest(unittest.TestCase):
    def test_depth_map_is_counted(self):
        statuses = []
        rospy.Subscriber("monitor/status", MissionStatus, statuses.append)
        pub = rospy.Publisher("depth/depth_map", DepthMap, queue_size=10)
        deadline = time.time() + 20.0
        while pub.get_num_connections() == 0 and time.time() < deadline:
            time.sleep(0.05)
        self.assertGreater(pub.get_num_connections(), 0, "monitor never subscribed")
        pub.publish(make_depth_map(3))
        while time.time() < deadline:
            if statuses and "depth_maps=1" in statuses[-1].message:
                break
            time.sleep(0.05)
        self.assertTrue(statuses, "no MissionStatus received")
        self.assertIn("depth_maps=1", statuses[-1].message)
        self.assertEqual(statuses[-1].state, MissionStatus.STATE_WAITING)  # no keyframe was sent
        self.assertEqual(DepthMap.FLAG_INTERPOLATED, 2)


if __name__ == "__main__":
    rospy.init_node("pipeline_monitor_test_py")
    rostest.rosrun("active_mvs", "pipeline_monitor_test_py", PipelineMonitorPythonTest, sys.argv)
