"""The replay supervisor behind scripts/replay (run it through that script, which sets up the
ROS environment): replays a recorded flight (flight.bag of `scripts/mission --record`) into
depth_node / surfel_node / volumetric_node (launch/replay.launch, on a private ROS master),
then saves, meshes and evaluates the model with the mission supervisor's own functions and
writes a results directory like a mission's:

  metrics.json        the model's accuracy and completeness, the replay (keyframes played,
                      wall time, depth parameters), the recorded flight's figures (flight time,
                      path length from the bag's last sim/status), and, when the bag lies in a
                      mission's results directory, the agreement with that mission's model
  model_surfels.ply   model_mesh.ply   octomap.bt   trajectory.csv / .png   model_view.png
  roslaunch.log

  scripts/replay BAG [--out DIR] [--scene NAME|PATH.yaml] [--theta-var-m2 V]
                     [--depth-param KEY=VALUE ...] [--timeout-min M]

The scene (the box and the ground truth) is not in the bag: by default it is the one in
the metrics.json beside the bag. A bag that cannot be replayed (missing, truncated, foreign:
no keyframes, another message type or definition, a bad camera) is reported with what is
wrong before anything is launched; exit status 2. Exit status 0 only if every keyframe was
played and the model was evaluated.
"""
import argparse
import datetime
import json
import os
import subprocess
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import mission_supervisor as ms  # noqa: E402
import replay_bag as rb  # noqa: E402

ROOT = ms.ROOT


def log(msg):
    print("replay: " + msg, flush=True)


def parse_args(argv=None):
    ap = argparse.ArgumentParser(prog="scripts/replay")
    ap.add_argument("bag", help="a flight.bag of scripts/mission --record")
    ap.add_argument("--out", default="",
                    help="results directory (default: replay-<time>/ beside the bag)")
    ap.add_argument("--scene", default="",
                    help="the recorded scene, a name under scenes/ or PATH.yaml (default: the "
                         "scene of the metrics.json beside the bag)")
    ap.add_argument("--theta-var-m2", type=float, default=None,
                    help="the depth filter's convergence threshold (and the surfel weights' "
                         "variance of interpolated pixels), as mission.launch's theta_var_m2")
    ap.add_argument("--depth-param", action="append", default=[], metavar="KEY=VALUE",
                    help="a depth_node parameter of config/depth.yaml, e.g. num_sources=6 or "
                         "filter/min_zncc=0.7 (repeatable)")
    ap.add_argument("--whole-bag", action="store_true",
                    help="play the whole bag; by default a bag beside its mission's metrics.json "
                         "is played up to where the mission saved its model "
                         "(flush_after_keyframe_id)")
    ap.add_argument("--timeout-min", type=float, default=60.0, help="wall-clock limit")
    ap.add_argument("--progress-s", type=ms.positive_seconds, default=30.0, metavar="S")
    return ap.parse_args(argv)


def recorded_mission(bag):
    """The metrics.json of the mission whose results directory holds the bag, or None."""
    path = os.path.join(os.path.dirname(os.path.abspath(bag)), "metrics.json")
    try:
        with open(path) as f:
            return json.load(f)
    except (OSError, ValueError):
        return None


def resolve_scene(scene_arg, mission, root):
    """(scene name, scene file, given by path) from --scene or else the mission's metrics.json;
    raises ValueError saying what to give."""
    scene = scene_arg
    if not scene and mission:
        scene = mission.get("scene_file") or mission.get("scene") or ""
    if not scene:
        raise ValueError("which scene was flown? No metrics.json beside the bag names it: give "
                         "--scene NAME|PATH.yaml")
    if ms.is_scene_path(scene):
        scene_file = os.path.abspath(scene)
        why = ms.check_scene_file(scene_file)
        if why is not None:
            raise ValueError(why)
        return ms.scene_name(scene), scene_file, True
    scene_file = os.path.join(root, "scenes", scene + ".yaml")
    if not os.path.isfile(scene_file):
        raise ValueError("no scene %s (give --scene NAME|PATH.yaml)" % scene_file)
    return scene, scene_file, False


def depth_known_keys(root):
    import yaml
    with open(os.path.join(root, "config", "depth.yaml")) as f:
        return set(rb.flat_keys(yaml.safe_load(f) or {}))


def depth_params_arg(overrides):
    """replay.launch's depth_params: the overrides as a YAML flow mapping."""
    import yaml
    if not overrides:
        return "{}"
    return yaml.safe_dump(overrides, default_flow_style=True, width=10 ** 6).strip()


def replay_until(mission, whole_bag):
    """The last keyframe id to play: the mission's flush_after_keyframe_id (its model held the
    keyframes up to it), or None for the whole bag (--whole-bag, or no such entry)."""
    if whole_bag or not mission:
        return None
    kf = mission.get("flush_after_keyframe_id")
    return kf if isinstance(kf, int) and not isinstance(kf, bool) and kf >= 0 else None


