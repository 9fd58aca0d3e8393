"""scripts/screenshot: real rviz under Xvfb draws the live (or replayed) system from set
viewpoints, and each view is saved as a PNG (run it through scripts/screenshot, which sets up
the ROS environment):

  model.png        the surfel model (surfel/surfels), oblique from the south-east
  model_top.png    the surfel model from above
  octomap.png      the OctoMap: occupied voxels (octomap/occupied, grey-blue boxes) and the
                   frontier clusters (octomap/frontiers, a colour per cluster)
  trajectory.png   the flown path (--path CSV, published as a nav_msgs/Path on
                   screenshot/flown_path) over the surfel model, from above
  planner.png      the planner's markers (planner/markers: clusters, views, tour, path) over the
                   surfel model

Each view is one rviz config made from rviz/active_mvs.rviz: its displays switched on or off,
its orbit camera (yaw and pitch per view; focal point and distance fitted to the data, the
model's and the map's ground apron left out, or --focal / --distance), the window full
screen on an Xvfb screen of --size. rviz is started once per view; the PNG is taken
(Pillow's X11 grab) once rviz has subscribed to the view's topics and two grabs a second
apart agree (SETTLED_FRACTION) and show more than MIN_CONTENT_PX pixels that are not the
background. Nothing waits blindly: every wait is bounded by --timeout-s and says what did
not come.

AMVS_XVFB and AMVS_RVIZ name other programs to run instead of Xvfb and rviz (the tests'
failing stand-ins).

Exit status: 0 every view saved; 1 some view missing (each named, with why); 2 nothing could
be taken (no ROS master, Xvfb or rviz did not start, no data at all, a bad argument).

main() is a short driver; what does not need ROS or a display (the configs, the fit, the
content test, the arguments) is tested by test/unit/test_screenshot.py.
"""
import argparse
import collections
import copy
import math
import os
import select
import shutil
import signal
import subprocess
import sys
import tempfile
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import mission_supervisor  # noqa: E402  (the --size and number readers)

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
BASE_CONFIG = os.path.join(ROOT, "rviz", "active_mvs.rviz")
PATH_TOPIC = "screenshot/flown_path"

# The background of every view (rviz's Global Options/Background Color) and how far (max over
# R, G, B) a pixel must be from it to count as drawn.
BACKGROUND_RGB = (48, 48, 48)
CONTENT_TOLERANCE = 24
# A view shows something once this many pixels are drawn (a 1280x800 frame has 1 M pixels).
MIN_CONTENT_PX = 300
# The camera is fitted to the surfels and occupied voxels above this band over the lowest ones
# (the ground).
GROUND_BAND_M = 0.5
GROUNDED_TOPICS = ("surfel/surfels", "octomap/occupied")  # the clouds with a ground apron
# A topic that nobody publishes after this long (s) is not waited for any more.
UNPUBLISHED_S = 5.0
# Two grabs agree when at most this fraction of the drawn pixels differ between them.
SETTLED_FRACTION = 0.01
# The vertical field of view of rviz's orbit camera (rad): its default.
FOVY_RAD = 0.785398

# A view: the displays it shows (names in the rviz config), the topics that must have data
# before it is taken (the first is the one the camera is fitted to), the optional ones drawn
# if there, and the orbit camera's yaw and pitch (rad; yaw from +x towards +y of the camera's
# position around the focal point, pitch up from the horizontal).
View = collections.namedtuple("View", "displays required optional yaw_rad pitch_rad")
TOP_PITCH_RAD = 1.5697  # rviz clamps the orbit pitch just short of pi/2
VIEWS = collections.OrderedDict([
    ("model", View(("Surfels",), ("surfel/surfels",), (), -0.785, 0.45)),
    ("model_top", View(("Surfels",), ("surfel/surfels",), (), -1.5708, TOP_PITCH_RAD)),
    ("octomap", View(("Occupied", "Frontiers"), ("octomap/occupied",), ("octomap/frontiers",),
                     -0.785, 0.55)),
    ("trajectory", View(("Flown path", "Surfels"), (PATH_TOPIC,), ("surfel/surfels",),
                        -1.5708, TOP_PITCH_RAD)),
    ("planner", View(("Planner", "Surfels"), ("planner/markers",), ("surfel/surfels",),
                     -0.785, 0.7)),
])


def log(msg):
    print("screenshot: " + msg, flush=True)


