#!/usr/bin/python3
"""Hostile input to a running mission (issue 15): while the small mission flies (the whole
pipeline of mission.launch in lockstep, planner `ours`, true depth, 188x120 images), every
malformed message of the list below goes to the topics the nodes read: bad encodings,
truncated and empty images, NaN and zero-quaternion poses, mismatched arrays, broken point
clouds and octrees, bad trajectories, stray acknowledgements. Then each node must still be
alive and still do its work on the mission's own messages: slam_node's poses, depth_node's
acknowledgements, surfel_node's depth-map count, volumetric_node's map, the planner's status
and acknowledgements, the simulator's clock and accepted trajectories. The count of inputs
tried is printed (and must be at least MIN_INPUTS)."""
import math
import struct
import sys
import time
import unittest

import rospy
import rosnode
from geometry_msgs.msg import Pose, PoseStamped, Transform, Twist
from nav_msgs.msg import Odometry
from sensor_msgs.msg import CameraInfo, Image, PointCloud2, PointField
from std_msgs.msg import UInt32
from trajectory_msgs.msg import MultiDOFJointTrajectory, MultiDOFJointTrajectoryPoint

from active_mvs.msg import (DepthMap, Keyframe, KeyframePoses, MissionStatus, Octomap,
                            PlannerAck, ViewTarget, ViewTargets)

sys.path.insert(0, __file__.rsplit("/", 1)[0])
from status_wait import counter, wait_for  # noqa: E402

NAN = float("nan")
MIN_INPUTS = 70
NODES = ("/mav_simulator", "/slam_node", "/depth_node", "/surfel_node", "/volumetric_node",
         "/planner_node", "/pipeline_monitor")
W, H = 188, 120


def camera_info(w=W, h=H, f=94.0):
    c = CameraInfo()
    c.header.frame_id = "camera"
    c.width, c.height = w, h
    c.K = [f, 0, w / 2.0, 0, f, h / 2.0, 0, 0, 1]
    c.P = [f, 0, w / 2.0, 0, 0, f, h / 2.0, 0, 0, 0, 1, 0]
    c.R = [1, 0, 0, 0, 1, 0, 0, 0, 1]
    c.distortion_model = "plumb_bob"
    c.D = [0.0] * 5
    return c


def image(encoding="mono8", w=W, h=H, bytes_per_px=1, data=None, step=None):
    m = Image()
    m.header.frame_id = "camera"
    m.width, m.height, m.encoding = w, h, encoding
    m.step = w * bytes_per_px if step is None else step
    m.data = bytes((x * 7 + y * 13) % 251 for y in range(h) for x in range(w * bytes_per_px)) \
        if data is None else data
    return m


def float_image(value, w=W, h=H, encoding="32FC1"):
    return image(encoding, w, h, 4, struct.pack("<%df" % (w * h), *([value] * (w * h))))


def pose(x=0.0, y=-6.0, z=1.5, qw=1.0, qx=0.0):
    p = Pose()
    p.position.x, p.position.y, p.position.z = x, y, z
    p.orientation.w, p.orientation.x = qw, qx
    return p


def keyframe(kid=4000000000, **changes):
    k = Keyframe()
    k.header.frame_id = "world"
    k.id = kid
    k.pose = pose()
    k.image = image()
    k.camera_info = camera_info()
    for name, value in changes.items():
        setattr(k, name, value)
    return k


def depth_map(kid=4000000001, **changes):
    d = DepthMap()
    d.header.frame_id = "world"
    d.keyframe_id = kid
    d.pose = pose()
    d.camera_info = camera_info()
    d.depth = float_image(5.0)
    d.variance = float_image(0.01)
    d.image = image()
    d.flags = image(data=bytes([1]) * (W * H))
    for name, value in changes.items():
        setattr(d, name, value)
    return d


def cloud(fields=("x", "y", "z"), datatype=PointField.FLOAT32, point_step=12, width=10,
          data=None, row_step=None, offsets=None):
    c = PointCloud2()
    c.header.frame_id = "world"
    c.height, c.width = 1, width
    c.fields = [PointField(name=n, offset=(offsets[i] if offsets else 4 * i), datatype=datatype,
                           count=1) for i, n in enumerate(fields)]
    c.point_step = point_step
    c.row_step = point_step * width if row_step is None else row_step
    c.data = (struct.pack("<%df" % (3 * width), *([1.0] * (3 * width))) if data is None else data)
    c.is_dense = False
    return c


