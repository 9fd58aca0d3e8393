"""The mission supervisor behind scripts/mission (run it through that script, which sets up
the ROS environment). Launches mission.launch on a private ROS master, follows
planner/status and sim/status, records the flown path, then saves the surfel model,
meshes it, evaluates it and writes the results directory:

  metrics.json          flight time, path length, wall time, accuracy, completeness,
                        per-node CPU time, the end state of every node
  model_surfels.ply     the surfel model (surfel/save_model)
  model_mesh.ply        its screened Poisson mesh (poisson_mesh)
  octomap.bt            the volumetric map (octomap/save: octomap's .bt format, for octovis)
  trajectory.csv        the flown path: sim time (s from the first pose) and x y z (m, world)
  trajectory.png        the flown path over the exploration box and the target's footprint,
                        top view and side view, coloured by flight time (matplotlib)
  flight.bag            with --record: what replays the reconstruction (rosbag, lz4)
  completeness.csv      with --snapshot-min M: accuracy and completeness of the surfel model
                        every M sim minutes of the flight and at its end (snapshots/: the
                        index of the saves, each snapshot's eval_model JSON)
  model_view.png        the surfels from above the south-east corner (grey = their colour)
  screenshots/*.png     rviz's views of the model, the map, the path and the planner's
                        markers, taken at the end while the nodes still run (scripts/screenshot)
  roslaunch.log         everything the nodes printed

--scene takes a name under scenes/ (church, capitol, small) or the path of a scene YAML
anywhere (PATH.yaml; its results are named after the file's stem).

main() is a short driver of one function per step; only those that talk to ROS import rospy
and the messages, so that test/unit/test_mission_supervisor.py tests the rest without ROS.
"""
import argparse
import csv
import datetime
import hashlib
import json
import os
import re
import shutil
import signal
import socket
import subprocess
import sys
import threading
import time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
WS = os.environ.get("AMVS_WS", os.path.join(ROOT, ".ws"))
BIN = os.path.join(WS, "devel", "lib", "active_mvs")


def log(msg):
    print("mission: " + msg, flush=True)


def free_port():
    s = socket.socket()
    s.bind(("127.0.0.1", 0))
    port = s.getsockname()[1]
    s.close()
    return port


SCENE_SUFFIXES = (".yaml", ".yml")


def is_scene_path(scene):
    """Whether --scene names a file (it has a directory part or a .yaml / .yml suffix) rather
    than a scene under scenes/."""
    return os.sep in scene or scene.endswith(SCENE_SUFFIXES)


def scene_name(scene):
    """The name results are filed under: the scene itself, or a scene file's stem."""
    if not is_scene_path(scene):
        return scene
    return os.path.splitext(os.path.basename(scene))[0]


def check_scene_file(path):
    """None if path is a readable YAML file holding a mapping (what the simulator's loader
    reads), else what is wrong with it. The loader itself checks the fields (scene_info)."""
    import yaml
    if not os.path.exists(path):
        return "no scene file %s" % path
    if not os.path.isfile(path):
        return "scene %s is not a file" % path
    try:
        with open(path) as f:
            scene = yaml.safe_load(f)
    except OSError as e:
        return "cannot read scene file %s: %s" % (path, e.strerror or e)
    except yaml.YAMLError as e:
        return "scene file %s is not valid YAML: %s" % (path, " ".join(str(e).split()))
    if not isinstance(scene, dict):
        return ("scene file %s does not hold a scene: a YAML mapping (bounding_box, start_pose, "
                "meshes, ...) was expected, it holds %s" % (
                    path, "nothing" if scene is None else "a " + type(scene).__name__))
    return None


def parse_scene_info(text):
    """The boxes of `scene_tool info` (its lines `bounding_box min [x y z] max [x y z]`, the
    same for target_box, `start [x y z]`): {"bounding_box": (min, max), "target_box": (min,
    max), "start": [x, y, z]} in metres, world frame. Raises ValueError if a box is missing."""
    number = r"[-+0-9.eE]+"
    triple = r"\[(%s) (%s) (%s)\]" % (number, number, number)
    info = {}
    for line in text.splitlines():
        m = re.match(r"^(bounding_box|target_box)\s+min %s max %s\s*$" % (triple, triple), line)
        if m:
            v = [float(g) for g in m.groups()[1:]]
            info[m.group(1)] = (v[:3], v[3:])
        m = re.match(r"^start\s+%s\s*$" % triple, line)
        if m:
            info["start"] = [float(g) for g in m.groups()]
    missing = [k for k in ("bounding_box", "target_box") if k not in info]
    if missing:
        raise ValueError("scene_tool info printed no %s line" % " and no ".join(missing))
    return info


def scene_info(scene_file, bin_dir):
    """Loads the scene with the simulator's own loader (`scene_tool info`): its boxes (see
    parse_scene_info), or raises ValueError with the loader's message (the file and the field)."""
    r = subprocess.run([os.path.join(bin_dir, "scene_tool"), "info", scene_file],
                       capture_output=True, text=True)
    if r.returncode != 0:
        why = (r.stderr.strip() or r.stdout.strip() or "exit status %d" % r.returncode)
        raise ValueError(why.replace("scene_tool: ", "", 1))
    return parse_scene_info(r.stdout)


def child_pids(pid):
    """The PIDs of the processes pid started (roslaunch's: the nodes), as strings."""
    try:
        return subprocess.run(["pgrep", "-P", str(pid)], capture_output=True,
                              text=True).stdout.split()
    except OSError:
        return []


def node_proc_files(launch_pid, proc_file):
    """(node name, text of /proc/PID/<proc_file>) of every node process under roslaunch; the
    name is the process's __name:= argument (else its program's name). Processes that ended
    meanwhile are left out."""
    for pid in child_pids(launch_pid):
        try:
            with open("/proc/%s/cmdline" % pid, "rb") as f:
                args = f.read().decode(errors="replace").split("\0")
            with open("/proc/%s/%s" % (pid, proc_file)) as f:
                text = f.read()
        except OSError:
            continue
        name = next((a.split(":=", 1)[1] for a in args if a.startswith("__name:=")),
                    os.path.basename(args[0]))
        yield name, text


def node_cpu_seconds(launch_pid):
    """CPU seconds (user + system) of every node process under roslaunch, by node name."""
    ticks = os.sysconf("SC_CLK_TCK")
    out = {}
    for name, stat in node_proc_files(launch_pid, "stat"):
        fields = stat.rsplit(")", 1)[1].split()
        out[name] = round((int(fields[11]) + int(fields[12])) / ticks, 1)
    return out


def node_peak_rss_mb(launch_pid):
    """Peak resident memory (VmHWM of /proc/PID/status, MiB) of every node process under
    roslaunch so far, by node name."""
    out = {}
    for name, status in node_proc_files(launch_pid, "status"):
        hwm = next((line.split()[1] for line in status.splitlines()
                    if line.startswith("VmHWM:")), None)
        if hwm is not None:
            out[name] = round(int(hwm) / 1024.0, 1)
    return out


# trajectory.png: its size in pixels (width, height) and the flight time (s) from which the
# colour bar counts minutes instead of seconds.
TRAJECTORY_PLOT_PX = (1400, 620)
MINUTES_FROM_S = 120.0


def write_trajectory_csv(path, csv_file):
    """trajectory.csv: one row per recorded pose, t_s (sim seconds from the first) and
    x_m y_m z_m (world frame)."""
    t0 = path[0][0] if path else 0.0
    with open(csv_file, "w") as f:
        f.write("t_s,x_m,y_m,z_m\n")
        for t, x, y, z in path:
            f.write("%.3f,%.3f,%.3f,%.3f\n" % (t - t0, x, y, z))


def target_triangles(gt_dir):
    """The target's triangles (M x 3 x 3, world frame, m) from the exported ground truth
    (gt_dir/target_mesh.ply), or None if there is none."""
    mesh = os.path.join(gt_dir, "target_mesh.ply")
    if not os.path.isfile(mesh):
        return None
    import numpy as np
    vertices, faces = read_ply_mesh(mesh)
    if not len(faces):
        return None
    if faces.min() < 0 or faces.max() >= len(vertices):
        raise ValueError("%s: a face indexes a vertex that does not exist" % mesh)
    xyz = np.stack([vertices["x"], vertices["y"], vertices["z"]], axis=1).astype(float)
    return xyz[faces]


