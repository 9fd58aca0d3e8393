#!/usr/bin/python3
"""rostest of depth_node in mode ground_truth (issue 15 #1). A keyframe whose true depth has
arrived gets a depth map; one whose true depth never comes (a later one has come) and one
with a NaN pose get none, and are reported on depth/skipped, so that volumetric_node, the
last node to finish a keyframe in these missions, can acknowledge them for the simulator's
gate (whose acks now release only their own id). Every keyframe is acknowledged on
depth/ack, each by its own id. The true depth maps are sent first and the keyframes only
once depth_node's own statistics (getBusStats) count them as received, so the order does
not depend on scheduling."""
import sys
import threading
import time
import unittest

import numpy as np
import rospy
import rostest
from sensor_msgs.msg import CameraInfo, Image
from std_msgs.msg import UInt32

from status_wait import messages_received, wait_for
from active_mvs.msg import DepthMap, Keyframe

NODE = "/depth_node"
W, H = 32, 24


def image(stamp, encoding, data, step):
    msg = Image()
    msg.header.stamp = stamp
    msg.header.frame_id = "camera_left_optical"
    msg.height, msg.width, msg.encoding, msg.step = H, W, encoding, step
    msg.data = data.tobytes()
    return msg


def true_depth(stamp):
    return image(stamp, "32FC1", np.full((H, W), 4.0, dtype=np.float32), 4 * W)


def keyframe(kf_id, stamp, nan_pose=False):
    kf = Keyframe(id=kf_id)
    kf.header.stamp = stamp
    kf.header.frame_id = "world"
    kf.pose.orientation.w = 1.0
    if nan_pose:
        kf.pose.position.x = float("nan")
    gray = (np.arange(W * H, dtype=np.uint32).reshape(H, W) * 37 % 251).astype(np.uint8)
    kf.image = image(stamp, "mono8", gray, W)
    info = CameraInfo()
    info.header = kf.image.header
    info.width, info.height = W, H
    info.distortion_model = "plumb_bob"
    info.D = [0.0] * 5
    info.K = [20.0, 0.0, 15.5, 0.0, 20.0, 11.5, 0.0, 0.0, 1.0]
    info.R = [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0]
    info.P = [20.0, 0.0, 15.5, 0.0, 0.0, 20.0, 11.5, 0.0, 0.0, 0.0, 1.0, 0.0]
    kf.camera_info = info
    return kf


class GroundTruthDepthTest(unittest.TestCase):
    def setUp(self):
        self.lock = threading.Lock()
        self.maps, self.skipped, self.acks = [], [], []
        self.subscribers = [
            rospy.Subscriber("depth/depth_map", DepthMap, self.store(self.maps, "keyframe_id"),
                             queue_size=10),
            rospy.Subscriber("depth/skipped", UInt32, self.store(self.skipped, "data"),
                             queue_size=10),
            rospy.Subscriber("depth/ack", UInt32, self.store(self.acks, "data"), queue_size=10)]
        self.depth_pub = rospy.Publisher("ground_truth/depth", Image, queue_size=10)
        self.keyframe_pub = rospy.Publisher("slam/keyframe", Keyframe, queue_size=10)

    def store(self, into, field):
        def callback(msg):
            with self.lock:
                into.append(getattr(msg, field))
        return callback

    def test_skipped_keyframes_are_reported(self):
        # Every connection made before anything is sent (rospy counts a subscription's
        # connection once the publisher has answered its header).
        self.assertTrue(wait_for(lambda: self.depth_pub.get_num_connections() > 0 and
                                 self.keyframe_pub.get_num_connections() > 0 and
                                 all(s.get_num_connections() > 0 for s in self.subscribers),
                                 20.0))
        received = messages_received(NODE, "/ground_truth/depth")
        for t in (1.0, 2.0):
            self.depth_pub.publish(true_depth(rospy.Time.from_sec(t)))
        self.assertTrue(wait_for(
            lambda: messages_received(NODE, "/ground_truth/depth") >= received + 2, 20.0))
        self.keyframe_pub.publish(keyframe(5, rospy.Time.from_sec(1.0)))
        self.keyframe_pub.publish(keyframe(6, rospy.Time.from_sec(1.5)))  # its true depth: never
        self.keyframe_pub.publish(keyframe(7, rospy.Time.from_sec(2.0), nan_pose=True))
        self.assertTrue(wait_for(lambda: len(self.acks) >= 3 and len(self.skipped) >= 2, 20.0),
                        "acks %s, skipped %s" % (self.acks, self.skipped))
        with self.lock:
            self.assertEqual(self.acks, [5, 6, 7])
            self.assertEqual(self.skipped, [6, 7])
            self.assertEqual(self.maps, [5])


if __name__ == "__main__":
    rospy.init_node("depth_ground_truth_test")
    rostest.rosrun("active_mvs", "depth_ground_truth", GroundTruthDepthTest, sys.argv)