def trajectory(points):
    t = MultiDOFJointTrajectory()
    t.header.frame_id = "world"
    t.joint_names = ["base_link"]
    for secs, transforms in points:
        p = MultiDOFJointTrajectoryPoint()
        p.time_from_start = rospy.Duration(secs)
        p.transforms = transforms
        t.points.append(p)
    return t


def tf(x=0.0, y=-6.0, z=1.5, qw=1.0):
    t = Transform()
    t.translation.x, t.translation.y, t.translation.z = x, y, z
    t.rotation.w = qw
    return t


def pose_stamped(p, secs):
    m = PoseStamped()
    m.header.frame_id = "world"
    m.header.stamp = rospy.Time.from_sec(secs)
    m.pose = p
    return m


def odometry(p, secs):
    o = Odometry()
    o.header.frame_id = "world"
    o.header.stamp = rospy.Time.from_sec(secs)
    o.pose.pose = p
    return o


def hostile_inputs():
    """(topic, type, message, what) of every malformed input."""
    out = []

    def add(topic, cls, msg, what):
        out.append((topic, cls, msg, what))

    # slam/keyframe -> depth_node, pipeline_monitor, the simulator's gate
    kf = lambda **c: add("slam/keyframe", Keyframe, keyframe(**c), "keyframe: " + str(list(c)))
    kf(image=image("bogus8"))
    kf(image=image(data=b"\x01" * 100))                           # truncated
    kf(image=image(w=0, h=0, data=b""))
    kf(image=image(step=10))                                       # step < width
    kf(image=image("32FC1", bytes_per_px=4))
    kf(image=image(data=bytes(W * H)))                             # black
    kf(pose=pose(x=NAN))
    kf(pose=pose(qw=0.0))
    kf(pose=pose(x=1e12))
    kf(camera_info=camera_info(f=0.0))
    kf(camera_info=camera_info(w=400, h=300))                      # size mismatch
    kf(covisible_ids=[1, 2, 3], covisible_weights=[5])
    kf(covisible_ids=[0xFFFFFFFF] * 1000, covisible_weights=[0xFFFFFFFF] * 1000)
    # depth/depth_map -> surfel_node, volumetric_node, pipeline_monitor
    dm = lambda **c: add("depth/depth_map", DepthMap, depth_map(**c), "depth map: " + str(list(c)))
    dm(depth=image())                                              # mono8 depth
    dm(depth=image("32FC1", bytes_per_px=4, data=b"\x00" * 16))    # truncated
    dm(variance=float_image(0.01, w=W // 2))                       # size mismatch
    dm(flags=float_image(1.0))                                     # flags as floats
    dm(image=image(w=W // 2))                                      # image size mismatch
    dm(depth=image("32FC1", 0, 0, 4, b""))                         # 0x0
    dm(depth=float_image(float("inf")))
    dm(depth=float_image(-3.0))
    dm(depth=float_image(NAN))
    dm(variance=float_image(NAN))
    dm(variance=float_image(-1.0))
    dm(pose=pose(x=NAN))
    dm(pose=pose(qw=0.0))
    dm(pose=pose(x=1e7))                                           # far outside the box
    dm(camera_info=camera_info(f=0.0))
    dm(camera_info=camera_info(f=NAN))
    dm(camera_info=camera_info(w=0, h=0))
    # slam/keyframe_poses -> depth_node, surfel_node, volumetric_node
    kp = lambda what, **c: add("slam/keyframe_poses", KeyframePoses, KeyframePoses(**c),
                              "keyframe poses: " + what)
    kp("3 ids, 1 pose", ids=[1, 2, 3], poses=[pose()])
    kp("NaN pose", ids=[1], poses=[pose(x=NAN)])
    kp("zero quaternion", ids=[1], poses=[pose(qw=0.0)])
    kp("unknown ids", ids=[999999999, 4000000000], poses=[pose(), pose()])
    kp("huge quaternion", ids=[1], poses=[pose(qw=1e30, qx=1e30)])
    kp("empty loop closure", loop_closure=True)
    kp("loop closure 2 ids 0 poses", ids=[1, 2], loop_closure=True)
    # planner/view_targets -> depth_node
    vt = lambda what, targets: add("planner/view_targets", ViewTargets,
                                   ViewTargets(targets=targets), "view targets: " + what)
    bad_target = ViewTarget(segment=1, reference_view=pose())
    bad_target.target.x = NAN
    vt("NaN target", [bad_target])
    vt("NaN view", [ViewTarget(segment=1, reference_view=pose(x=NAN))])
    vt("zero quaternion", [ViewTarget(segment=1, reference_view=pose(qw=0.0))])
    vt("none", [])
    vt("5000 targets", [ViewTarget(segment=i, reference_view=pose()) for i in range(5000)])
    # surfel/surfels -> volumetric_node, planner_node
    sc = lambda what, msg: add("surfel/surfels", PointCloud2, msg, "surfels: " + what)
    sc("no x", cloud(fields=("y", "z", "w")))
    sc("point_step 0", cloud(point_step=0))
    sc("data short", cloud(data=b"\x00" * 7))
    sc("row_step wrong", cloud(row_step=5))
    sc("uint8 fields", cloud(datatype=PointField.UINT8))
    sc("NaN points", cloud(data=struct.pack("<30f", *([NAN] * 30))))
    sc("huge width, no data", cloud(width=2 ** 31, data=b"", row_step=0xFFFFFFF0))
    sc("offsets past the point", cloud(offsets=(0, 40, 80)))
    # octomap/binary -> planner_node
    om = lambda what, **c: add("octomap/binary", Octomap, Octomap(**c), "octomap: " + what)
    om("not binary", binary=False, id="OcTree", resolution=0.2, data=[1, 2, 3])
    om("ColorOcTree", binary=True, id="ColorOcTree", resolution=0.2, data=[0] * 10)
    om("garbage", binary=True, id="OcTree", resolution=0.2,
       data=[(i * 37) % 256 - 128 for i in range(5000)])
    om("resolution 0", binary=True, id="OcTree", resolution=0.0, data=[])
    om("resolution NaN", binary=True, id="OcTree", resolution=NAN, data=[])
    om("resolution 0.05", binary=True, id="OcTree", resolution=0.05, data=[])
    # slam/pose -> planner_node, the simulator's gate
    sp = lambda what, msg: add("slam/pose", PoseStamped, msg, "slam pose: " + what)
    sp("NaN", pose_stamped(pose(x=NAN), 1.0))
    sp("zero quaternion", pose_stamped(pose(qw=0.0), 1.0))
    sp("stamp 0", pose_stamped(pose(), 0.0))
    # command/trajectory -> the simulator
    tr = lambda what, msg: add("command/trajectory", MultiDOFJointTrajectory, msg,
                               "trajectory: " + what)
    tr("no points", trajectory([]))
    tr("no transform", trajectory([(1.0, [])]))
    tr("NaN", trajectory([(1.0, [tf(x=NAN)])]))
    tr("time going back", trajectory([(2.0, [tf()]), (1.0, [tf(x=1.0)])]))
    tr("two transforms", trajectory([(1.0, [tf(), tf()])]))
    tr("outside the box", trajectory([(1.0, [tf(x=1e6)])]))
    tr("zero quaternion", trajectory([(1.0, [tf(qw=0.0)])]))
    bad_vel = trajectory([(1.0, [tf()])])
    bad_vel.points[0].velocities = [Twist(), Twist(), Twist()]
    tr("3 velocities", bad_vel)
    # stereo images, camera info and odometry -> slam_node
    add("stereo/left/image_raw", Image, image("bogus8"), "left image: encoding")
    add("stereo/left/image_raw", Image, image(data=b"\x00"), "left image: truncated")
    add("stereo/left/image_raw", Image, image(w=0, h=0, data=b""), "left image: 0x0")
    add("stereo/left/image_raw", Image, image(w=40, h=30), "left image: size mismatch")
    add("stereo/left/camera_info", CameraInfo, camera_info(f=0.0), "camera info: K zero")
    add("stereo/left/camera_info", CameraInfo, camera_info(f=NAN), "camera info: K NaN")
    add("ground_truth/odometry", Odometry, odometry(pose(x=NAN), 1.0), "odometry: NaN")
    add("ground_truth/odometry", Odometry, odometry(pose(qw=0.0), 1.0), "odometry: quaternion")
    # stray acknowledgements -> the simulator's gate
    add("volumetric/ack", UInt32, UInt32(0), "volumetric ack 0 (already done)")
    add("volumetric/ack", UInt32, UInt32(0xFFFFFFFF), "volumetric ack 0xFFFFFFFF")
    add("volumetric/ack", UInt32, UInt32(3999999999), "volumetric ack of no keyframe")
    add("planner/ack", PlannerAck, PlannerAck(stamp=rospy.Time(0), trajectories=0),
        "planner ack stamp 0")
    return out


class HostileInputTest(unittest.TestCase):
    def setUp(self):
        self.sim = self.planner = None
        self.planner_acks = self.depth_acks = self.slam_poses = self.received = 0
        self.octomaps = 0
        rospy.Subscriber("sim/status", MissionStatus, self._sim)
        rospy.Subscriber("planner/status", MissionStatus, self._planner)
        rospy.Subscriber("planner/ack", PlannerAck, lambda m: self._count("planner_acks"))
        rospy.Subscriber("volumetric/ack", UInt32, lambda m: self._count("depth_acks"))
        rospy.Subscriber("slam/pose", PoseStamped, lambda m: self._count("slam_poses"))
        rospy.Subscriber("octomap/binary", Octomap, lambda m: self._count("octomaps"))
        rospy.Subscriber("surfel/received", UInt32, self._received)

    def _sim(self, m):
        self.sim = m

    def _planner(self, m):
        self.planner = m

    def _count(self, name):
        setattr(self, name, getattr(self, name) + 1)

    def _received(self, m):
        self.received = m.data

    def snapshot(self):
        return dict(planner_acks=self.planner_acks, depth_acks=self.depth_acks,
                    slam_poses=self.slam_poses, octomaps=self.octomaps, received=self.received,
                    flight_s=self.sim.flight_time_s if self.sim else 0.0,
                    accepted=counter(self.sim.message, "trajectories_accepted") if self.sim else 0)

    def test_every_node_survives_hostile_input_and_goes_on(self):
        # The mission is under way: the planner flies and the depth maps reach surfel_node.
        self.assertTrue(wait_for(lambda: self.planner is not None and self.received >= 3 and
                                 self.planner.state != MissionStatus.STATE_WAITING, 300.0),
                        "the mission did not get going")
        inputs = hostile_inputs()
        publishers = {}
        for topic, cls, _, _ in inputs:
            if topic not in publishers:
                publishers[topic] = rospy.Publisher(topic, cls, queue_size=100)
        # Every topic has its readers connected before anything is sent.
        self.assertTrue(wait_for(lambda: all(p.get_num_connections() > 0
                                             for p in publishers.values()), 30.0),
                        [t for t, p in publishers.items() if p.get_num_connections() == 0])
        before = self.snapshot()
        for topic, _, msg, _ in inputs:
            publishers[topic].publish(msg)
            time.sleep(0.02)
        sys.stderr.write("hostile_input_test: %d malformed inputs on %d topics\n" %
                         (len(inputs), len(publishers)))
        self.assertGreaterEqual(len(inputs), MIN_INPUTS)
        # Every node still runs ...
        time.sleep(2.0)
        for node in NODES:
            self.assertTrue(rosnode.rosnode_ping(node, max_count=1, verbose=False), node)
        # ... and goes on with the mission: the simulator's clock and flight, slam_node's
        # poses, the depth chain's acks and depth maps, the map, the planner's answers.
        def went_on():
            now = self.snapshot()
            return all(now[k] > before[k] for k in ("planner_acks", "depth_acks", "slam_poses",
                                                   "octomaps", "received", "flight_s"))
        self.assertTrue(wait_for(went_on, 120.0), (before, self.snapshot()))
        # The simulator still takes the planner's trajectories after the malformed ones.
        accepted = self.snapshot()["accepted"]
        self.assertTrue(wait_for(lambda: self.snapshot()["accepted"] > accepted, 120.0),
                        "the simulator took no trajectory of the planner's after the hostile ones")
        for node in NODES:
            self.assertTrue(rosnode.rosnode_ping(node, max_count=1, verbose=False), node)


if __name__ == "__main__":
    import rostest
    rospy.init_node("hostile_input_test")
    rostest.rosrun("active_mvs", "hostile_input", HostileInputTest)