class ScreenshotError(Exception):
    """Nothing can be taken (exit 2): the message names what failed."""


# ---------------------------------------------------------------------------------- arguments

def image_size(text):
    """argparse type of --size: "WxH" in pixels, each in [64, 4096] (the mission's reader)."""
    return mission_supervisor.image_size(text, 64, "1280x800")


def view_list(text):
    """argparse type of --views: "all" or names from VIEWS, comma-separated."""
    names = list(VIEWS) if text == "all" else [n for n in text.split(",") if n]
    unknown = [n for n in names if n not in VIEWS]
    if unknown or not names:
        raise argparse.ArgumentTypeError("unknown view %s; views: all or %s" % (
            ", ".join(repr(n) for n in unknown) or "''", ", ".join(VIEWS)))
    return names


def point3(text):
    """argparse type of --focal: "X,Y,Z" in metres."""
    try:
        p = [float(v) for v in text.split(",")]
    except ValueError:
        p = []
    if len(p) != 3 or not all(math.isfinite(v) for v in p):
        raise argparse.ArgumentTypeError("'%s' is not X,Y,Z in metres" % text)
    return p


# argparse type of --timeout-s and --distance: a number > 0.
positive = mission_supervisor.number_reader()


def parse_args(argv=None):
    ap = argparse.ArgumentParser(
        prog="scripts/screenshot",
        description="rviz under Xvfb draws the running system; one PNG per view.")
    ap.add_argument("--out", default=os.path.join(ROOT, "results", "screenshots"),
                    help="folder the PNGs go to (default results/screenshots)")
    ap.add_argument("--views", type=view_list, default=list(VIEWS), metavar="V[,V...]",
                    help="all (default) or some of: " + ", ".join(VIEWS))
    ap.add_argument("--size", type=image_size, default=(1280, 800), metavar="WxH",
                    help="image size in pixels (default 1280x800)")
    ap.add_argument("--timeout-s", type=positive, default=60.0, metavar="S",
                    help="the limit of each wait: the master, the data, each view's rviz "
                         "(default 60)")
    ap.add_argument("--path", default="", metavar="CSV",
                    help="the flown path to draw (trajectory.csv of a mission: t_s,x_m,y_m,z_m)")
    ap.add_argument("--config", default=BASE_CONFIG, help="the rviz config the views start from")
    ap.add_argument("--focal", type=point3, default=None, metavar="X,Y,Z",
                    help="the orbit camera's focal point (m, world; default: fitted to the data)")
    ap.add_argument("--distance", type=positive, default=None, metavar="M",
                    help="the orbit camera's distance (m; default: fitted to the data)")
    return ap.parse_args(argv)


# ------------------------------------------------------------------------------ rviz configs

def view_config(base, view, focal, distance_m, size):
    """The rviz config of one view (a dict, as rviz reads YAML) from the base config: only the
    view's displays enabled, the orbit camera at focal (m), distance_m, the view's yaw and
    pitch; no panels or docks; the window size; a plain background. Raises ValueError naming
    a display the base config does not have."""
    cfg = copy.deepcopy(base)
    manager = cfg["Visualization Manager"]
    displays = manager.get("Displays") or []
    names = [d.get("Name") for d in displays]
    missing = [n for n in view.displays if n not in names]
    if missing:
        raise ValueError("the rviz config has no display %s (it has: %s)" % (
            ", ".join(repr(n) for n in missing), ", ".join(str(n) for n in names)))
    for d in displays:
        d["Enabled"] = d.get("Name") in view.displays
    options = manager.setdefault("Global Options", {})
    options["Background Color"] = "%d; %d; %d" % BACKGROUND_RGB
    manager["Views"] = {"Current": {
        "Class": "rviz/Orbit", "Name": "Current View", "Target Frame": "<Fixed Frame>",
        "Distance": float(distance_m),
        "Focal Point": {"X": float(focal[0]), "Y": float(focal[1]), "Z": float(focal[2])},
        "Yaw": float(view.yaw_rad), "Pitch": float(view.pitch_rad),
        "Field of View": FOVY_RAD, "Near Clip Distance": 0.01}}
    cfg["Panels"] = []
    cfg["Window Geometry"] = {
        "Width": int(size[0]), "Height": int(size[1]), "X": 0, "Y": 0,
        "Hide Left Dock": True, "Hide Right Dock": True,
        "Displays": {"collapsed": True}, "Views": {"collapsed": True}}
    return cfg


