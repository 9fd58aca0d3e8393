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

main() is a short driver of one function per step; only those that talk to ROS import rospy
and the messages, so that test/unit/test_mission_supervisor.py tests the rest without ROS.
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
    with open(path, "rb") as f:
        data = f.read()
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


def parse_args(argv=None):
    """The command line of scripts/mission (argv without the program name; None: sys.argv)."""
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
    return ap.parse_args(argv)


def check_args(args, root):
    """The scene file of args.scene, or None (after saying why) if the scene or the planner
    does not exist: then nothing may be run."""
    scene_file = os.path.join(root, "scenes", args.scene + ".yaml")
    if not os.path.isfile(scene_file):
        log("no scene %s (scenes/*.yaml: %s)" % (scene_file, ", ".join(
            sorted(f[:-5] for f in os.listdir(os.path.join(root, "scenes")) if f.endswith(".yaml")))))
        return None
    if args.planner not in PLANNERS:
        log("planner '%s' does not exist; planners: %s (nbv and subcov are not written yet). "
            "Nothing was run." % (args.planner, ", ".join(PLANNERS)))
        return None
    return scene_file


def make_results_dir(args, root, stamp):
    """Creates the results directory (--results, or results/<scene>-<planner>-<stamp> with
    results/latest pointing there) and returns its absolute path."""
    out = os.path.abspath(args.results or os.path.join(root, "results", "%s-%s-%s" % (
        args.scene, args.planner + ("-gtdepth" if args.depth == "ground_truth" else ""), stamp)))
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


def export_ground_truth(scene, scene_file, root, bin_dir):
    """results/gt/<scene>/ (scene_tool export-gt, once per scene); returns that directory."""
    gt_dir = os.path.join(root, "results", "gt", scene)
    if not os.path.isfile(os.path.join(gt_dir, "target_points.ply")):
        log("exporting the ground truth of %s" % scene)
        subprocess.run([os.path.join(bin_dir, "scene_tool"), "export-gt", scene_file, gt_dir,
                        "0.05"], check=True)
    return gt_dir


def launch_arguments(args):
    """The name:=value arguments of mission.launch."""
    launch_args = ["scene:=" + args.scene, "planner:=" + args.planner, "headless:=" + args.headless,
                   "depth:=" + args.depth, "seed:=%d" % args.seed]
    if args.quick:
        launch_args += ["image_width_px:=376", "image_height_px:=240", "keyframe_interval:=5"]
    return launch_args


def start_launch(args, out):
    """Starts roslaunch mission.launch on a private master (a free port; ROS_MASTER_URI of
    this process too), its output in roslaunch.log. Returns (process, open log file)."""
    port = free_port()
    env = dict(os.environ, ROS_MASTER_URI="http://127.0.0.1:%d" % port)
    os.environ["ROS_MASTER_URI"] = env["ROS_MASTER_URI"]
    launch_args = launch_arguments(args)
    launch_log = open(os.path.join(out, "roslaunch.log"), "w")
    launch = subprocess.Popen(["roslaunch", "-p", str(port), "active_mvs", "mission.launch"] +
                              launch_args, stdout=launch_log, stderr=subprocess.STDOUT, env=env,
                              preexec_fn=os.setsid)
    log("roslaunch mission.launch %s (master on port %d, pid %d)" % (" ".join(launch_args), port,
                                                                     launch.pid))
    return launch, launch_log


def stop_launch(launch):
    """SIGINT to the launch's process group if it still runs, SIGKILL after 30 s."""
    if launch.poll() is None:
        os.killpg(launch.pid, signal.SIGINT)
        try:
            launch.wait(timeout=30)
        except subprocess.TimeoutExpired:
            os.killpg(launch.pid, signal.SIGKILL)


def mission_header(args, stamp):
    """The first entries of metrics.json: what was flown."""
    return {"scene": args.scene, "planner": args.planner, "quick": args.quick,
            "depth": args.depth, "seed": args.seed,
            "started_utc": stamp}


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


