"""What a recorded flight (flight.bag of `scripts/mission --record`) must hold to be replayed
into depth_node / surfel_node / volumetric_node, and the checks that say what a bag lacks.
Shared by the player node (scripts/bag_player.py) and the replay supervisor
(scripts/replay_supervisor.py); test/unit/test_replay_bag.py tests the checks without ROS.

The checks work on plain data (topic -> (type, md5sum, count), keyframe-like objects with
the fields of active_mvs/Keyframe), so that only open_bag() and read_bag_contents() need
rosbag. A problem is a sentence naming the topic, the keyframe and the field.
"""
import math
import os

# The topics a replay plays, with their types. slam/keyframe is required (the keyframes are
# depth_node's input: left image, camera info, pose, covisibility); the others are played if
# recorded: pose updates, the planner's view targets (depth_node's reference selection), the
# statuses (flight time and path length of the replay's metrics), ground truth for the
# flown path and rviz.
KEYFRAME_TOPIC = "slam/keyframe"
REQUIRED_TOPICS = {KEYFRAME_TOPIC: "active_mvs/Keyframe"}
OPTIONAL_TOPICS = {
    "slam/keyframe_poses": "active_mvs/KeyframePoses",
    "planner/view_targets": "active_mvs/ViewTargets",
    "slam/pose": "geometry_msgs/PoseStamped",
    "stereo/left/camera_info": "sensor_msgs/CameraInfo",
    "stereo/right/camera_info": "sensor_msgs/CameraInfo",
    "ground_truth/odometry": "nav_msgs/Odometry",
    "command/trajectory": "trajectory_msgs/MultiDOFJointTrajectory",
    "planner/status": "active_mvs/MissionStatus",
    "sim/status": "active_mvs/MissionStatus",
    "monitor/status": "active_mvs/MissionStatus",
    "tf": "tf2_msgs/TFMessage",
    "tf_static": "tf2_msgs/TFMessage",
}
PLAYED_TOPICS = dict(REQUIRED_TOPICS, **OPTIONAL_TOPICS)
# Image encodings depth_node reads (its grayFromImage).
IMAGE_ENCODINGS = ("mono8", "rgb8", "bgr8", "rgba8", "bgra8")
BYTES_PER_PIXEL = {"mono8": 1, "rgb8": 3, "bgr8": 3, "rgba8": 4, "bgra8": 4}


class BagError(Exception):
    """A bag that cannot be replayed; str() says why, naming the file and what is missing."""


def topic_name(name):
    """A recorded topic's name without its leading slash (rosbag record resolves the
    relative names of mission.launch in the root namespace: /slam/keyframe)."""
    return name[1:] if name.startswith("/") else name


def check_topics(topics, md5sums=None):
    """Problems of a bag's topic table (topic -> (type, md5sum, message count), names with or
    without a leading slash): a required topic missing or empty, a played topic of another type,
    or of the same type with another message definition (md5sums: type -> md5sum of the
    messages this build knows; None skips that check). Returns a list of sentences."""
    table = {topic_name(k): v for k, v in topics.items()}
    problems = []
    for topic, want in sorted(REQUIRED_TOPICS.items()):
        if topic not in table:
            others = ", ".join(sorted(table)) or "none"
            problems.append("no %s (%s) topic: the keyframes depth_node replays (the bag's "
                            "topics: %s; scripts/mission --record writes it)" % (
                                topic, want, others))
        elif table[topic][2] == 0:
            problems.append("%s holds no message" % topic)
    for topic, want in sorted(PLAYED_TOPICS.items()):
        if topic not in table:
            continue
        msg_type, md5, _ = table[topic]
        if msg_type != want:
            problems.append("%s is of type %s, not %s" % (topic, msg_type, want))
        elif md5sums is not None and want in md5sums and md5 != md5sums[want]:
            problems.append("%s: the recorded %s definition (md5 %s) is not this build's "
                            "(md5 %s): recorded by another version of active_mvs" % (
                                topic, want, md5, md5sums[want]))
    return problems