def launch_arguments(bag, scene_file, theta_var_m2, overrides, until_id=None):
    args = ["bag:=" + os.path.abspath(bag), "scene_file:=" + scene_file,
            "depth_params:=" + depth_params_arg(overrides)]
    if until_id is not None:
        args.append("until_keyframe_id:=%d" % until_id)
    if theta_var_m2 is not None:
        args.append("theta_var_m2:=%g" % theta_var_m2)
    return args


def start_launch(launch_args, out):
    """roslaunch launch/replay.launch on a private master; (process, log file)."""
    port = ms.free_port()
    env = dict(os.environ, ROS_MASTER_URI="http://127.0.0.1:%d" % port)
    os.environ["ROS_MASTER_URI"] = env["ROS_MASTER_URI"]
    launch_log = open(os.path.join(out, "roslaunch.log"), "w")
    launch = subprocess.Popen(["roslaunch", "-p", str(port),
                               os.path.join(ROOT, "launch", "replay.launch")] + launch_args,
                              stdout=launch_log, stderr=subprocess.STDOUT, env=env,
                              preexec_fn=os.setsid)
    log("roslaunch replay.launch %s (master on port %d, pid %d)" % (
        " ".join(launch_args), port, launch.pid))
    return launch, launch_log


def replay_end(status, launch_rc, signal_name, now, limit):
    """Why the replay ends, or None while it goes on, from the latest replay/status (None
    before the first), the launch's return code, a pending signal, the wall clock: the limit,
    a signal, the player done or failed, the launch exited."""
    if now >= limit:
        return "timeout"
    if signal_name is not None:
        return "interrupted by %s" % signal_name
    if status is not None and status.state == "done":
        return "replay done"
    if status is not None and status.state == "failed":
        return "replay failed: " + status.message
    if launch_rc is not None:
        return "roslaunch exited (%d): a required node died, see roslaunch.log" % launch_rc
    return None


def follow_replay(launch, wall0, limit, progress_s):
    """Follows replay/status until the end; returns (end reason, last status)."""
    import threading
    import rospy
    from active_mvs.msg import MissionStatus
    lock = threading.Lock()
    latest = {"status": None}

    def on_status(msg):
        with lock:
            latest["status"] = msg
    rospy.Subscriber("replay/status", MissionStatus, on_status)
    latch = ms.SignalLatch()
    latch.install()
    last_print = time.time()
    while True:
        with lock:
            status = latest["status"]
        reason = replay_end(status, launch.poll(), latch.signal, time.time(), limit)
        if reason is not None:
            return reason, status
        if time.time() - last_print > progress_s:
            last_print = time.time()
            log("%4.0f s wall: %s" % (time.time() - wall0,
                                      ("%s (%s)" % (status.state, status.message)) if status
                                      else "starting"))
        time.sleep(0.5)


def supervise(launch, wall0, args, out, result):
    """Follows the replay, then flushes, saves the model and the map (the mission's
    functions); adds the entries to result. Returns (end reason, CPU seconds by node)."""
    cpu = {}
    try:
        import rospy
        ms.wait_for_master(launch)
        rospy.init_node("replay_supervisor", anonymous=True, disable_signals=True)
        end, status = follow_replay(launch, wall0, wall0 + 60.0 * args.timeout_min,
                                    args.progress_s)
        log("end: " + end)
        result["replay_status"] = ms.status_dict(status)
        cpu = ms.node_cpu_seconds(launch.pid)
        if launch.poll() is None:
            result["depth_flush"] = ms.flush_depth(ms.ros_trigger_service())
            result.update(ms.save_model_and_map(out, ms.ros_save_service()))
    except Exception as e:
        end = "supervisor error: %s" % e
        log(end)
    return end, cpu


def surfel_count(ply):
    """The number of surfels in a model_surfels.ply (None if there is none)."""
    try:
        return len(ms.read_ply_vertices(ply))
    except (OSError, ValueError, KeyError):
        return None


MODEL_KEYS = ("accuracy_mean_m", "accuracy_median_m", "completeness_5cm_pct",
              "completeness_10cm_pct", "completeness_15cm_pct")


def agreement(replay_model, replay_surfels, mission, mission_surfels):
    """The replayed model against the mission's: surfel counts and each metric, with the
    difference (replay - mission); None without the mission's model."""
    if not mission or "model" not in mission or replay_model is None:
        return None
    out = {"surfels": {"mission": mission_surfels, "replay": replay_surfels}}
    if mission_surfels and replay_surfels is not None:
        out["surfels"]["difference_pct"] = round(
            100.0 * (replay_surfels - mission_surfels) / mission_surfels, 2)
    for key in MODEL_KEYS:
        a, b = mission["model"].get(key), replay_model.get(key)
        if isinstance(a, (int, float)) and isinstance(b, (int, float)):
            out[key] = {"mission": a, "replay": b, "difference": round(b - a, 4)}
    return out