def flight_time_axis(t_s):
    """The colour bar's values and unit for sim times t_s (s): from the first, in s, or in min
    when the flight lasts more than MINUTES_FROM_S."""
    import numpy as np
    t = np.asarray(t_s, float)
    t = t - t[0] if len(t) else t
    if len(t) and t[-1] > MINUTES_FROM_S:
        return t / 60.0, "min"
    return t, "s"


# The plot's colours: the exploration box's outline and the target's footprint.
BOX_GREY, TARGET_GREY = "0.35", "0.72"


def plot_trajectory(path, bounding_box, png, target=None, target_box=None, title=""):
    """trajectory.png: the flown path in a top view (x-y) and a side view (x-z, seen from -y),
    coloured by flight time (colour bar in s, or min for flights over 2 min), over the
    exploration box (bounding_box: (min, max), m) and the target's footprint: its triangles
    projected (target: M x 3 x 3, m) or, without them, target_box. path: [(t_s, x, y, z)] in
    the world frame, t_s sim seconds. matplotlib's Agg backend (no display); the image is
    TRAJECTORY_PLOT_PX pixels."""
    import numpy as np
    from matplotlib import colormaps, colors
    from matplotlib.collections import LineCollection
    from matplotlib.figure import Figure

    lo, hi = np.asarray(bounding_box[0], float), np.asarray(bounding_box[1], float)
    p = np.asarray([q[1:] for q in path], float).reshape(-1, 3)
    t, unit = flight_time_axis([q[0] for q in path])
    cmap = colormaps["viridis"]
    norm = colors.Normalize(0.0, max(float(t[-1]) if len(t) else 1.0, 1e-6))
    dpi = 100
    fig = Figure(figsize=(TRAJECTORY_PLOT_PX[0] / dpi, TRAJECTORY_PLOT_PX[1] / dpi), dpi=dpi,
                 layout="constrained")
    # Both views as tall as the figure allows: widths in proportion to their aspect ratios.
    span = np.maximum(hi - lo, 1e-3)
    ax_top, ax_side = fig.subplots(1, 2, gridspec_kw={
        "width_ratios": [span[0] / span[1], span[0] / span[2]]})
    for ax, axes, name in ((ax_top, (0, 1), "top view (x-y)"),
                           (ax_side, (0, 2), "side view (x-z, seen from the south)")):
        draw_view(ax, axes, (lo, hi), p, t, (cmap, norm), target, target_box)
        ax.set_title(name)
    ax_top.legend(handles=legend_handles(cmap), loc="upper right", fontsize=8,
                  framealpha=0.85)
    fig.colorbar(LineCollection([], cmap=cmap, norm=norm), ax=[ax_top, ax_side], shrink=0.8,
                 label="flight time (sim %s)" % unit)
    summary = ("%d poses, %.1f sim %s" % (len(p), float(t[-1]), unit) if len(p)
               else "no path recorded")
    fig.suptitle((title + ": " if title else "") + summary)
    fig.savefig(png, dpi=dpi)


def draw_view(ax, axes, box, p, t, colour, target, target_box):
    """One view of plot_trajectory: world axes (i, j) projected on the plot's x and y, the
    exploration box (min, max), the target (triangles, or its box), the path p (N x 3) coloured
    by t with colour = (colormap, normalisation), its start and end; limits, labels, grid."""
    import numpy as np
    from matplotlib.collections import LineCollection, PolyCollection
    from matplotlib.patches import Rectangle
    (i, j), (lo, hi), names = axes, box, "xyz"
    ax.add_patch(Rectangle((lo[i], lo[j]), hi[i] - lo[i], hi[j] - lo[j], fill=False,
                           edgecolor=BOX_GREY, linestyle="--", linewidth=1.2))
    if target is not None and len(target):
        # Not antialiased: the seams between adjacent triangles would show.
        ax.add_collection(PolyCollection(target[:, :, [i, j]], facecolors=TARGET_GREY,
                                         edgecolors=TARGET_GREY, linewidths=0.4,
                                         antialiaseds=False))
    elif target_box is not None:
        tlo, thi = target_box
        ax.add_patch(Rectangle((tlo[i], tlo[j]), thi[i] - tlo[i], thi[j] - tlo[j],
                               facecolor=TARGET_GREY, edgecolor="0.5"))
    if len(p) >= 2:
        segments = np.stack([p[:-1][:, [i, j]], p[1:][:, [i, j]]], axis=1)
        lc = LineCollection(segments, cmap=colour[0], norm=colour[1], linewidths=2.0)
        lc.set_array(0.5 * (t[:-1] + t[1:]))
        ax.add_collection(lc)
    if len(p):
        ax.plot(p[0, i], p[0, j], "o", color="tab:green", markersize=8, zorder=5)
        ax.plot(p[-1, i], p[-1, j], "s", color="tab:red", markersize=7, zorder=5)
    # The box, widened to the path if it left the box, with a 3 % margin.
    ext_lo = np.minimum(lo, p.min(axis=0)) if len(p) else lo
    ext_hi = np.maximum(hi, p.max(axis=0)) if len(p) else hi
    pad = 0.03 * max(ext_hi[i] - ext_lo[i], ext_hi[j] - ext_lo[j])
    ax.set_xlim(ext_lo[i] - pad, ext_hi[i] + pad)
    ax.set_ylim(ext_lo[j] - pad, ext_hi[j] + pad)
    ax.set_aspect("equal")
    ax.set_xlabel("%s (m)" % names[i])
    ax.set_ylabel("%s (m)" % names[j])
    ax.grid(True, linewidth=0.3, alpha=0.5)


def legend_handles(cmap):
    """The legend of plot_trajectory: path, start, end, exploration box, target footprint."""
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch
    return [Line2D([], [], color=cmap(0.6), linewidth=2, label="flown path"),
            Line2D([], [], marker="o", color="tab:green", linestyle="", label="start"),
            Line2D([], [], marker="s", color="tab:red", linestyle="", label="end"),
            Patch(facecolor="none", edgecolor=BOX_GREY, linestyle="--", label="exploration box"),
            Patch(facecolor=TARGET_GREY, edgecolor="0.5", label="target footprint")]


def read_ply_header(data):
    """A PLY's header from its bytes: (offset of the first element's data, [(element name,
    count, [the words after "property" of each of its properties])])."""
    end = data.index(b"end_header\n") + len(b"end_header\n")
    elements = []
    for line in data[:end].decode(errors="replace").splitlines():
        words = line.split()
        if words[:1] == ["element"]:
            elements.append((words[1], int(words[2]), []))
        elif words[:1] == ["property"] and elements:
            elements[-1][2].append(words[1:])
    return end, elements


def read_ply_mesh(path):
    """The vertex table and the triangles (M x 3 vertex indices) of a binary little-endian
    PLY (what common::writePly and scene_tool export-gt write). Raises ValueError for a face
    that is not a triangle."""
    import numpy as np
    with open(path, "rb") as f:
        data = f.read()
    vertices, end = read_ply_vertices(path, data=data, with_end=True)
    faces, count_type, index_type = 0, None, None
    types = {"uchar": "u1", "uint8": "u1", "int": "<i4", "int32": "<i4", "uint": "<u4",
             "uint32": "<u4"}
    for name, count, properties in read_ply_header(data)[1]:
        if name != "face":
            continue
        faces = count
        for words in properties:
            if words[0] == "list":
                count_type, index_type = types[words[1]], types[words[2]]
    if faces == 0 or count_type is None:
        return vertices, np.zeros((0, 3), int)
    dtype = np.dtype([("n", count_type), ("i", index_type, (3,))])
    table = np.frombuffer(data[end:end + faces * dtype.itemsize], dtype=dtype)
    if len(table) != faces or np.any(table["n"] != 3):
        raise ValueError("%s: only triangle faces are read" % path)
    return vertices, table["i"].astype(int)


def read_ply_vertices(path, data=None, with_end=False):
    """The vertex table of a binary little-endian PLY (what common::writePly writes); with
    with_end also the byte offset where the next element starts. data: the file's bytes if
    already read."""
    import numpy as np
    if data is None:
        with open(path, "rb") as f:
            data = f.read()
    end, elements = read_ply_header(data)
    types = {"float": "<f4", "double": "<f8", "uchar": "u1", "int": "<i4", "uint": "<u4"}
    count, fields = 0, []
    for name, n, properties in elements:
        if name == "vertex":
            count = n
            fields += [(words[1], types[words[0]]) for words in properties if words[0] != "list"]
    dtype = np.dtype(fields)
    vertices = np.frombuffer(data[end:end + count * dtype.itemsize], dtype=dtype)
    return (vertices, end + count * dtype.itemsize) if with_end else vertices


