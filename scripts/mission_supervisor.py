"""The mission supervisor behind scripts/mission (run it through that script, which sets up
the ROS environment). Launches mission.launch on a private ROS master, follows
planner/status and sim/status, records the flown path, then saves the surfel model,
meshes it, evaluates it and writes the results directory:

  metrics.json          flight time, path length, wall time, accuracy, completeness,
                        per-node CPU time, the end state of every node
  model_surfels.ply     the surfel model (surfel/save_model)
  model_mesh.ply        its screened Poisson mesh (poisson_mesh)
  octomap.bt            the volumetric map (octomap/save: octomap's .bt format, for octovis)
  trajectory.png        the flown path over the exploration box, top view and side view
  model_view.png        the surfels from above the south-east corner (grey = their colour)
  roslaunch.log         everything the nodes printed
"""
import argparse
import datetime
import json
import os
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


def read_bbox(scene_file):
    """The bounding_box of a scene YAML (min and max lists)."""
    import yaml
    with open(scene_file) as f:
        scene = yaml.safe_load(f)
    box = scene["bounding_box"]
    return [float(v) for v in box["min"]], [float(v) for v in box["max"]]


def node_cpu_seconds(launch_pid):
    """CPU seconds (user + system) of every node process under roslaunch, by node name."""
    ticks = os.sysconf("SC_CLK_TCK")
    out = {}
    try:
        children = subprocess.run(["pgrep", "-P", str(launch_pid)], capture_output=True,
                                  text=True).stdout.split()
    except OSError:
        return out
    for pid in children:
        try:
            with open("/proc/%s/cmdline" % pid, "rb") as f:
                args = f.read().decode(errors="replace").split("\0")
            with open("/proc/%s/stat" % pid) as f:
                fields = f.read().rsplit(")", 1)[1].split()
        except OSError:
            continue
        name = next((a.split(":=", 1)[1] for a in args if a.startswith("__name:=")),
                    os.path.basename(args[0]))
        out[name] = round((int(fields[11]) + int(fields[12])) / ticks, 1)
    return out


def plot_trajectory(path_xyz, bbox, png):
    """Top (x-y) and side (x-z) views of the flown path inside the exploration box."""
    import cv2
    import numpy as np
    lo, hi = bbox
    scale = 12.0  # px per m
    margin = 30
    w = int((hi[0] - lo[0]) * scale) + 2 * margin
    h_top = int((hi[1] - lo[1]) * scale) + 2 * margin
    h_side = int((hi[2] - lo[2]) * scale) + 2 * margin
    img = np.full((h_top + h_side, w, 3), 255, np.uint8)

    def top(p):
        return (int(margin + (p[0] - lo[0]) * scale), int(margin + (hi[1] - p[1]) * scale))

    def side(p):
        return (int(margin + (p[0] - lo[0]) * scale),
                int(h_top + margin + (hi[2] - p[2]) * scale))

    cv2.rectangle(img, top(lo), top(hi), (160, 160, 160), 1)
    cv2.rectangle(img, side(lo), side(hi), (160, 160, 160), 1)
    cv2.putText(img, "top (x-y)", (margin, margin - 10), cv2.FONT_HERSHEY_SIMPLEX, 0.5,
                (0, 0, 0), 1)
    cv2.putText(img, "side (x-z)", (margin, h_top + margin - 10), cv2.FONT_HERSHEY_SIMPLEX,
                0.5, (0, 0, 0), 1)
    n = len(path_xyz)
    for i in range(1, n):
        f = i / n
        c = (int(255 * (1 - f)), 60, int(255 * f))  # BGR: blue at the start, red at the end
        cv2.line(img, top(path_xyz[i - 1]), top(path_xyz[i]), c, 2)
        cv2.line(img, side(path_xyz[i - 1]), side(path_xyz[i]), c, 2)
    if n:
        cv2.circle(img, top(path_xyz[0]), 5, (0, 160, 0), -1)
    cv2.imwrite(png, img)