def extent(points):
    """(lo, hi) of points (N x 3, m): the 2nd and 98th percentiles where there are many (so
    that a few strays do not shrink the model), the whole extent of a few (a path's corners);
    None if there is no finite point."""
    import numpy as np
    p = np.asarray(points, float).reshape(-1, 3)
    p = p[np.all(np.isfinite(p), axis=1)]
    if len(p) == 0:
        return None
    if len(p) < 200:
        return p.min(axis=0), p.max(axis=0)
    return np.percentile(p, 2, axis=0), np.percentile(p, 98, axis=0)


def above_ground(points, band_m=GROUND_BAND_M, min_share=0.1):
    """The points of a model above its ground: those higher than band_m over the lowest ones
    (2nd percentile of z), if at least min_share of them are; else all. A mission's model has
    a wide apron of ground around the structure, which would otherwise set the camera's
    distance."""
    import numpy as np
    p = np.asarray(points, float).reshape(-1, 3)
    p = p[np.all(np.isfinite(p), axis=1)]
    if len(p) < 200:
        return p
    high = p[p[:, 2] > np.percentile(p[:, 2], 2) + band_m]
    return high if len(high) >= min_share * len(p) else p


def fit_camera(point_sets, size, yaw_rad, pitch_rad, margin=1.15):
    """(focal point, distance) of an orbit camera that sees every set of points (each N x 3,
    m; a cloud, a path) from yaw and pitch, in a size (w, h) image with the vertical field of
    view FOVY_RAD: the focal point is the centre of the union of their extents (see extent),
    the distance fits that box as seen, with a margin."""
    import numpy as np
    boxes = [b for b in (extent(p) for p in point_sets) if b is not None]
    if not boxes:
        return [0.0, 0.0, 0.0], 20.0
    lo = np.min([b[0] for b in boxes], axis=0)
    hi = np.max([b[1] for b in boxes], axis=0)
    centre = 0.5 * (lo + hi)
    # The extent's corners in the camera's frame: right and up are what the image spans.
    forward = -np.array([math.cos(pitch_rad) * math.cos(yaw_rad),
                         math.cos(pitch_rad) * math.sin(yaw_rad), math.sin(pitch_rad)])
    right = np.array([-math.sin(yaw_rad), math.cos(yaw_rad), 0.0])
    up = np.cross(right, forward)
    corners = np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1])
                        for z in (lo[2], hi[2])]) - centre
    half_w = max(np.abs(corners @ right).max(), 0.5)
    half_h = max(np.abs(corners @ up).max(), 0.5)
    depth = np.abs(corners @ forward).max()
    tan_y = math.tan(FOVY_RAD / 2.0)
    tan_x = tan_y * size[0] / float(size[1])
    distance = margin * max(half_w / tan_x, half_h / tan_y) + depth
    return [float(v) for v in centre], float(distance)


def write_yaml(cfg, path):
    import yaml
    with open(path, "w") as f:
        yaml.safe_dump(cfg, f, default_flow_style=False, sort_keys=False)


# ------------------------------------------------------------------------------ the pictures

def content_pixels(rgb, background=BACKGROUND_RGB, tolerance=CONTENT_TOLERANCE):
    """How many pixels of an H x W x 3 image are farther than tolerance from the background."""
    import numpy as np
    diff = np.abs(np.asarray(rgb, int)[:, :, :3] - np.asarray(background, int)).max(axis=2)
    return int((diff > tolerance).sum())


def distinct_colours(rgb, background=BACKGROUND_RGB, tolerance=CONTENT_TOLERANCE):
    """How many distinct colours the drawn (non-background) pixels have."""
    import numpy as np
    a = np.asarray(rgb, np.uint8)[:, :, :3]
    diff = np.abs(a.astype(int) - np.asarray(background, int)).max(axis=2)
    drawn = a[diff > tolerance]
    return len(np.unique(drawn.reshape(-1, 3), axis=0)) if len(drawn) else 0