def plot_model(surfel_ply, png):
    """An oblique orthographic view of the surfels (far ones drawn first)."""
    import cv2
    import numpy as np
    v = read_ply_vertices(surfel_ply)
    if len(v) == 0:
        return
    x, y, z = v["x"], v["y"], v["z"]
    az, el = np.radians(35.0), np.radians(25.0)
    right = np.cos(az) * x - np.sin(az) * y
    ahead = np.sin(az) * x + np.cos(az) * y
    up = np.cos(el) * z - np.sin(el) * ahead
    depth = np.sin(el) * z + np.cos(el) * ahead
    w, h = 900, 600
    span = max(np.ptp(right), np.ptp(up) * 1.5, 1e-3)
    scale = 0.9 * w / span
    u = ((right - right.mean()) * scale + w / 2).astype(int)
    r = (-(up - up.min()) * scale + h * 0.95).astype(int)
    grey = v["red"] if "red" in v.dtype.names else np.full(len(v), 96, np.uint8)
    img = np.full((h, w), 255, np.uint8)
    order = np.argsort(-depth)
    inside = (u >= 0) & (u < w) & (r >= 0) & (r < h)
    order = order[inside[order]]
    img[r[order], u[order]] = grey[order]
    cv2.imwrite(png, img)


class Watcher:
    """Keeps the latest status messages and the flown path (ground truth: (t_s, x, y, z) with
    the odometry's sim time, a pose every 0.2 m)."""

    def __init__(self):
        import rospy
        from active_mvs.msg import MissionStatus
        from nav_msgs.msg import Odometry
        self.lock = threading.Lock()
        self.planner = None
        self.sim = None
        self.monitor = None
        self.path = []
        self.last_ack = None  # the latest keyframe id depth_node acknowledged (depth/ack)
        self.acked = set()  # every keyframe id it acknowledged
        self.surfel_received = 0  # depth maps surfel_node has handled (surfel/received)
        from std_msgs.msg import UInt32
        rospy.Subscriber("depth/ack", UInt32, self._ack, queue_size=100)
        rospy.Subscriber("surfel/received", UInt32, self._received, queue_size=10)
        rospy.Subscriber("planner/status", MissionStatus, self._set("planner"))
        rospy.Subscriber("sim/status", MissionStatus, self._set("sim"))
        rospy.Subscriber("monitor/status", MissionStatus, self._set("monitor"))
        rospy.Subscriber("ground_truth/odometry", Odometry, self._odom, queue_size=50)

    def _ack(self, msg):
        with self.lock:
            self.last_ack = msg.data if self.last_ack is None else max(self.last_ack, msg.data)
            self.acked.add(msg.data)

    def _received(self, msg):
        with self.lock:
            self.surfel_received = max(self.surfel_received, msg.data)

    def received(self):
        with self.lock:
            return self.surfel_received

    def _set(self, name):
        def cb(msg):
            with self.lock:
                setattr(self, name, msg)
        return cb

    def _odom(self, msg):
        p = msg.pose.pose.position
        with self.lock:
            if not self.path or sum(
                    (a - b) ** 2 for a, b in zip(self.path[-1][1:], (p.x, p.y, p.z))) > 0.04:
                self.path.append((msg.header.stamp.to_sec(), p.x, p.y, p.z))


def status_dict(msg):
    if msg is None:
        return None
    return {"state": msg.state, "flight_time_s": round(msg.flight_time_s, 2),
            "path_length_m": round(msg.path_length_m, 2), "keyframes": msg.keyframes,
            "surfels": msg.surfels, "explored_fraction": round(msg.explored_fraction, 4),
            "message": msg.message}


# The planners a mission flies: planner_node's modes (its PlannerMode names) and the
# ablations of mode ours (docs/mission.md): ours-no-cmaes flies the inspection paths as
# joined, without the CMA-ES refinement (ours/trajectory/optimize false); ours-explore is
# part 1 only, exploration without inspection (ours/inspection/enabled false); nbv and subcov
# are the paper's explore-then-exploit baselines (a circular scan, then next best views or one
# budgeted coverage tour), flown with the camera pitched BASELINE_PITCH_DEG down.
PLANNERS = ["circular", "ours", "ours-no-cmaes", "ours-explore", "nbv", "subcov"]
BASELINE_PLANNERS = ("nbv", "subcov")
BASELINE_PITCH_DEG = 20.0  # PAPER.md VI: "an initial scan ... with a camera pitch of 20 degrees"
ABLATIONS = {"ours-no-cmaes": ("ours", "no_cmaes"), "ours-explore": ("ours", "explore")}


def number_reader(kind=float, minimum=0.0, inclusive=False, unit=""):
    """An argparse type: a finite number of `kind` (float or int) above `minimum` (at least
    it when inclusive), its error naming the unit ("'x' is not a number of seconds > 0")."""
    what = "an integer" if kind is int else "a number" + (" of " + unit if unit else "")
    bound = "%s %s %g" % (what, ">=" if inclusive else ">", minimum)

    def read(text):
        try:
            value = kind(text)
        except ValueError:
            value = float("nan")
        ok = value >= minimum if inclusive else value > minimum
        if not ok or value == float("inf"):
            raise argparse.ArgumentTypeError("'%s' is not %s" % (text, bound))
        return value
    return read


# argparse types: --progress-s (seconds > 0), --snapshot-min (minutes >= 0, 0: off).
positive_seconds = number_reader(unit="seconds")
non_negative_minutes = number_reader(inclusive=True, unit="minutes")
non_negative_metres = number_reader(inclusive=True, unit="metres")


def image_size(text, min_px=32, example="376x240"):
    """argparse type of --image-size: "WxH" in pixels, each in [min_px, 4096] (scripts/screenshot
    uses it with its own bounds)."""
    parts = text.lower().split("x")
    try:
        size = tuple(int(p) for p in parts)
    except ValueError:
        size = ()
    if len(size) != 2 or not all(min_px <= v <= 4096 for v in size):
        raise argparse.ArgumentTypeError(
            "'%s' is not WIDTHxHEIGHT in pixels, each in [%d, 4096] (e.g. %s)" %
            (text, min_px, example))
    return size


def parse_args(argv=None):
    """The command line of scripts/mission (argv without the program name; None: sys.argv)."""
    ap = argparse.ArgumentParser(prog="scripts/mission")
    ap.add_argument("--scene", default="church",
                    help="a scene under scenes/ (church, capitol, small) or a scene file "
                         "PATH.yaml anywhere (results named after its stem)")
    ap.add_argument("--planner", default="circular")
    ap.add_argument("--timeout-min", type=float, default=180.0, help="wall-clock limit")
    ap.add_argument("--progress-s", type=positive_seconds, default=30.0, metavar="S",
                    help="a progress line every S wall seconds (default 30)")
    ap.add_argument("--results", default="", help="results directory (default: results/<scene>-<planner>-<time>)")
    ap.add_argument("--quick", action="store_true",
                    help="376x240 images and a keyframe every 5 frames (a fast smoke mission)")
    ap.add_argument("--image-size", type=image_size, default=None, metavar="WxH",
                    help="the camera's image size in pixels (default 752x480, 376x240 with "
                         "--quick; the field of view stays 90 degrees across)")
    ap.add_argument("--headless", default="true", choices=["true", "false"])
    ap.add_argument("--depth", default="remode", choices=["remode", "ground_truth"],
                    help="depth maps: REMODE (online MVS) or the simulator's true depth")
    ap.add_argument("--seed", type=int, default=1, help="the planner's seed")
    ap.add_argument("--camera-pitch-deg", type=float, default=None, metavar="DEG",
                    help="the rig's pitch below the horizon, for the simulator and the planner "
                         "(default: %g for nbv and subcov, as in the paper, else the URDF's 5)"
                         % BASELINE_PITCH_DEG)
    ap.add_argument("--subcov-budget-s", type=positive_seconds, default=None, metavar="S",
                    help="Sub-Cov's travel budget for its coverage tour, sim seconds (default: "
                         "config/planner.yaml subcov/budget_s); tuned per scene (docs/mission.md)")
    ap.add_argument("--slam", default="ground_truth",
                    choices=["ground_truth", "visual", "noisy_ground_truth"],
                    help="slam_node's mode: the true poses, stereo visual SLAM, or the true "
                         "poses with drift and noise (docs/slam.md)")
    ap.add_argument("--view-pass-m", type=non_negative_metres, default=None, metavar="M",
                    help="ours: the sideways pass flown at each reached view while its depth "
                         "is awaited, metres (default: config/planner.yaml ours/view_pass_m; "
                         "0 holds still at the view, as before 2026-12-22)")
    ap.add_argument("--fly-on", default=None, choices=["true", "false"],
                    help="ours: after the view's pass, fly on toward the tour's next view while "
                         "the map is awaited (default: config/planner.yaml "
                         "ours/fly_on_while_waiting; false hovers, as before session 15)")
    ap.add_argument("--snapshot-min", type=non_negative_minutes, default=0.0, metavar="M",
                    help="save the surfel model every M sim minutes of the flight into "
                         "<results>/snapshots/ and evaluate each after the flight into "
                         "completeness.csv (default 0: no snapshots; scripts/experiment uses 1)")
    ap.add_argument("--keep-snapshots", action="store_true",
                    help="keep the snapshots' PLY files after their evaluation (deleted by "
                         "default: up to 70 MB each on the church)")
    ap.add_argument("--screenshots", default="true", choices=["true", "false"],
                    help="take rviz's screenshots at the end (default true; false saves "
                         "about a minute per mission, e.g. in tests and sweeps)")
    ap.add_argument("--respawn", default="true", choices=["true", "false"],
                    help="respawn depth_node, surfel_node, volumetric_node and planner_node when "
                         "they die, the model and the map restored from checkpoints in "
                         "<results>/checkpoints/ (default true; false: a dead node ends the "
                         "mission)")
    ap.add_argument("--record", action="store_true",
                    help="record flight.bag (rosbag, lz4) in the results directory: keyframes, "
                         "poses, camera info, ground truth, the planner's commands and statuses")
    args = ap.parse_args(argv)
    # What the results are filed under, and the scene file of a --scene PATH (absolute, from
    # the caller's directory); check_args sets it for a scene under scenes/.
    args.scene_name = scene_name(args.scene)
    args.scene_file = os.path.abspath(args.scene) if is_scene_path(args.scene) else None
    return args