def read_ply_vertices(path):
    """The vertex table of a binary little-endian PLY (what common::writePly writes)."""
    import numpy as np
    data = open(path, "rb").read()
    end = data.index(b"end_header\n") + len(b"end_header\n")
    header = data[:end].decode(errors="replace").splitlines()
    types = {"float": "<f4", "double": "<f8", "uchar": "u1", "int": "<i4", "uint": "<u4"}
    count, fields, in_vertex = 0, [], False
    for line in header:
        words = line.split()
        if words[:2] == ["element", "vertex"]:
            count, in_vertex = int(words[2]), True
        elif words[:1] == ["element"]:
            in_vertex = False
        elif in_vertex and words[:1] == ["property"] and words[1] != "list":
            fields.append((words[2], types[words[1]]))
    dtype = np.dtype(fields)
    return np.frombuffer(data[end:end + count * dtype.itemsize], dtype=dtype)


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
    """Keeps the latest status messages and the flown path (ground truth)."""

    def __init__(self):
        import rospy
        from active_mvs.msg import MissionStatus
        from nav_msgs.msg import Odometry
        self.lock = threading.Lock()
        self.planner = None
        self.sim = None
        self.monitor = None
        self.path = []
        rospy.Subscriber("planner/status", MissionStatus, self._set("planner"))
        rospy.Subscriber("sim/status", MissionStatus, self._set("sim"))
        rospy.Subscriber("monitor/status", MissionStatus, self._set("monitor"))
        rospy.Subscriber("ground_truth/odometry", Odometry, self._odom, queue_size=50)

    def _set(self, name):
        def cb(msg):
            with self.lock:
                setattr(self, name, msg)
        return cb

    def _odom(self, msg):
        p = msg.pose.pose.position
        with self.lock:
            if not self.path or sum((a - b) ** 2 for a, b in zip(self.path[-1], (p.x, p.y, p.z))) > 0.04:
                self.path.append((p.x, p.y, p.z))


def status_dict(msg):
    if msg is None:
        return None
    return {"state": msg.state, "flight_time_s": round(msg.flight_time_s, 2),
            "path_length_m": round(msg.path_length_m, 2), "keyframes": msg.keyframes,
            "surfels": msg.surfels, "explored_fraction": round(msg.explored_fraction, 4),
            "message": msg.message}


# The planners planner_node runs (its PlannerMode names).
PLANNERS = ["circular", "ours"]