def camera_of(info):
    """(width, height, fx, fy, cx, cy) of a sensor_msgs/CameraInfo-like object."""
    k = list(info.K)
    return (int(info.width), int(info.height), float(k[0]), float(k[4]), float(k[2]),
            float(k[5])) if len(k) == 9 else (int(info.width), int(info.height)) + (
                float("nan"),) * 4


def camera_problem(info):
    """What is wrong with a camera info (None if nothing): a size of zero, a K that is not
    a pinhole with positive focal lengths and its principal point in the image."""
    if len(list(info.K)) != 9:
        return "K has %d values, not 9" % len(list(info.K))
    w, h, fx, fy, cx, cy = camera_of(info)
    if w <= 0 or h <= 0:
        return "image size %dx%d" % (w, h)
    if not (fx > 0 and fy > 0 and math.isfinite(fx) and math.isfinite(fy)):
        return "focal lengths fx=%g fy=%g (must be > 0)" % (fx, fy)
    if not (0 <= cx <= w and 0 <= cy <= h):
        return "principal point (%g, %g) outside the %dx%d image" % (cx, cy, w, h)
    return None


def same_camera(a, b, tol=1e-6):
    """Whether two camera tuples (camera_of) are the same camera."""
    return a[:2] == b[:2] and all(abs(x - y) <= tol * max(1.0, abs(x)) for x, y in
                                  zip(a[2:], b[2:]))


def keyframe_problem(kf):
    """What is wrong with one keyframe (None if nothing): its image (encoding, size, data),
    its camera info (camera_problem, the image's size), its pose (a finite unit quaternion)."""
    img = kf.image
    if img.encoding not in IMAGE_ENCODINGS:
        return "image encoding '%s' (depth_node reads %s)" % (img.encoding,
                                                              ", ".join(IMAGE_ENCODINGS))
    if img.width == 0 or img.height == 0:
        return "empty image (%dx%d)" % (img.width, img.height)
    if img.step < img.width * BYTES_PER_PIXEL[img.encoding] or len(img.data) != img.step * img.height:
        return "image data of %d bytes for %dx%d %s with step %d" % (
            len(img.data), img.width, img.height, img.encoding, img.step)
    why = camera_problem(kf.camera_info)
    if why is not None:
        return "camera info: " + why
    if (kf.camera_info.width, kf.camera_info.height) != (img.width, img.height):
        return "camera info is %dx%d, the image %dx%d" % (
            kf.camera_info.width, kf.camera_info.height, img.width, img.height)
    q = kf.pose.orientation
    p = kf.pose.position
    values = (q.x, q.y, q.z, q.w, p.x, p.y, p.z)
    if not all(math.isfinite(v) for v in values):
        return "pose is not finite"
    norm = math.sqrt(q.x ** 2 + q.y ** 2 + q.z ** 2 + q.w ** 2)
    if abs(norm - 1.0) > 1e-3:
        return "pose orientation is not a unit quaternion (norm %.4f)" % norm
    return None


class KeyframeCheck:
    """Checks the keyframes of a bag one by one (add) and sums them up (problems): each
    keyframe valid, one camera for all of them and the same as stereo/left/camera_info if
    recorded, ids increasing. Gaps in the ids (keyframes the recorder missed) are counted:
    they are not an error (the replay plays what there is) but the report names them."""

    def __init__(self, stereo_left=None, max_listed=3):
        self.camera = None
        self.stereo = camera_of(stereo_left) if stereo_left is not None else None
        self.count = 0
        self.last_id = None
        self.first_id = None
        self.gaps = 0
        self.bad = []  # (id, why)
        self.max_listed = max_listed

    def add(self, kf):
        self.count += 1
        why = keyframe_problem(kf)
        if why is None:
            cam = camera_of(kf.camera_info)
            if self.camera is None:
                self.camera = cam
                if self.stereo is not None and not same_camera(cam, self.stereo):
                    why = ("its camera (%s) is not stereo/left/camera_info's (%s)" % (
                        format_camera(cam), format_camera(self.stereo)))
            elif not same_camera(cam, self.camera):
                why = "its camera (%s) is not the first keyframe's (%s)" % (
                    format_camera(cam), format_camera(self.camera))
        if why is None and self.last_id is not None and kf.id <= self.last_id:
            why = "id %d does not follow %d" % (kf.id, self.last_id)
        if why is not None:
            self.bad.append((kf.id, why))
            return
        if self.first_id is None:
            self.first_id = kf.id
        elif kf.id != self.last_id + 1:
            self.gaps += kf.id - self.last_id - 1
        self.last_id = kf.id

    def problems(self):
        out = []
        for kf_id, why in self.bad[:self.max_listed]:
            out.append("%s: keyframe %d: %s" % (KEYFRAME_TOPIC, kf_id, why))
        if len(self.bad) > self.max_listed:
            out.append("%s: %d more bad keyframes" % (KEYFRAME_TOPIC,
                                                      len(self.bad) - self.max_listed))
        return out