def read_path_csv(path):
    """[(x, y, z)] in metres from a trajectory.csv (header t_s,x_m,y_m,z_m). Raises ValueError
    naming the line that does not parse."""
    points = []
    with open(path) as f:
        header = f.readline().strip().split(",")
        if header[:4] != ["t_s", "x_m", "y_m", "z_m"]:
            raise ValueError("%s: the header is not t_s,x_m,y_m,z_m" % path)
        for n, line in enumerate(f, start=2):
            if not line.strip():
                continue
            try:
                points.append(tuple(float(v) for v in line.split(",")[1:4]))
            except ValueError:
                raise ValueError("%s line %d: not four numbers" % (path, n))
    return points


# -------------------------------------------------------------------------------- processes

def start_xvfb(size, timeout_s, log_file):
    """Starts Xvfb on a free display (-displayfd) of size (w, h), 24 bits, GLX; returns
    (process, ":N"). Raises ScreenshotError if Xvfb is missing or does not come up."""
    xvfb = shutil.which(os.environ.get("AMVS_XVFB", "Xvfb"))
    if xvfb is None:
        raise ScreenshotError("Xvfb failed to start: %s is not installed (Debian package xvfb)"
                              % os.environ.get("AMVS_XVFB", "Xvfb"))
    read_fd, write_fd = os.pipe()
    try:
        proc = subprocess.Popen(
            [xvfb, "-displayfd", str(write_fd), "-screen", "0", "%dx%dx24" % tuple(size),
             "-nolisten", "tcp", "+extension", "GLX", "-noreset"],
            pass_fds=(write_fd,), stdout=log_file, stderr=subprocess.STDOUT)
    except OSError as e:
        raise ScreenshotError("Xvfb failed to start: %s" % e)
    finally:
        os.close(write_fd)
    text = b""
    deadline = time.time() + timeout_s
    try:
        while not text.endswith(b"\n"):
            left = deadline - time.time()
            ready = select.select([read_fd], [], [], max(left, 0.0))[0] if left > 0 else []
            chunk = os.read(read_fd, 64) if ready else b""
            if not chunk:
                if ready:  # the pipe closed: Xvfb is on its way out
                    try:
                        proc.wait(timeout=5.0)
                    except subprocess.TimeoutExpired:
                        pass
                why = ("it exited (%s): %s" % (proc.returncode, tail(log_file.name))
                       if proc.poll() is not None else "no display within %.0f s" % timeout_s)
                stop(proc)
                raise ScreenshotError("Xvfb failed to start: " + why)
            text += chunk
    finally:
        os.close(read_fd)
    return proc, ":" + text.decode().strip()


def stop(proc, grace_s=5.0):
    """SIGINT to proc, SIGKILL after grace_s; waits for it. (Xvfb and rviz stay in our
    process group, so that a caller that kills the group on a time limit ends them too.)"""
    if proc is None or proc.poll() is not None:
        return
    for sig, wait_s in ((signal.SIGINT, grace_s), (signal.SIGKILL, 10.0)):
        try:
            proc.send_signal(sig)
        except OSError:
            pass
        try:
            proc.wait(timeout=wait_s)
            return
        except subprocess.TimeoutExpired:
            continue


def tail(path, lines=8):
    try:
        with open(path, errors="replace") as f:
            return " | ".join(l.strip() for l in f.read().splitlines()[-lines:] if l.strip())
    except OSError:
        return ""