def progress_line(wall_s, planner, sim, monitor):
    """The line logged every 30 s while the mission flies."""
    return "%4.0f s wall: sim %s t=%.0f s, planner %s (%s)%s" % (
        wall_s, sim.state if sim else "-", sim.flight_time_s if sim else 0,
        planner.state if planner else "-", planner.message if planner else "",
        (", monitor: " + monitor.message) if monitor else "")


def follow_mission(watcher, launch, latch, wall0, limit, planner_end_states, clock=time.time,
                   sleep=time.sleep):
    """Checks the end condition every second, logs progress every 30 s; returns the end reason."""
    last_print = 0.0
    while True:
        with watcher.lock:
            planner, sim, monitor = watcher.planner, watcher.sim, watcher.monitor
        reason = end_condition(planner, sim, launch.poll(), latch.signal, clock(), limit,
                               planner_end_states)
        if reason is not None:
            return reason
        if clock() - last_print > 30.0:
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


def flush_depth(call, settle_s=1.0):
    """Asks depth_node for the depth maps of the references it still holds (waiting for later
    keyframes), so that surfel_node and volumetric_node fuse them before the saves, which they
    answer after the messages already queued. Returns the depth_flush entry of metrics.json; a
    failure is recorded, not raised: the model so far is still saved."""
    try:
        resp = call("depth/flush", 10.0)
        flushed = {"success": resp.success, "message": resp.message}
        time.sleep(settle_s)  # for the flushed maps to reach the subscribers
    except Exception as e:
        flushed = {"success": False, "message": str(e)}
    log("depth/flush: %s" % flushed)
    return flushed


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
        except Exception as e:
            saved[key] = {"success": False, "message": str(e)}
        if key == "save_model":
            log("save_model: %s" % saved[key])
    return saved


def supervise(launch, wall0, timeout_min, out, result):
    """Follows the mission until its end, then reads the nodes' CPU time and saves the model
    and the map; adds save_model, save_octomap and end_status to result. Returns (end reason,
    CPU seconds by node, flown path). An error is the end reason "supervisor error: ..."."""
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
        end_reason = follow_mission(watcher, launch, latch, wall0, wall0 + 60.0 * timeout_min,
                                    (MissionStatus.STATE_DONE, MissionStatus.STATE_FAILED))
        log("end: " + end_reason)
        cpu = node_cpu_seconds(launch.pid)
        result["depth_flush"] = flush_depth(ros_trigger_service())
        result.update(save_model_and_map(out, ros_save_service()))
        with watcher.lock:
            result["end_status"] = {"planner": status_dict(watcher.planner),
                                    "sim": status_dict(watcher.sim),
                                    "monitor": status_dict(watcher.monitor)}
            path = list(watcher.path)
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


def plot_results(out, path, scene_file):
    """trajectory.png and model_view.png; a failure is logged, not raised."""
    try:
        plot_trajectory(path, read_bbox(scene_file), os.path.join(out, "trajectory.png"))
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
                args.scene, args.planner, result["end"], result["flight_time_min"],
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
    stamp = datetime.datetime.utcnow().strftime("%Y%m%d-%H%M%S")
    out = make_results_dir(args, ROOT, stamp)
    log("results in %s" % out)
    gt_dir = export_ground_truth(args.scene, scene_file, ROOT, BIN)
    result = mission_header(args, stamp)
    wall0 = time.time()
    launch, launch_log = start_launch(args, out)
    try:
        end_reason, cpu, path = supervise(launch, wall0, args.timeout_min, out, result)
    finally:
        stop_launch(launch)
        launch_log.close()
    finish_result(result, end_reason, time.time() - wall0, cpu)
    model = mesh_and_evaluate(out, gt_dir, BIN)
    if model is not None:
        result["model"] = model
    plot_results(out, path, scene_file)
    write_metrics(out, result)
    log(summary_line(args, result))
    return exit_code(result)


if __name__ == "__main__":
    sys.exit(main())