def check_args(args, root):
    """The scene file of args.scene (a name under root/scenes/, or a path), or None (after
    saying why) if the scene does not exist or is no YAML mapping, or the planner does not
    exist: then nothing may be run."""
    if args.scene_file is not None:
        scene_file = args.scene_file
        why = check_scene_file(scene_file)
        if why is not None:
            log(why + ". Nothing was run.")
            return None
    else:
        scene_file = os.path.join(root, "scenes", args.scene + ".yaml")
        if not os.path.isfile(scene_file):
            log("no scene %s (scenes/*.yaml: %s; or give a scene file: --scene PATH.yaml)" % (
                scene_file, ", ".join(sorted(f[:-5] for f in os.listdir(
                    os.path.join(root, "scenes")) if f.endswith(".yaml")))))
            return None
    if args.planner not in PLANNERS:
        log("planner '%s' does not exist; planners: %s. Nothing was run." % (
        args.planner, ", ".join(PLANNERS)))
        return None
    return scene_file


def make_results_dir(args, root, stamp):
    """Creates the results directory (--results, or results/<scene>-<planner>-<stamp> with
    results/latest pointing there) and returns its absolute path."""
    out = os.path.abspath(args.results or os.path.join(root, "results", "%s-%s-%s" % (
        args.scene_name, args.planner + ("-gtdepth" if args.depth == "ground_truth" else ""),
        stamp)))
    os.makedirs(out, exist_ok=True)
    latest = os.path.join(root, "results", "latest")
    if not args.results:
        try:
            if os.path.islink(latest):
                os.unlink(latest)
            os.symlink(out, latest)
        except OSError:
            pass
    return out


def ground_truth_dir(args, scene_file, root):
    """results/gt/<scene>/ for a scene under scenes/; results/gt/<stem>-<8 hex digits of the
    file's SHA-256>/ for a scene file given by its path, so that two files of one name, or an
    edited file, do not share a stale ground truth."""
    if args.scene_file is None:
        return os.path.join(root, "results", "gt", args.scene_name)
    digest = file_sha256(scene_file)[:8]
    return os.path.join(root, "results", "gt", "%s-%s" % (args.scene_name, digest))


# What scene_tool export-gt computes; a ground truth exported under another is exported
# again. 2: samples count as seen only along a line of sight that crosses no triangle (before,
# the rendered depth's tolerance kept surfaces hidden a few decimetres under others).
GT_VERSION = "2 line-of-sight"
GT_VERSION_FILE = "gt_version.txt"


def export_ground_truth(scene, scene_file, gt_dir, bin_dir):
    """gt_dir (scene_tool export-gt, once per scene and GT_VERSION); returns it."""
    stamp = os.path.join(gt_dir, GT_VERSION_FILE)
    current = os.path.isfile(os.path.join(gt_dir, "target_points.ply"))
    if current:
        try:
            with open(stamp) as f:
                current = f.read().strip() == GT_VERSION
        except OSError:
            current = False
    if not current:
        log("exporting the ground truth of %s" % scene)
        subprocess.run([os.path.join(bin_dir, "scene_tool"), "export-gt", scene_file, gt_dir,
                        "0.05"], check=True)
        with open(stamp, "w") as f:
            f.write(GT_VERSION + "\n")
    return gt_dir


BAG_NAME = "flight.bag"


def launch_arguments(args, out="", box=None):
    """The name:=value arguments of mission.launch (out: the results directory, where
    --record's bag goes; box: (min, max), the exploration box the simulator's loader gives
    the scene, which the nodes then use whether or not the file has one)."""
    mode, ablation = ABLATIONS.get(args.planner, (args.planner, None))
    launch_args = ["scene:=" + args.scene_name, "planner:=" + mode,
                   "headless:=" + args.headless, "depth:=" + args.depth, "seed:=%d" % args.seed]
    if ablation is not None:
        launch_args.append("ablation:=" + ablation)
    pitch = camera_pitch_deg(args)
    if pitch is not None:
        launch_args.append("camera_pitch_deg:=%g" % pitch)
    if getattr(args, "subcov_budget_s", None) is not None:
        launch_args.append("subcov_budget_s:=%g" % args.subcov_budget_s)
    if getattr(args, "view_pass_m", None) is not None:
        launch_args.append("view_pass_m:=%g" % args.view_pass_m)
    if getattr(args, "fly_on", None) is not None:
        launch_args.append("fly_on:=%s" % args.fly_on)
    if getattr(args, "slam", "ground_truth") != "ground_truth":
        launch_args.append("slam:=" + args.slam)
    if args.scene_file is not None:
        launch_args.append("scene_file:=" + args.scene_file)
    if box is not None:
        launch_args += ["bbox_%s:=[%s]" % (name, ",".join("%g" % v for v in corner))
                        for name, corner in zip(("min", "max"), box)]
    size = args.image_size or ((376, 240) if args.quick else None)
    if size is not None:
        launch_args += ["image_width_px:=%d" % size[0], "image_height_px:=%d" % size[1]]
    if args.quick:
        launch_args.append("keyframe_interval:=5")
    if args.record:
        launch_args += ["record:=true", "bag:=" + os.path.join(out, BAG_NAME)]
    if getattr(args, "respawn", "true") == "true" and out:
        launch_args.append("checkpoint_dir:=" + os.path.join(os.path.abspath(out), CHECKPOINTS))
    return launch_args


CHECKPOINTS = "checkpoints"


def camera_pitch_deg(args):
    """The rig's pitch a mission sets (degrees down), or None for the URDF's."""
    pitch = getattr(args, "camera_pitch_deg", None)
    if pitch is None and args.planner in BASELINE_PLANNERS:
        pitch = BASELINE_PITCH_DEG
    return pitch


def node_restarts(launch_log_path):
    """How often roslaunch respawned each node ({name: count}), from its log's "[name-N]
    restarting process" lines; {} if none or the log cannot be read."""
    counts = {}
    try:
        with open(launch_log_path, errors="replace") as f:
            for line in f:
                m = re.search(r"\[([A-Za-z_][A-Za-z0-9_]*)-\d+\] restarting process", line)
                if m:
                    counts[m.group(1)] = counts.get(m.group(1), 0) + 1
    except OSError:
        pass
    return counts