def flight_figures(result, bag):
    """The recorded flight's time, path length and end states from the bag's last statuses."""
    try:
        statuses = rb.last_statuses(bag)
    except Exception as e:
        log("statuses: %s" % e)
        statuses = {}
    result["recorded_status"] = {k: ms.status_dict(v) for k, v in statuses.items()}
    sim = statuses.get("sim")
    result["flight_time_min"] = round(sim.flight_time_s / 60.0, 2) if sim else 0.0
    result["path_length_m"] = round(sim.path_length_m, 2) if sim else 0.0


def exit_code(result):
    return 0 if result["end"] == "replay done" and "model" in result else 1


def main(argv=None):
    args = parse_args(argv)
    wall0 = time.time()
    mission = recorded_mission(args.bag)
    try:
        scene, scene_file, by_path = resolve_scene(args.scene, mission, ROOT)
        overrides = rb.depth_overrides(args.depth_param, depth_known_keys(ROOT))
        summary = rb.read_bag_contents(args.bag, rb.message_md5sums)
        info = ms.scene_info(scene_file, ms.BIN)
    except (ValueError, rb.BagError) as e:
        log("%s. Nothing was replayed." % e)
        return 2
    log("%s: %d keyframes (ids %d-%d%s), %s, %.1f s of sim time, %.2f MB" % (
        summary["file"], summary["keyframes"], summary["first_keyframe_id"],
        summary["last_keyframe_id"], (", %d missing" % summary["missing_keyframe_ids"])
        if summary["missing_keyframe_ids"] else "", summary["camera"], summary["duration_s"],
        summary["size_mb"]))
    stamp = datetime.datetime.utcnow().strftime("%Y%m%d-%H%M%S")
    out = os.path.abspath(args.out or os.path.join(os.path.dirname(summary["file"]),
                                                   "replay-" + stamp))
    os.makedirs(out, exist_ok=True)
    log("results in %s" % out)
    gt_args = argparse.Namespace(scene_name=scene, scene_file=scene_file if by_path else None)
    gt_dir = ms.export_ground_truth(scene, scene_file,
                                    ms.ground_truth_dir(gt_args, scene_file, ROOT), ms.BIN)
    result = {"scene": scene, "replay_of": summary["file"], "started_utc": stamp,
              "bag": {k: v for k, v in summary.items() if k != "file"},
              "theta_var_m2": args.theta_var_m2, "depth_params": overrides}
    if by_path:
        result["scene_file"] = scene_file
    if mission:
        result["mission"] = {k: mission.get(k) for k in ("planner", "depth", "quick", "seed",
                                                         "image_size_px", "wall_time_s")}
    until_id = replay_until(mission, args.whole_bag)
    result["until_keyframe_id"] = until_id
    if until_id is not None:
        log("playing up to keyframe %d, where the mission saved its model (--whole-bag: all)" %
            until_id)
    launch, launch_log = start_launch(launch_arguments(args.bag, scene_file, args.theta_var_m2,
                                                       overrides, until_id), out)
    try:
        end, cpu = supervise(launch, wall0, args, out, result)
    finally:
        ms.stop_launch(launch)
        launch_log.close()
    result["end"] = end
    result["wall_time_s"] = round(time.time() - wall0, 1)
    result["node_cpu_s"] = cpu
    flight_figures(result, summary["file"])
    model = ms.mesh_and_evaluate(out, gt_dir, ms.BIN)
    if model is not None:
        result["model"] = model
    replay_surfels = surfel_count(os.path.join(out, "model_surfels.ply"))
    result["surfels"] = replay_surfels
    mission_dir = os.path.dirname(summary["file"])
    result["agreement"] = agreement(model, replay_surfels, mission,
                                    surfel_count(os.path.join(mission_dir, "model_surfels.ply")))
    try:
        path = rb.flown_path(summary["file"])
    except Exception as e:
        log("flown path: %s" % e)
        path = []
    ms.plot_results(out, path, info, gt_dir, title="%s / replay" % scene)
    ms.write_metrics(out, result)
    m = result.get("model") or {}
    log("%s: %s; %d keyframes, wall %.0f s (the mission's: %s s); %s surfels; accuracy %s m, "
        "completeness 5/10/15 cm %s / %s / %s %%" % (
            scene, end, summary["keyframes"], result["wall_time_s"],
            (mission or {}).get("wall_time_s", "-"), replay_surfels,
            m.get("accuracy_mean_m", "-"), m.get("completeness_5cm_pct", "-"),
            m.get("completeness_10cm_pct", "-"), m.get("completeness_15cm_pct", "-")))
    return exit_code(result)


if __name__ == "__main__":
    sys.exit(main())