def main():
    ap = argparse.ArgumentParser(prog="scripts/mission")
    ap.add_argument("--scene", default="church")
    ap.add_argument("--planner", default="circular")
    ap.add_argument("--timeout-min", type=float, default=180.0, help="wall-clock limit")
    ap.add_argument("--results", default="", help="results directory (default: results/<scene>-<planner>-<time>)")
    ap.add_argument("--quick", action="store_true",
                    help="376x240 images and a keyframe every 5 frames (a fast smoke mission)")
    ap.add_argument("--headless", default="true", choices=["true", "false"])
    ap.add_argument("--depth", default="remode", choices=["remode", "ground_truth"],
                    help="depth maps: REMODE (online MVS) or the simulator's true depth")
    ap.add_argument("--seed", type=int, default=1, help="the planner's seed")
    args = ap.parse_args()

    scene_file = os.path.join(ROOT, "scenes", args.scene + ".yaml")
    if not os.path.isfile(scene_file):
        log("no scene %s (scenes/*.yaml: %s)" % (scene_file, ", ".join(
            sorted(f[:-5] for f in os.listdir(os.path.join(ROOT, "scenes")) if f.endswith(".yaml")))))
        return 2
    if args.planner not in PLANNERS:
        log("planner '%s' does not exist; planners: %s (nbv and subcov are not written yet). "
            "Nothing was run." % (args.planner, ", ".join(PLANNERS)))
        return 2
    stamp = datetime.datetime.utcnow().strftime("%Y%m%d-%H%M%S")
    out = os.path.abspath(args.results or os.path.join(ROOT, "results", "%s-%s-%s" % (
        args.scene, args.planner + ("-gtdepth" if args.depth == "ground_truth" else ""), stamp)))
    os.makedirs(out, exist_ok=True)
    latest = os.path.join(ROOT, "results", "latest")
    if not args.results:
        try:
            if os.path.islink(latest):
                os.unlink(latest)
            os.symlink(out, latest)
        except OSError:
            pass
    log("results in %s" % out)

    # Ground truth of the scene (once per scene).
    gt_dir = os.path.join(ROOT, "results", "gt", args.scene)
    if not os.path.isfile(os.path.join(gt_dir, "target_points.ply")):
        log("exporting the ground truth of %s" % args.scene)
        subprocess.run([os.path.join(BIN, "scene_tool"), "export-gt", scene_file, gt_dir, "0.05"],
                       check=True)

    port = free_port()
    env = dict(os.environ, ROS_MASTER_URI="http://127.0.0.1:%d" % port)
    os.environ["ROS_MASTER_URI"] = env["ROS_MASTER_URI"]
    launch_args = ["scene:=" + args.scene, "planner:=" + args.planner, "headless:=" + args.headless,
                   "depth:=" + args.depth, "seed:=%d" % args.seed]
    if args.quick:
        launch_args += ["image_width_px:=376", "image_height_px:=240", "keyframe_interval:=5"]
    launch_log = open(os.path.join(out, "roslaunch.log"), "w")
    wall0 = time.time()
    launch = subprocess.Popen(["roslaunch", "-p", str(port), "active_mvs", "mission.launch"] +
                              launch_args, stdout=launch_log, stderr=subprocess.STDOUT, env=env,
                              preexec_fn=os.setsid)
    log("roslaunch mission.launch %s (master on port %d, pid %d)" % (" ".join(launch_args), port,
                                                                     launch.pid))
    result = {"scene": args.scene, "planner": args.planner, "quick": args.quick,
              "depth": args.depth, "seed": args.seed,
              "started_utc": stamp}
    end_reason = "timeout"
    cpu = {}
    watcher = None
    try:
        import rospy
        from active_mvs.msg import MissionStatus
        deadline = time.time() + 60.0
        while True:
            try:
                import rosgraph
                if rosgraph.Master("/mission").is_online():
                    break
            except Exception:
                pass
            if time.time() > deadline or launch.poll() is not None:
                raise RuntimeError("the ROS master did not come up (see roslaunch.log)")
            time.sleep(0.5)
        rospy.init_node("mission_supervisor", anonymous=True, disable_signals=True)
        watcher = Watcher()
        last_print = 0.0
        limit = wall0 + 60.0 * args.timeout_min
        # SIGINT (Ctrl-C) or SIGTERM ends the flight but not the mission: the model, the map
        # and the metrics so far are still saved and evaluated, with the cause. A second
        # signal aborts at once.
        stop = {"signal": None}

        def on_signal(signum, _frame):
            if stop["signal"] is not None:
                raise KeyboardInterrupt
            stop["signal"] = signal.Signals(signum).name
            log("%s: ending the flight, saving what was built (again to abort)" % stop["signal"])

        signal.signal(signal.SIGINT, on_signal)
        signal.signal(signal.SIGTERM, on_signal)
        while time.time() < limit:
            if stop["signal"] is not None:
                end_reason = "interrupted by %s" % stop["signal"]
                break
            if launch.poll() is not None:
                end_reason = "roslaunch exited (%d): a required node died, see roslaunch.log" % launch.returncode
                break
            with watcher.lock:
                planner, sim = watcher.planner, watcher.sim
            if sim is not None and sim.state == "failed":
                end_reason = "collision: " + sim.message
                break
            if planner is not None and planner.state in (MissionStatus.STATE_DONE,
                                                         MissionStatus.STATE_FAILED):
                end_reason = "planner " + planner.state
                break
            if time.time() - last_print > 30.0:
                last_print = time.time()
                mon = watcher.monitor
                log("%4.0f s wall: sim %s t=%.0f s, planner %s (%s)%s" % (
                    time.time() - wall0, sim.state if sim else "-", sim.flight_time_s if sim else 0,
                    planner.state if planner else "-", planner.message if planner else "",
                    (", monitor: " + mon.message) if mon else ""))
            time.sleep(1.0)
        log("end: " + end_reason)
        cpu = node_cpu_seconds(launch.pid)
        # The references depth_node still holds (waiting for later keyframes) become depth
        # maps first; surfel_node and volumetric_node fuse them before the save calls below,
        # which they answer after the messages already queued.
        from std_srvs.srv import Trigger
        try:
            rospy.wait_for_service("depth/flush", timeout=10.0)
            resp = rospy.ServiceProxy("depth/flush", Trigger)()
            result["depth_flush"] = {"success": resp.success, "message": resp.message}
            time.sleep(1.0)  # for the flushed maps to reach the subscribers
        except Exception as e:  # keep going: the model so far is still saved
            result["depth_flush"] = {"success": False, "message": str(e)}
        log("depth/flush: %s" % result["depth_flush"])
        # Save the model while the nodes still run.
        from active_mvs.srv import SaveModel
        surfel_ply = os.path.join(out, "model_surfels.ply")
        try:
            rospy.wait_for_service("surfel/save_model", timeout=20.0)
            resp = rospy.ServiceProxy("surfel/save_model", SaveModel)(surfel_ply)
            result["save_model"] = {"success": resp.success, "message": resp.message}
        except Exception as e:  # keep going: whatever else was measured is still written
            result["save_model"] = {"success": False, "message": str(e)}
        log("save_model: %s" % result["save_model"])
        try:
            rospy.wait_for_service("octomap/save", timeout=10.0)
            resp = rospy.ServiceProxy("octomap/save", SaveModel)(os.path.join(out, "octomap.bt"))
            result["save_octomap"] = {"success": resp.success, "message": resp.message}
        except Exception as e:
            result["save_octomap"] = {"success": False, "message": str(e)}
        with watcher.lock:
            result["end_status"] = {"planner": status_dict(watcher.planner),
                                    "sim": status_dict(watcher.sim),
                                    "monitor": status_dict(watcher.monitor)}
            path = list(watcher.path)
    except Exception as e:
        end_reason = "supervisor error: %s" % e
        log(end_reason)
        path = watcher.path if watcher else []
    finally:
        if launch.poll() is None:
            os.killpg(launch.pid, signal.SIGINT)
            try:
                launch.wait(timeout=30)
            except subprocess.TimeoutExpired:
                os.killpg(launch.pid, signal.SIGKILL)
        launch_log.close()
    result["end"] = end_reason
    result["wall_time_s"] = round(time.time() - wall0, 1)
    result["node_cpu_s"] = cpu
    sim_end = (result.get("end_status") or {}).get("sim") or {}
    result["flight_time_min"] = round(sim_end.get("flight_time_s", 0.0) / 60.0, 2)
    result["path_length_m"] = sim_end.get("path_length_m", 0.0)
    result["collided"] = end_reason.startswith("collision")

    # Mesh and evaluate the model.
    surfel_ply = os.path.join(out, "model_surfels.ply")
    mesh_ply = os.path.join(out, "model_mesh.ply")
    if os.path.isfile(surfel_ply):
        r = subprocess.run([os.path.join(BIN, "poisson_mesh"), surfel_ply, mesh_ply],
                           capture_output=True, text=True)
        # PCL's Poisson code prints a line for every non-manifold edge it mends: keep ours.
        log("\n".join(l for l in (r.stdout + r.stderr).splitlines()
                      if not l.startswith("Vertex pair")))
        model = mesh_ply if r.returncode == 0 else surfel_ply
        # eval_model's progress lines (stderr, every 30 s) go to the log as they come; its
        # last stdout line is the metrics.
        ev = subprocess.Popen([os.path.join(BIN, "eval_model"), model, gt_dir, "--json",
                               os.path.join(out, "metrics_model.json"), "--progress", "30"],
                              stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        for line in ev.stderr:
            if line.strip():
                log(line.rstrip())
        ev_out = ev.stdout.read().strip()
        ev.wait()
        log(ev_out.splitlines()[-1] if ev_out else "eval_model: no output")
        if ev.returncode == 0:
            with open(os.path.join(out, "metrics_model.json")) as f:
                result["model"] = json.load(f)
            result["model"]["evaluated"] = os.path.basename(model)
    else:
        log("no model was saved: nothing to evaluate")
    try:
        plot_trajectory(path, read_bbox(scene_file), os.path.join(out, "trajectory.png"))
    except Exception as e:
        log("trajectory plot: %s" % e)
    try:
        if os.path.isfile(surfel_ply):
            plot_model(surfel_ply, os.path.join(out, "model_view.png"))
    except Exception as e:
        log("model view: %s" % e)
    with open(os.path.join(out, "metrics.json"), "w") as f:
        json.dump(result, f, indent=2)
    m = result.get("model", {})
    log("%s/%s: %s; flight %.2f min, path %.1f m, wall %.0f s; accuracy %s m, completeness "
        "5/10/15 cm %s / %s / %s %%" % (
            args.scene, args.planner, end_reason, result["flight_time_min"], result["path_length_m"],
            result["wall_time_s"], m.get("accuracy_mean_m", "-"), m.get("completeness_5cm_pct", "-"),
            m.get("completeness_10cm_pct", "-"), m.get("completeness_15cm_pct", "-")))
    ok = result["end"] == "planner done" and "model" in result
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