def start_launch(args, out, box=None):
    """Starts roslaunch mission.launch on a private master (a free port; ROS_MASTER_URI of
    this process too), its output in roslaunch.log. Returns (process, open log file)."""
    port = free_port()
    env = dict(os.environ, ROS_MASTER_URI="http://127.0.0.1:%d" % port)
    os.environ["ROS_MASTER_URI"] = env["ROS_MASTER_URI"]
    launch_args = launch_arguments(args, out, box)
    os.makedirs(os.path.join(out, CHECKPOINTS), exist_ok=True)
    launch_log = open(os.path.join(out, "roslaunch.log"), "w")
    launch = subprocess.Popen(["roslaunch", "-p", str(port), "active_mvs", "mission.launch"] +
                              launch_args, stdout=launch_log, stderr=subprocess.STDOUT, env=env,
                              preexec_fn=os.setsid)
    log("roslaunch mission.launch %s (master on port %d, pid %d)" % (" ".join(launch_args), port,
                                                                     launch.pid))
    return launch, launch_log


def stop_launch(launch, grace_s=30.0):
    """SIGINT to the launch's process group if it still runs; if roslaunch has not ended
    after grace_s, SIGKILL to the group and to every node it started. roslaunch starts each
    node in a session of its own, out of the group's reach: killed alone, it would leave
    the nodes running (and a recording unclosed) with nobody to stop them."""
    if launch.poll() is not None:
        return
    nodes = set(child_pids(launch.pid))
    os.killpg(launch.pid, signal.SIGINT)
    try:
        launch.wait(timeout=grace_s)
        return
    except subprocess.TimeoutExpired:
        pass
    nodes.update(child_pids(launch.pid))
    log("roslaunch did not stop within %.0f s: killing it and its %d nodes" % (grace_s, len(nodes)))
    os.killpg(launch.pid, signal.SIGKILL)
    for pid in nodes:
        try:
            os.kill(int(pid), signal.SIGKILL)
        except (OSError, ValueError):
            pass  # gone already
    launch.wait()


def mission_header(args, stamp):
    """The first entries of metrics.json: what was flown."""
    header = {"scene": args.scene_name, "planner": args.planner, "quick": args.quick,
            "depth": args.depth, "seed": args.seed,
            "started_utc": stamp}
    if args.scene_file is not None:
        header["scene_file"] = args.scene_file
    if args.image_size is not None:
        header["image_size_px"] = list(args.image_size)
    if args.snapshot_min > 0:
        header["snapshot_min"] = args.snapshot_min
    pitch = camera_pitch_deg(args)
    header["camera_pitch_deg"] = 5.0 if pitch is None else pitch
    if args.planner == "subcov" and getattr(args, "subcov_budget_s", None) is not None:
        header["subcov_budget_s"] = args.subcov_budget_s
    if getattr(args, "view_pass_m", None) is not None:
        header["view_pass_m"] = args.view_pass_m
    if getattr(args, "fly_on", None) is not None:
        header["fly_on"] = args.fly_on == "true"
    header["slam"] = getattr(args, "slam", "ground_truth")
    return header


def wait_for_master(launch, timeout_s=60.0):
    """Waits until the launch's ROS master answers; raises if it does not come up."""
    deadline = time.time() + timeout_s
    while True:
        try:
            import rosgraph
            if rosgraph.Master("/mission").is_online():
                return
        except Exception:
            pass
        if time.time() > deadline or launch.poll() is not None:
            raise RuntimeError("the ROS master did not come up (see roslaunch.log)")
        time.sleep(0.5)


class SignalLatch:
    """SIGINT (Ctrl-C) or SIGTERM ends the flight but not the mission: the model, the map and
    the metrics so far are still saved and evaluated, with the cause. A second signal aborts
    at once (KeyboardInterrupt)."""

    def __init__(self):
        self.signal = None  # the name of the first signal, "SIGINT" or "SIGTERM"

    def __call__(self, signum, _frame):
        if self.signal is not None:
            raise KeyboardInterrupt
        self.signal = signal.Signals(signum).name
        log("%s: ending the flight, saving what was built (again to abort)" % self.signal)

    def install(self):
        signal.signal(signal.SIGINT, self)
        signal.signal(signal.SIGTERM, self)


def end_condition(planner, sim, launch_rc, signal_name, now, limit, planner_end_states):
    """Why the flight ends, or None while it goes on, from the latest planner/status and
    sim/status (None before the first), the launch's return code (None while it runs), the
    pending signal's name (None if none), the wall clock and its limit. The first that holds,
    in this order: the wall-clock limit, a signal, the launch exited (a required node died),
    a collision (sim state "failed"), the planner in one of planner_end_states (done or failed)."""
    if now >= limit:
        return "timeout"
    if signal_name is not None:
        return "interrupted by %s" % signal_name
    if launch_rc is not None:
        return "roslaunch exited (%d): a required node died, see roslaunch.log" % launch_rc
    if sim is not None and sim.state == "failed":
        return "collision: " + sim.message
    if planner is not None and planner.state in planner_end_states:
        return "planner " + planner.state
    return None


# Wall seconds to wait, at the planner's end, for the simulator's hold with the pipeline
# quiet (wait_for_idle_hold).
HOLD_WAIT_S = 60.0


def sim_counter(message, name):
    """The integer `name=N` of a sim/status message, or None."""
    m = re.search(r"(?:^|\s)%s=(\d+)" % re.escape(name), message)
    return int(m.group(1)) if m else None


def holding(sim):
    """True when sim/status says the simulator holds at the mission's end
    (lockstep/hold_after_done_s): no image or keyframe comes any more."""
    return sim is not None and "holding" in sim.message


def wait_for_idle_hold(watcher, timeout_s, settle_s=2.0, clock=time.time, sleep=time.sleep):
    """Waits (at most timeout_s) until the simulator holds and the pipeline has gone quiet:
    the simulator's count of keyframes not yet answered (`lockstep_pending`) and the depth
    node's last ack have not changed for settle_s. Returns whether that came. The depth
    node's flush before that would race its last keyframes, and two runs would save
    different models. (The count need not reach 0: an ack sent before the simulator's
    subscription had connected leaves its keyframe pending for ever.)"""
    deadline = clock() + timeout_s
    last, since = None, None
    while True:
        with watcher.lock:
            sim, ack = watcher.sim, watcher.last_ack
        if holding(sim):
            state = (sim_counter(sim.message, "lockstep_pending"), ack)
            if state != last:
                last, since = state, clock()
            elif clock() - since >= settle_s:
                return True
        if clock() >= deadline:
            return False
        sleep(0.1)


def progress_line(wall_s, planner, sim, monitor):
    """The line logged every 30 s while the mission flies."""
    return "%4.0f s wall: sim %s t=%.0f s, planner %s (%s)%s" % (
        wall_s, sim.state if sim else "-", sim.flight_time_s if sim else 0,
        planner.state if planner else "-", planner.message if planner else "",
        (", monitor: " + monitor.message) if monitor else "")


def follow_mission(watcher, launch, latch, wall0, limit, planner_end_states, clock=time.time,
                   sleep=time.sleep, progress_s=30.0, tick=None):
    """Checks the end condition every second, logs progress every progress_s; returns the end
    reason. tick: called with the latest sim/status (or None) every second while the flight
    goes on (the surfel snapshots, SurfelSnapshots)."""
    last_print = 0.0
    while True:
        with watcher.lock:
            planner, sim, monitor = watcher.planner, watcher.sim, watcher.monitor
        reason = end_condition(planner, sim, launch.poll(), latch.signal, clock(), limit,
                               planner_end_states)
        if reason is not None:
            return reason
        if tick is not None:
            tick(sim)
        if clock() - last_print > progress_s:
            last_print = clock()
            log(progress_line(clock() - wall0, planner, sim, monitor))
        sleep(1.0)


def ros_save_service():
    """call(service, path, timeout_s) through rospy: waits for a SaveModel service, calls it."""
    import rospy
    from active_mvs.srv import SaveModel

    def call(service, path, timeout_s):
        rospy.wait_for_service(service, timeout=timeout_s)
        return rospy.ServiceProxy(service, SaveModel)(path)
    return call


def ros_trigger_service():
    """call(service, timeout_s) through rospy: waits for a std_srvs/Trigger service, calls it."""
    def call(service, timeout_s):
        import rospy
        from std_srvs.srv import Trigger
        rospy.wait_for_service(service, timeout=timeout_s)
        return rospy.ServiceProxy(service, Trigger)()
    return call


def flush_total(message):
    """The count of depth maps depth_node has published in all, from its depth/flush answer
    ("published 3 pending depth maps; 301 depth maps in all"); None if the answer has none."""
    m = re.search(r"(\d+) depth maps in all", message or "")
    return int(m.group(1)) if m else None