class Ros:
    """The script's own ROS side: waits for the master, subscribes to the views' topics to
    know that data exists (and to fit the camera), publishes the flown path, and asks the
    master whether rviz has subscribed. Waits are on the wall clock: at a mission's end the
    sim clock may stand still."""

    def __init__(self, timeout_s):
        import rosgraph
        self.master = rosgraph.Master("/screenshot")
        deadline = time.time() + timeout_s
        while not self._online():
            if time.time() > deadline:
                raise ScreenshotError("no ROS master at %s within %.0f s" % (
                    os.environ.get("ROS_MASTER_URI", "(ROS_MASTER_URI unset)"), timeout_s))
            time.sleep(0.5)
        import rospy
        rospy.init_node("screenshot", anonymous=True, disable_signals=True)
        self.rospy = rospy
        self.seen = {}  # topic -> number of messages received
        self.points = {}  # topic -> N x 3 points of its latest message (for the fit)
        self.subscribers = []
        self.path_pub = None

    def _online(self):
        try:
            return self.master.is_online()
        except Exception:
            return False

    def publish_path(self, points):
        """The flown path as a latched nav_msgs/Path on PATH_TOPIC (world frame)."""
        from geometry_msgs.msg import PoseStamped
        from nav_msgs.msg import Path
        msg = Path()
        msg.header.frame_id = "world"
        for x, y, z in points:
            pose = PoseStamped()
            pose.header.frame_id = "world"
            pose.pose.position.x, pose.pose.position.y, pose.pose.position.z = x, y, z
            pose.pose.orientation.w = 1.0
            msg.poses.append(pose)
        self.path_pub = self.rospy.Publisher(PATH_TOPIC, Path, queue_size=1, latch=True)
        self.path_pub.publish(msg)
        self.points[PATH_TOPIC] = points
        self.seen[PATH_TOPIC] = 1

    def subscribe(self, topics):
        """Subscribes to each topic (any type) once; clouds' points are kept for the fit."""
        for topic in topics:
            if topic in self.seen:
                continue
            self.seen[topic] = 0
            self.subscribers.append(self.rospy.Subscriber(
                topic, self.rospy.AnyMsg, self._callback(topic), queue_size=1,
                buff_size=1 << 26))

    def _callback(self, topic):
        def cb(raw):
            self.seen[topic] += 1
            kind = raw._connection_header.get("type")
            try:
                if kind == "sensor_msgs/PointCloud2":
                    self.points[topic] = cloud_xyz(raw._buff)
                elif kind == "visualization_msgs/MarkerArray":
                    self.points[topic] = marker_xyz(raw._buff)
            except Exception:
                pass  # drawn all the same; the camera is fitted to the others
        return cb

    def published_topics(self):
        try:
            return {name for name, _ in self.master.getPublishedTopics("/")}
        except Exception:
            return set()

    def wait_for(self, topics, timeout_s, unpublished_s=UNPUBLISHED_S):
        """Waits until each topic had a message; returns the topics that had none, with why.
        A topic that nobody publishes is given up after unpublished_s (a planner without
        markers), one that is published but silent after timeout_s."""
        t0 = time.time()
        missing = {}
        while True:
            pending = [t for t in topics if not self.seen.get(t) and t not in missing]
            if not pending:
                return missing
            elapsed = time.time() - t0
            published = self.published_topics() if elapsed > unpublished_s else None
            for t in pending:
                if published is not None and "/" + t not in published:
                    missing[t] = "nobody publishes %s" % t
                elif elapsed > timeout_s:
                    missing[t] = "no message on %s within %.0f s" % (t, timeout_s)
            time.sleep(0.2)

    def subscribed(self, node, topics):
        """Whether node has subscribed to every topic (the master's system state)."""
        try:
            _, subs, _ = self.master.getSystemState()
        except Exception:
            return False
        by_topic = {t: set(nodes) for t, nodes in subs}
        return all("/" + node in by_topic.get("/" + t, ()) for t in topics)

    def close(self):
        for s in self.subscribers:
            s.unregister()
        if self.path_pub is not None:
            self.path_pub.unregister()


def cloud_xyz(buff):
    """The x y z (float32) of a serialized sensor_msgs/PointCloud2, N x 3, without genpy's
    per-point Python loop."""
    import numpy as np
    from sensor_msgs.msg import PointCloud2
    msg = PointCloud2()
    msg.deserialize(buff)
    offsets = {f.name: f.offset for f in msg.fields if f.datatype == 7}  # FLOAT32
    n = msg.width * msg.height
    if n == 0 or not all(k in offsets for k in "xyz"):
        return np.zeros((0, 3))
    dtype = np.dtype({"names": list("xyz"), "formats": ["<f4"] * 3,
                      "offsets": [offsets[k] for k in "xyz"], "itemsize": msg.point_step})
    table = np.frombuffer(msg.data, dtype=dtype, count=n)
    return np.stack([table["x"], table["y"], table["z"]], axis=1).astype(float)


def marker_xyz(buff):
    """The points (and the positions of point-less markers) of a serialized
    visualization_msgs/MarkerArray, N x 3, ignoring the markers' own poses (ours are identity)."""
    import numpy as np
    from visualization_msgs.msg import Marker, MarkerArray
    msg = MarkerArray()
    msg.deserialize(buff)
    pts = []
    for m in msg.markers:
        if m.action != Marker.ADD:
            continue
        if m.points:
            pts += [(p.x, p.y, p.z) for p in m.points]
        else:
            pts.append((m.pose.position.x, m.pose.position.y, m.pose.position.z))
    return np.asarray(pts, float).reshape(-1, 3)