def format_camera(cam):
    return "%dx%d fx %.2f fy %.2f cx %.2f cy %.2f" % cam


def open_bag(path):
    """rosbag.Bag(path) open for reading, or BagError: no such file (with the hint of a
    flight.bag.active left by a killed recorder), a directory, a file that is not a bag or is
    truncated (no index: `rosbag reindex` may repair a bag whose recording was cut)."""
    if not os.path.exists(path):
        hint = ""
        if os.path.isfile(path + ".active"):
            hint = (" (%s.active is there: the recorder was stopped before it closed the bag; "
                    "`rosbag reindex %s.active` repairs it)" % (path, path))
        raise BagError("no bag %s%s" % (path, hint))
    if not os.path.isfile(path):
        raise BagError("%s is not a file" % path)
    if os.path.getsize(path) == 0:
        raise BagError("%s is empty (0 bytes)" % path)
    import rosbag
    try:
        return rosbag.Bag(path, "r")
    except rosbag.ROSBagUnindexedException:
        raise BagError("%s has no index: truncated, or its recording was cut (`rosbag reindex` "
                       "may repair it)" % path)
    except (rosbag.ROSBagException, rosbag.ROSBagFormatException, ValueError, KeyError,
            OSError, EOFError) as e:
        raise BagError("%s is not a readable bag (truncated or another format): %s" % (
            path, str(e) or type(e).__name__))


def topic_table(bag):
    """topic -> (type, md5sum, message count) of an open rosbag.Bag (names without slash)."""
    info = bag.get_type_and_topic_info()
    md5 = {}
    for c in bag._connections.values():  # the md5sum of each topic's definition
        md5[topic_name(c.topic)] = c.md5sum
    return {topic_name(name): (t.msg_type, md5.get(topic_name(name), ""), t.message_count)
            for name, t in info.topics.items()}


def read_bag_contents(path, md5sums=None):
    """Opens and checks a bag for replay: its topics (check_topics; md5sums: a dict, or a
    function returning it, e.g. message_md5sums, called once the bag is open) and every keyframe
    (KeyframeCheck). Returns a summary dict (topics with counts, keyframes, first and last id,
    gaps, camera, start and end time, duration); raises BagError listing every problem found.
    Reading the keyframes reads their whole payload: a bag cut inside its data fails here."""
    bag = open_bag(path)
    try:
        topics = topic_table(bag)
        if callable(md5sums):  # only for a bag that opened (it needs the built messages)
            md5sums = md5sums()
        problems = check_topics(topics, md5sums)
        if problems:
            raise BagError("%s cannot be replayed: %s" % (path, "; ".join(problems)))
        stereo = None
        for t in ("/stereo/left/camera_info", "stereo/left/camera_info"):
            for _, msg, _ in bag.read_messages(topics=[t]):
                stereo = msg
                break
            if stereo is not None:
                break
        if stereo is not None and camera_problem(stereo) is not None:
            raise BagError("%s cannot be replayed: stereo/left/camera_info: %s" % (
                path, camera_problem(stereo)))
        check = KeyframeCheck(stereo)
        try:
            for _, msg, _ in bag.read_messages(topics=["/" + KEYFRAME_TOPIC, KEYFRAME_TOPIC]):
                check.add(msg)
        except Exception as e:  # a chunk that does not decompress or deserialize
            raise BagError("%s: reading keyframe %d failed (truncated or corrupt): %s" % (
                path, check.count + 1, str(e) or type(e).__name__))
        problems = check.problems()
        if check.count == 0 or check.last_id is None:
            problems.append("%s: no valid keyframe" % KEYFRAME_TOPIC)
        if problems:
            raise BagError("%s cannot be replayed: %s" % (path, "; ".join(problems)))
        start, end = bag.get_start_time(), bag.get_end_time()
        return {"file": os.path.abspath(path), "size_mb": round(os.path.getsize(path) / 1e6, 3),
                "topics": {k: v[2] for k, v in sorted(topics.items())},
                "keyframes": check.count, "first_keyframe_id": check.first_id,
                "last_keyframe_id": check.last_id, "missing_keyframe_ids": check.gaps,
                "camera": format_camera(check.camera), "start_s": start, "end_s": end,
                "duration_s": round(end - start, 3)}
    finally:
        bag.close()