def flush_depth(call, received=None, timeout_s=30.0, settle_s=1.0, clock=time.time,
                sleep=time.sleep):
    """Asks depth_node for the depth maps of the references it still holds (waiting for later
    keyframes), so that surfel_node and volumetric_node fuse them before the saves. The maps and
    the answer travel on separate connections, so with `received` (the count surfel_node reports
    on surfel/received) it waits, at most timeout_s, until surfel_node has handled as many depth
    maps as depth_node says it published in all; without it, settle_s. Returns the depth_flush
    entry of metrics.json; a failure is recorded, not raised: the model so far is still saved."""
    try:
        resp = call("depth/flush", 10.0)
        flushed = {"success": resp.success, "message": resp.message}
        total = flush_total(resp.message)
        if received is None or total is None:
            sleep(settle_s)  # for the flushed maps to reach the subscribers
        else:
            deadline = clock() + timeout_s
            while received() < total and clock() < deadline:
                sleep(0.05)
            flushed["published"] = total
            flushed["surfel_received"] = received()
            if flushed["surfel_received"] < total:
                log("surfel_node has received %d of the %d depth maps after %.0f s: saving "
                    "anyway" % (flushed["surfel_received"], total, timeout_s))
    except Exception as e:
        flushed = {"success": False, "message": str(e)}
    log("depth/flush: %s" % flushed)
    return flushed


def keyframe_record(acked, last_id):
    """The keyframes of the model: the ids depth_node acknowledged up to last_id (the last one
    before the flush), their count and the SHA-256 of the sorted list (one decimal id a line), so
    that two flights can be compared for the same keyframes (metrics.json's keyframes)."""
    ids = sorted(i for i in acked if last_id is not None and i <= last_id)
    text = "".join("%d\n" % i for i in ids)
    return {"count": len(ids), "first_id": ids[0] if ids else None,
            "last_id": ids[-1] if ids else None,
            "ids_sha256": hashlib.sha256(text.encode()).hexdigest()}


def file_sha256(path):
    """The SHA-256 of a file's bytes (hex), or None if it cannot be read."""
    digest = hashlib.sha256()
    try:
        with open(path, "rb") as f:
            for block in iter(lambda: f.read(1 << 20), b""):
                digest.update(block)
    except OSError:
        return None
    return digest.hexdigest()


def save_model_and_map(out, call):
    """Saves the surfel model (surfel/save_model: model_surfels.ply) and the volumetric map
    (octomap/save: octomap.bt) while the nodes still run. Returns the save_model and
    save_octomap entries of metrics.json; a failure is recorded there, not raised, so that
    whatever else was measured is still written."""
    saved = {}
    for key, service, name, timeout_s in (
            ("save_model", "surfel/save_model", "model_surfels.ply", 20.0),
            ("save_octomap", "octomap/save", "octomap.bt", 10.0)):
        try:
            resp = call(service, os.path.join(out, name), timeout_s)
            saved[key] = {"success": resp.success, "message": resp.message}
            if resp.success:
                saved[key]["sha256"] = file_sha256(os.path.join(out, name))
        except Exception as e:
            saved[key] = {"success": False, "message": str(e)}
        if key == "save_model":
            log("save_model: %s" % saved[key])
    return saved


# Surfel snapshots during the flight (--snapshot-min): what the completeness-over-time curves
# of scripts/experiment are made of. Saved by surfel/save_model while the nodes fly, evaluated
# after the flight (eval_model, the surfels themselves: no Poisson mesh per snapshot).
SNAPSHOT_DIR = "snapshots"
SNAPSHOT_INDEX = "index.csv"
SNAPSHOT_INDEX_FIELDS = ["file", "flight_time_s", "path_length_m", "save_wall_s", "success",
                         "message"]
COMPLETENESS_CSV = "completeness.csv"
COMPLETENESS_FIELDS = ["flight_time_s", "flight_time_min", "path_length_m", "surfels",
                       "model_points", "accuracy_mean_m", "completeness_5cm_pct",
                       "completeness_10cm_pct", "completeness_15cm_pct", "model"]


def clear_snapshots(snap_dir):
    """Creates snap_dir, or empties it of what an earlier mission in the same results folder
    left there (its snapshots, their evaluations, its index); other files stay."""
    os.makedirs(snap_dir, exist_ok=True)
    for name in os.listdir(snap_dir):
        if name == SNAPSHOT_INDEX or (name.startswith(("surfels_", "end")) and
                                      name.endswith((".ply", ".json"))):
            os.remove(os.path.join(snap_dir, name))