def grab(display):
    """The X display's root window as an H x W x 3 uint8 array."""
    import numpy as np
    from PIL import ImageGrab
    return np.asarray(ImageGrab.grab(xdisplay=display).convert("RGB"))


def take_view(name, view, cfg_file, display, ros, timeout_s, png, tmp):
    """Starts rviz with cfg_file on display, waits until it has subscribed to the view's
    topics and its picture has settled with content, saves png. Returns None, or why not."""
    node = "screenshot_rviz_%s_%d" % (name, os.getpid())
    rviz_log = os.path.join(tmp, "rviz_%s.log" % name)
    env = dict(os.environ, DISPLAY=display, HOME=tmp, XDG_RUNTIME_DIR=tmp,
               QT_X11_NO_MITSHM="1")
    topics = [t for t in view.required + view.optional if ros.seen.get(t)]
    with open(rviz_log, "w") as out:
        try:
            rviz = subprocess.Popen([os.environ.get("AMVS_RVIZ", "rviz"), "-d", cfg_file,
                                     "--fullscreen", "--disable-anti-aliasing",
                                     "__name:=" + node],
                                    stdout=out, stderr=subprocess.STDOUT, env=env)
        except OSError as e:
            return "rviz failed to start: %s" % e
    try:
        return settle(view, topics, node, rviz, rviz_log, display, ros, timeout_s, png)
    finally:
        stop(rviz)


def settle(view, topics, node, rviz, rviz_log, display, ros, timeout_s, png):
    """The waits of take_view: rviz's subscriptions, then two equal grabs with content."""
    deadline = time.time() + timeout_s
    while not ros.subscribed(node, topics):
        if rviz.poll() is not None:
            return "rviz failed to start (exit %s): %s" % (rviz.returncode, tail(rviz_log))
        if time.time() > deadline:
            return "rviz did not subscribe to %s within %.0f s" % (", ".join(topics), timeout_s)
        time.sleep(0.5)
    time.sleep(1.0)  # the latched messages on their way
    previous, frame = None, None
    while time.time() < deadline:
        if rviz.poll() is not None:
            return "rviz exited (%s) before the picture settled: %s" % (
                rviz.returncode, tail(rviz_log))
        try:
            frame = grab(display)
        except Exception as e:
            return "cannot grab the X display %s: %s" % (display, e)
        drawn = content_pixels(frame)
        if drawn >= MIN_CONTENT_PX and previous is not None and settled(previous, frame, drawn):
            save_png(frame, png)
            return None
        previous = frame
        time.sleep(1.0)
    drawn = content_pixels(frame) if frame is not None else 0
    if drawn >= MIN_CONTENT_PX:
        save_png(frame, png)  # still changing (a big cloud arriving), but it shows something
        log("%s: the picture was still changing after %.0f s; saved the last" % (
            os.path.basename(png), timeout_s))
        return None
    return "rviz drew nothing from %s within %.0f s (%d pixels off the background)" % (
        ", ".join(topics), timeout_s, drawn)


def settled(previous, frame, drawn):
    """Whether two grabs a second apart agree: at most SETTLED_FRACTION of the drawn pixels
    changed (a live system adds a few surfels a second; a cloud rviz is still drawing changes
    much more)."""
    changed = int((previous != frame).any(axis=2).sum())
    return changed <= SETTLED_FRACTION * drawn


def save_png(rgb, png):
    from PIL import Image
    Image.fromarray(rgb).save(png, optimize=True)


# ------------------------------------------------------------------------------------ driver

def load_base(path):
    import yaml
    try:
        with open(path) as f:
            base = yaml.safe_load(f)
    except (OSError, yaml.YAMLError) as e:
        raise ScreenshotError("cannot read the rviz config %s: %s" % (path, e))
    if not isinstance(base, dict) or "Visualization Manager" not in base:
        raise ScreenshotError("%s is not an rviz config (no Visualization Manager)" % path)
    return base