def message_md5sums():
    """type -> md5sum of the played types as this build defines them (needs the built
    messages on the Python path)."""
    import roslib.message
    out = {}
    for msg_type in set(PLAYED_TOPICS.values()):
        cls = roslib.message.get_message_class(msg_type)
        if cls is not None:
            out[msg_type] = cls._md5sum
    return out


def flown_path(path, min_step_m=0.2):
    """The flown path of a bag's ground_truth/odometry as the mission supervisor records it:
    [(t_s, x, y, z)], a pose every min_step_m (empty without odometry)."""
    out = []
    with open_bag(path) as bag:
        for _, msg, _ in bag.read_messages(topics=["/ground_truth/odometry",
                                                   "ground_truth/odometry"]):
            p = msg.pose.pose.position
            if not out or sum((a - b) ** 2 for a, b in zip(out[-1][1:], (p.x, p.y, p.z))) > \
                    min_step_m ** 2:
                out.append((msg.header.stamp.to_sec(), p.x, p.y, p.z))
    return out


def last_statuses(path):
    """{"planner": msg, "sim": msg, "monitor": msg}: the last recorded status of each (None
    where the bag has none)."""
    out = {"planner": None, "sim": None, "monitor": None}
    with open_bag(path) as bag:
        names = ["/%s/status" % k for k in out] + ["%s/status" % k for k in out]
        for topic, msg, _ in bag.read_messages(topics=names):
            out[topic_name(topic).split("/")[0]] = msg
    return out


def flat_keys(tree, prefix=""):
    """The parameter names of a nested dict (a node's YAML config): "filter/theta_var_m2"."""
    keys = []
    for k, v in tree.items():
        name = prefix + str(k)
        keys += flat_keys(v, name + "/") if isinstance(v, dict) else [name]
    return keys


def depth_overrides(items, known):
    """--depth-param KEY=VALUE items -> {key: value} (values parsed as YAML scalars: 0.02,
    true, 6). Raises ValueError naming the item that is not KEY=VALUE, or a key that is not
    one of known (config/depth.yaml's flat names, e.g. filter/min_zncc)."""
    import yaml
    out = {}
    for item in items:
        key, sep, value = item.partition("=")
        key = key.strip().strip("/")
        if not sep or not key or not value.strip():
            raise ValueError("--depth-param '%s' is not KEY=VALUE (e.g. filter/min_zncc=0.7)"
                             % item)
        if key not in known:
            close = [k for k in known if k.split("/")[-1] == key.split("/")[-1]]
            raise ValueError("--depth-param %s: depth_node has no parameter %s%s" % (
                item, key, (" (did you mean %s?)" % ", ".join(close)) if close else
                " (config/depth.yaml names them, e.g. num_sources, filter/min_zncc)"))
        try:
            parsed = yaml.safe_load(value)
        except yaml.YAMLError:
            parsed = value
        if isinstance(parsed, (dict, list)) or parsed is None:
            raise ValueError("--depth-param %s: the value must be a number, boolean or word" %
                             item)
        out[key] = parsed
    return out