class SurfelSnapshots:
    """The tick of follow_mission that saves the surfel model (surfel/save_model through call,
    as save_model_and_map) each time the sim flight time passes a multiple of interval_min
    minutes: out/snapshots/surfels_<mark>s.ply (mark: that multiple, in sim seconds). Each save
    is a row of out/snapshots/index.csv (SNAPSHOT_INDEX_FIELDS: the sim flight time and path
    length of the sim/status that triggered it, the save's wall seconds, its outcome), written
    as it happens, so that a mission that dies still leaves what it took. One save per tick: a
    status that jumps several marks gets one snapshot."""

    def __init__(self, out, interval_min, call, clock=time.time):
        self.dir = os.path.join(out, SNAPSHOT_DIR)
        self.interval_s = 60.0 * interval_min
        self.next_s = self.interval_s
        self.call = call
        self.clock = clock
        clear_snapshots(self.dir)
        self.index = os.path.join(self.dir, SNAPSHOT_INDEX)
        with open(self.index, "w", newline="") as f:
            csv.writer(f).writerow(SNAPSHOT_INDEX_FIELDS)

    def __call__(self, sim):
        if sim is None or not sim.flight_time_s >= self.next_s:
            return
        mark = int(sim.flight_time_s // self.interval_s)
        name = "surfels_%06ds.ply" % round(mark * self.interval_s)
        t0 = self.clock()
        try:
            resp = self.call("surfel/save_model", os.path.join(self.dir, name), 20.0)
            ok, message = bool(resp.success), resp.message
        except Exception as e:
            ok, message = False, str(e)
        self.next_s = (mark + 1) * self.interval_s
        with open(self.index, "a", newline="") as f:
            csv.writer(f).writerow([name, "%.1f" % sim.flight_time_s, "%.2f" % sim.path_length_m,
                                    "%.3f" % (self.clock() - t0), int(ok), message])
        if not ok:
            log("snapshot %s failed: %s" % (name, message))


def start_snapshots(out, interval_min, call):
    """The SurfelSnapshots tick for --snapshot-min interval_min, or None when it is 0."""
    if not interval_min > 0:
        return None
    log("a surfel snapshot every %g sim min into %s/" % (
        interval_min, os.path.join(out, SNAPSHOT_DIR)))
    return SurfelSnapshots(out, interval_min, call)


def ply_vertex_count(path):
    """The vertex count in a PLY's header (None if it has none)."""
    with open(path, "rb") as f:
        head = f.read(4096)
    m = re.search(rb"^element vertex (\d+)\s*$", head, re.MULTILINE)
    return int(m.group(1)) if m else None


def eval_quietly(model, gt_dir, json_path, bin_dir):
    """eval_model MODEL GT_DIR --json json_path, its output kept out of the log; the metrics,
    or None (after logging eval_model's last words) if it failed."""
    r = subprocess.run([os.path.join(bin_dir, "eval_model"), model, gt_dir, "--json",
                        json_path], capture_output=True, text=True)
    if r.returncode != 0 or not os.path.isfile(json_path):
        last = (r.stderr.strip() or r.stdout.strip() or "exit status %d" % r.returncode)
        log("eval_model %s failed: %s" % (os.path.basename(model), last.splitlines()[-1]))
        return None
    with open(json_path) as f:
        return json.load(f)


def completeness_row(metrics, flight_time_s, path_length_m, surfels, model):
    """A row of completeness.csv (COMPLETENESS_FIELDS) from eval_model's metrics."""
    row = {"flight_time_s": "%.1f" % flight_time_s, "flight_time_min": "%.3f" % (
        flight_time_s / 60.0), "path_length_m": "%.2f" % path_length_m,
        "surfels": "" if surfels is None else surfels, "model": model}
    for key in COMPLETENESS_FIELDS[4:-1]:
        row[key] = metrics.get(key, "")
    return row


def snapshot_rows(snap_dir):
    """The rows of snap_dir's index.csv (dicts), [] if there is none."""
    index = os.path.join(snap_dir, SNAPSHOT_INDEX)
    if not os.path.isfile(index):
        return []
    with open(index, newline="") as f:
        return list(csv.DictReader(f))


def evaluate_snapshots(out, gt_dir, bin_dir, result, keep=False, clock=time.time):
    """After the flight: evaluates every snapshot of out/snapshots/ that was saved, and the
    final surfel model (out/model_surfels.ply, at the flight time and path of result's last
    sim/status), against gt_dir, each with eval_model on the surfels (its JSON beside it);
    writes out/completeness.csv (COMPLETENESS_FIELDS, one row per evaluated model, by flight
    time); deletes each evaluated snapshot PLY unless keep. Returns the "snapshots" entry of
    metrics.json: how many were taken, failed, evaluated, the save's wall seconds (mean, max),
    the evaluation's wall seconds."""
    snap_dir = os.path.join(out, SNAPSHOT_DIR)
    index = snapshot_rows(snap_dir)
    saved = [r for r in index if r["success"] == "1"]
    save_s = [float(r["save_wall_s"]) for r in index]
    rows, failed_eval, t0 = [], 0, clock()
    models = [(os.path.join(snap_dir, r["file"]), float(r["flight_time_s"]),
               float(r["path_length_m"]), True) for r in saved]
    sim_end = (result.get("end_status") or {}).get("sim") or {}
    final = os.path.join(out, "model_surfels.ply")
    if os.path.isfile(final) and sim_end:
        models.append((final, sim_end.get("flight_time_s", 0.0),
                       sim_end.get("path_length_m", 0.0), False))
    for ply, t, length, is_snapshot in models:
        if not os.path.isfile(ply):
            failed_eval += 1
            log("snapshot %s: the file is missing" % os.path.basename(ply))
            continue
        stem = os.path.splitext(os.path.basename(ply))[0] if is_snapshot else "end"
        metrics = eval_quietly(ply, gt_dir, os.path.join(snap_dir, stem + ".json"), bin_dir)
        if metrics is None:
            failed_eval += 1
            continue
        rows.append(completeness_row(metrics, t, length, ply_vertex_count(ply),
                                     os.path.relpath(ply, out)))
        if is_snapshot and not keep:
            os.remove(ply)
    rows.sort(key=lambda r: float(r["flight_time_s"]))
    with open(os.path.join(out, COMPLETENESS_CSV), "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=COMPLETENESS_FIELDS)
        w.writeheader()
        w.writerows(rows)
    entry = {"interval_min": result.get("snapshot_min"), "taken": len(saved),
             "failed_saves": len(index) - len(saved), "evaluated": len(rows),
             "failed_evaluations": failed_eval,
             "save_wall_s_mean": round(sum(save_s) / len(save_s), 3) if save_s else None,
             "save_wall_s_max": round(max(save_s), 3) if save_s else None,
             "eval_wall_s": round(clock() - t0, 1), "csv": COMPLETENESS_CSV, "kept": keep}
    log("snapshots: %s" % entry)
    return entry


SCREENSHOT = os.path.join(ROOT, "scripts", "screenshot")


def take_screenshots(out, path, program=None, limit_s=480.0):
    """screenshots/*.png in out: scripts/screenshot (real rviz under Xvfb) on the mission's
    master while the nodes still run, the flown path (trajectory.csv, written for it) drawn.
    Returns the "screenshots" entry of metrics.json; a failure ("screenshots missing: ...") is
    logged and recorded, not raised. Past limit_s its process group (rviz, Xvfb) is killed."""
    folder = os.path.join(out, "screenshots")
    csv = os.path.join(out, "trajectory.csv")
    try:
        write_trajectory_csv(path, csv)
        with subprocess.Popen([program or SCREENSHOT, "--out", folder, "--path", csv],
                              stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                              start_new_session=True) as proc:
            try:
                text = proc.communicate(timeout=limit_s)[0]
            except subprocess.TimeoutExpired:
                os.killpg(proc.pid, signal.SIGKILL)
                text = proc.communicate()[0] + "\nstill running after %.0f s: killed" % limit_s
            except BaseException:  # a second Ctrl-C aborts: rviz and Xvfb with it
                os.killpg(proc.pid, signal.SIGKILL)
                raise
        lines = [l for l in text.splitlines() if l.strip()]
        for line in lines[:-1]:
            log(line)
        entry = {"success": proc.returncode == 0,
                 "message": lines[-1].replace("screenshot: ", "", 1) if lines else
                 "scripts/screenshot exited %d, saying nothing" % proc.returncode}
    except Exception as e:
        entry = {"success": False, "message": str(e)}
    entry["files"] = sorted(f for f in os.listdir(folder) if f.endswith(".png")) \
        if os.path.isdir(folder) else []
    log(("screenshots: " if entry["success"] else "screenshots missing: ") + entry["message"])
    return entry


def supervise(launch, wall0, timeout_min, out, result, progress_s=30.0, snapshot_min=0.0,
              screenshots=True):
    """Follows the mission until its end, then reads the nodes' CPU time and saves the model
    and the map, takes the screenshots; adds save_model, save_octomap, end_status and
    screenshots to result. With snapshot_min > 0 the surfel model is also saved every
    snapshot_min sim minutes of the flight (out/snapshots/, SurfelSnapshots). Returns (end
    reason, CPU seconds by node, flown path). An error is the end reason "supervisor error:
    ..."."""
    end_reason = "timeout"
    cpu = {}
    watcher = None
    try:
        import rospy
        from active_mvs.msg import MissionStatus
        wait_for_master(launch)
        rospy.init_node("mission_supervisor", anonymous=True, disable_signals=True)
        watcher = Watcher()
        latch = SignalLatch()
        latch.install()
        snapshots = start_snapshots(out, snapshot_min, ros_save_service())
        end_reason = follow_mission(watcher, launch, latch, wall0, wall0 + 60.0 * timeout_min,
                                    (MissionStatus.STATE_DONE, MissionStatus.STATE_FAILED),
                                    progress_s=progress_s, tick=snapshots)
        log("end: " + end_reason)
        if end_reason.startswith("planner "):
            # mission.launch holds the world 2 sim s after the planner's end; the pipeline
            # answers its last keyframes within seconds.
            if wait_for_idle_hold(watcher, HOLD_WAIT_S):
                log("the simulator holds and the pipeline is quiet: saving")
            else:
                log("the simulator did not hold with the pipeline quiet within %.0f s: "
                    "saving now (the model may differ from another run's)" % HOLD_WAIT_S)
        cpu = node_cpu_seconds(launch.pid)
        # Peak memory of each node over the flight (issue 15's figure; the save adds little).
        result["node_peak_rss_mb"] = node_peak_rss_mb(launch.pid)
        trigger = ros_trigger_service()

        def flush_call(service, timeout_s):
            # The model holds the keyframes depth_node had taken when it flushed, where a
            # replay of the recorded flight stops (the recorder goes on until the launch shuts
            # down). The latest depth/ack before the call: taken after the answer, it counted
            # acks of keyframes that depth_node took after the flush (the simulator still
            # runs), which reach this process before the answer does.
            with watcher.lock:
                result["flush_after_keyframe_id"] = watcher.last_ack
                result["keyframes"] = keyframe_record(watcher.acked, watcher.last_ack)
            return trigger(service, timeout_s)
        restarts = node_restarts(os.path.join(out, "roslaunch.log"))
        if restarts:
            result["node_restarts"] = restarts
            log("nodes respawned during the flight: %s" % ", ".join(
                "%s %d time%s" % (n, c, "" if c == 1 else "s") for n, c in sorted(restarts.items())))
        # A respawned depth_node or surfel_node counts its depth maps from 0 again (and the
        # maps between surfel_node's last checkpoint and its death are lost): the counts
        # cannot meet, so only a short wait for the flushed maps.
        respawned = "depth_node" in restarts or "surfel_node" in restarts
        result["depth_flush"] = flush_depth(flush_call, watcher.received,
                                            timeout_s=3.0 if respawned else 30.0)
        result.update(save_model_and_map(out, ros_save_service()))
        with watcher.lock:
            result["end_status"] = {"planner": status_dict(watcher.planner),
                                    "sim": status_dict(watcher.sim),
                                    "monitor": status_dict(watcher.monitor)}
            path = list(watcher.path)
        result["screenshots"] = (take_screenshots(out, path) if screenshots else
                                 {"success": False, "message": "not taken (--screenshots false)"})
    except Exception as e:
        end_reason = "supervisor error: %s" % e
        log(end_reason)
        path = watcher.path if watcher else []
    return end_reason, cpu, path


def finish_result(result, end_reason, wall_time_s, cpu):
    """Adds the end reason, the wall time, the nodes' CPU time and the flight figures of the
    simulator's last status to result."""
    result["end"] = end_reason
    result["wall_time_s"] = round(wall_time_s, 1)
    result["node_cpu_s"] = cpu
    sim_end = (result.get("end_status") or {}).get("sim") or {}
    result["flight_time_min"] = round(sim_end.get("flight_time_s", 0.0) / 60.0, 2)
    result["path_length_m"] = sim_end.get("path_length_m", 0.0)
    result["collided"] = end_reason.startswith("collision")


def mesh_model(surfel_ply, mesh_ply, bin_dir):
    """Screened Poisson (poisson_mesh) of the surfels; returns the model to evaluate: the mesh,
    or the surfel model itself if poisson_mesh failed."""
    r = subprocess.run([os.path.join(bin_dir, "poisson_mesh"), surfel_ply, mesh_ply],
                       capture_output=True, text=True)
    # PCL's Poisson code prints a line for every non-manifold edge it mends: keep ours.
    log("\n".join(l for l in (r.stdout + r.stderr).splitlines()
                  if not l.startswith("Vertex pair")))
    return mesh_ply if r.returncode == 0 else surfel_ply


def evaluate_model(model, gt_dir, out, bin_dir):
    """eval_model against the ground truth; returns its metrics (metrics_model.json) with
    "evaluated": the model's file name, or None if it failed."""
    # eval_model's progress lines (stderr, every 30 s) go to the log as they come; its
    # last stdout line is the metrics.
    with subprocess.Popen([os.path.join(bin_dir, "eval_model"), model, gt_dir, "--json",
                           os.path.join(out, "metrics_model.json"), "--progress", "30"],
                          stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True) as ev:
        for line in ev.stderr:
            if line.strip():
                log(line.rstrip())
        ev_out = ev.stdout.read().strip()
        ev.wait()
    log(ev_out.splitlines()[-1] if ev_out else "eval_model: no output")
    if ev.returncode != 0:
        return None
    with open(os.path.join(out, "metrics_model.json")) as f:
        metrics = json.load(f)
    metrics["evaluated"] = os.path.basename(model)
    return metrics


def mesh_and_evaluate(out, gt_dir, bin_dir):
    """Meshes and evaluates out/model_surfels.ply; the "model" entry of metrics.json, or None
    if there is no model or its evaluation failed."""
    surfel_ply = os.path.join(out, "model_surfels.ply")
    if not os.path.isfile(surfel_ply):
        log("no model was saved: nothing to evaluate")
        return None
    model = mesh_model(surfel_ply, os.path.join(out, "model_mesh.ply"), bin_dir)
    return evaluate_model(model, gt_dir, out, bin_dir)


def read_bag(bag):
    """(duration in the bag's time (s), its compression, {topic: message count}) through the
    rosbag Python API."""
    import rosbag
    with rosbag.Bag(bag) as b:
        topics = b.get_type_and_topic_info().topics
        counts = {name: t.message_count for name, t in sorted(topics.items())}
        duration_s = b.get_end_time() - b.get_start_time() if counts else 0.0
        return duration_s, b.get_compression_info().compression, counts


def bag_summary(out, flight_time_min, read=None):
    """The "record" entry of metrics.json for out/flight.bag: size, compression, duration,
    MB per flight minute (flight_time_min from sim/status) and the message count of every
    topic; or success false and why (no bag, a bag that rosbag record did not close, a bag
    that cannot be read)."""
    bag = os.path.join(out, BAG_NAME)
    if not os.path.isfile(bag):
        if os.path.isfile(bag + ".active"):
            why = ("%s.active was not closed (rosbag record stopped before it wrote the index; "
                   "`rosbag reindex` repairs it)" % BAG_NAME)
        else:
            why = "no %s was written (see roslaunch.log: flight_recorder)" % BAG_NAME
        return {"success": False, "message": why}
    size_mb = os.path.getsize(bag) / 1e6
    try:
        duration_s, compression, counts = (read or read_bag)(bag)
    except Exception as e:
        return {"success": False, "file": BAG_NAME, "size_mb": round(size_mb, 2),
                "message": "cannot read %s: %s" % (BAG_NAME, e)}
    return {"success": True, "file": BAG_NAME, "size_mb": round(size_mb, 2),
            "compression": compression, "duration_s": round(duration_s, 1),
            "mb_per_flight_min": round(size_mb / flight_time_min, 2) if flight_time_min > 0
            else None,
            "messages": counts}


def plot_results(out, path, info, gt_dir, title=""):
    """trajectory.csv, trajectory.png and model_view.png; a failure is logged, not raised.
    info: the scene's boxes (scene_info), gt_dir: its exported ground truth."""
    try:
        write_trajectory_csv(path, os.path.join(out, "trajectory.csv"))
    except Exception as e:
        log("trajectory.csv: %s" % e)
    try:
        try:
            target = target_triangles(gt_dir)
        except Exception as e:
            log("trajectory plot: the target's footprint is its box (%s)" % e)
            target = None
        plot_trajectory(path, info["bounding_box"], os.path.join(out, "trajectory.png"),
                        target=target, target_box=info["target_box"], title=title)
    except Exception as e:
        log("trajectory plot: %s" % e)
    surfel_ply = os.path.join(out, "model_surfels.ply")
    try:
        if os.path.isfile(surfel_ply):
            plot_model(surfel_ply, os.path.join(out, "model_view.png"))
    except Exception as e:
        log("model view: %s" % e)


def write_metrics(out, result):
    with open(os.path.join(out, "metrics.json"), "w") as f:
        json.dump(result, f, indent=2)


def summary_line(args, result):
    """The last line of the mission: how it ended and the main figures."""
    m = result.get("model", {})
    return ("%s/%s: %s; flight %.2f min, path %.1f m, wall %.0f s; accuracy %s m, completeness "
            "5/10/15 cm %s / %s / %s %%" % (
                args.scene_name, args.planner, result["end"], result["flight_time_min"],
                result["path_length_m"], result["wall_time_s"], m.get("accuracy_mean_m", "-"),
                m.get("completeness_5cm_pct", "-"), m.get("completeness_10cm_pct", "-"),
                m.get("completeness_15cm_pct", "-")))


def exit_code(result):
    """0 only if the planner finished and the model was evaluated, else 1."""
    ok = result["end"] == "planner done" and "model" in result
    return 0 if ok else 1


def main(argv=None):
    args = parse_args(argv)
    scene_file = check_args(args, ROOT)
    if scene_file is None:
        return 2
    try:
        info = scene_info(scene_file, BIN)
    except ValueError as e:
        log("the scene does not load: %s. Nothing was run." % e)
        return 2
    stamp = datetime.datetime.utcnow().strftime("%Y%m%d-%H%M%S")
    out = make_results_dir(args, ROOT, stamp)
    log("results in %s" % out)
    gt_dir = export_ground_truth(args.scene_name, scene_file,
                                 ground_truth_dir(args, scene_file, ROOT), BIN)
    result = mission_header(args, stamp)
    wall0 = time.time()
    launch, launch_log = start_launch(args, out, info["bounding_box"])
    try:
        end_reason, cpu, path = supervise(launch, wall0, args.timeout_min, out, result,
                                          progress_s=args.progress_s,
                                          snapshot_min=args.snapshot_min,
                                          screenshots=args.screenshots == "true")
    finally:
        stop_launch(launch)
        launch_log.close()
        # The checkpoints served the flight; the saved model and map are the results.
        shutil.rmtree(os.path.join(out, CHECKPOINTS), ignore_errors=True)
    finish_result(result, end_reason, time.time() - wall0, cpu)
    if args.record:
        result["record"] = bag_summary(out, result["flight_time_min"])
        log("record: %s" % {k: v for k, v in result["record"].items() if k != "messages"})
    model = mesh_and_evaluate(out, gt_dir, BIN)
    if model is not None:
        result["model"] = model
    if args.snapshot_min > 0:
        result["snapshots"] = evaluate_snapshots(out, gt_dir, BIN, result,
                                                 keep=args.keep_snapshots)
    plot_results(out, path, info, gt_dir, title="%s / %s" % (args.scene_name, args.planner))
    write_metrics(out, result)
    log(summary_line(args, result))
    return exit_code(result)


if __name__ == "__main__":
    sys.exit(main())