def gather(ros, args):
    """Subscribes, publishes the path, waits for the data. Returns {view: why missing}."""
    if args.path:
        try:
            ros.publish_path(read_path_csv(args.path))
        except (OSError, ValueError) as e:
            log("no flown path: %s" % e)
    views = [VIEWS[n] for n in args.views]
    ros.subscribe(sorted({t for v in views for t in v.required + v.optional
                          if t != PATH_TOPIC}))
    needed = sorted({t for v in views for t in v.required if t != PATH_TOPIC})
    missing = ros.wait_for(needed, args.timeout_s)
    if PATH_TOPIC not in ros.seen:
        missing[PATH_TOPIC] = "no flown path (--path trajectory.csv)"
    # Optional topics are published at once or not at all (latched or sent on connect).
    ros.wait_for(sorted({t for v in views for t in v.optional}), min(args.timeout_s, 3.0))
    return {n: "; ".join(missing[t] for t in VIEWS[n].required if t in missing)
            for n in args.views if any(t in missing for t in VIEWS[n].required)}


def drawable(ros, topic):
    """Whether topic's latest message has something to draw: a cloud or markers with a point,
    a path with two; a topic without a message has not, one whose points were not read (an
    unknown type) has."""
    if not ros.seen.get(topic):
        return False
    if topic not in ros.points:
        return True
    return len(ros.points[topic]) >= (2 if topic == PATH_TOPIC else 1)


def camera_of(ros, view, args):
    """The focal point and distance of a view: the arguments, or fitted to its first
    required topic's points (and the model's, where the view draws the model too)."""
    pts = [above_ground(ros.points[t]) if t in GROUNDED_TOPICS else ros.points[t]
           for t in view.required + view.optional if t in ros.points]
    focal, distance = fit_camera(pts, args.size, view.yaw_rad, view.pitch_rad)
    return args.focal or focal, args.distance or distance


def run(args, tmp):
    """Takes the views; returns {view: None (saved) or why not}."""
    base = load_base(args.config)
    ros = Ros(args.timeout_s)
    xvfb = None
    xvfb_log = open(os.path.join(tmp, "xvfb.log"), "w")
    try:
        results = dict(gather(ros, args))
        if len(results) == len(args.views):
            raise ScreenshotError("no data for any view: " + "; ".join(
                "%s: %s" % kv for kv in results.items()))
        os.makedirs(args.out, exist_ok=True)
        xvfb, display = start_xvfb(args.size, args.timeout_s, xvfb_log)
        log("Xvfb on %s (%dx%d)" % ((display,) + tuple(args.size)))
        for name in args.views:
            if name in results:
                continue
            view = VIEWS[name]
            empty = [t for t in view.required + view.optional if not drawable(ros, t)]
            if all(t in empty for t in view.required + view.optional if ros.seen.get(t)):
                results[name] = "nothing to draw: %s hold no points" % ", ".join(empty)
                log("%s: %s" % (name, results[name]))
                continue  # rviz would draw nothing: no need to wait for it
            if any(t in empty for t in view.required):  # a finished planner: all deleted
                log("%s: %s holds nothing to draw; the view shows the rest" % (
                    name, ", ".join(t for t in view.required if t in empty)))
            focal, distance = camera_of(ros, view, args)
            cfg_file = os.path.join(tmp, name + ".rviz")
            try:
                write_yaml(view_config(base, view, focal, distance, args.size), cfg_file)
            except ValueError as e:
                raise ScreenshotError(str(e))
            png = os.path.join(args.out, name + ".png")
            t0 = time.time()
            results[name] = take_view(name, view, cfg_file, display, ros, args.timeout_s, png,
                                      tmp)
            log("%s: %s (%.0f s)" % (name, "saved " + png if results[name] is None
                                     else results[name], time.time() - t0))
            failed_to_start = (results[name] or "").startswith("rviz failed to start")
            if failed_to_start and all(r is not None for r in results.values()):
                raise ScreenshotError(results[name])  # rviz cannot start: no point going on
    finally:
        stop(xvfb)
        xvfb_log.close()
        ros.close()
    return results


def main(argv=None):
    args = parse_args(argv)
    tmp = tempfile.mkdtemp(prefix="amvs_screenshot_")
    os.chmod(tmp, 0o700)
    try:
        results = run(args, tmp)
    except ScreenshotError as e:
        log("no screenshots: %s" % e)
        return 2
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    missing = {n: why for n, why in results.items() if why is not None}
    saved = [n for n in args.views if results.get(n) is None]
    log("%d of %d views saved in %s%s" % (len(saved), len(args.views), args.out, "".join(
        "; %s missing: %s" % kv for kv in missing.items())))
    return 0 if not missing else 1


if __name__ == "__main__":
    sys.exit(main())
