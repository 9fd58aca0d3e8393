#!/usr/bin/python3
"""Unit test of scripts/mission_supervisor.py without ROS (no roscore, no build): the end
condition and its priority, the signal latch, the exit codes, the saves through the services,
the Poisson-failure fallback (fake poisson_mesh and eval_model executables), metrics.json of a
finished and of an interrupted mission through main() (the ROS part replaced by a fake), and
the argument errors (exit 2, nothing run); --scene PATH.yaml (its checks, the results and
ground-truth names), --record (the launch arguments, the "record" entry), and trajectory.png
(its size, the path's and the target footprint's pixels).

  /usr/bin/python3 test/unit/test_mission_supervisor.py      (make test runs it through rosunit)
"""
import contextlib
import hashlib
import io
import json
import os
import re
import signal
import stat
import struct
import subprocess
import sys
import tempfile
import threading
import time
import types
import unittest
from unittest import mock

REPO = os.path.normpath(os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", ".."))
SCRIPTS = os.path.join(REPO, "scripts")
sys.path.insert(0, SCRIPTS)
import mission_supervisor as ms  # noqa: E402

ENDS = ("done", "failed")  # what the driver passes: MissionStatus.STATE_DONE, STATE_FAILED


def status(state, message="", flight_time_s=0.0, path_length_m=0.0):
    return types.SimpleNamespace(state=state, message=message, flight_time_s=flight_time_s,
                                 path_length_m=path_length_m, keyframes=0, surfels=0,
                                 explored_fraction=0.0)


def logged(fn, *args, **kwargs):
    """(fn's return value, what it printed)."""
    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        value = fn(*args, **kwargs)
    return value, buf.getvalue()


def write_tool(bin_dir, name, script):
    path = os.path.join(bin_dir, name)
    with open(path, "w") as f:
        f.write("#!/bin/sh\n" + script)
    os.chmod(path, os.stat(path).st_mode | stat.S_IXUSR)


# Fake poisson_mesh: records its arguments, prints a line of its own and one of PCL's, writes
# the mesh and exits with POISSON_RC.
POISSON = """echo "$@" > "$(dirname "$0")/poisson_mesh.args"
echo "Vertex pair 3 7 mended"
echo "poisson_mesh: 10 triangles"
[ {rc} -eq 0 ] && echo mesh > "$2"
exit {rc}
"""
# Fake eval_model MODEL GT --json FILE --progress S: records its arguments, a progress line on
# stderr, the metrics in FILE and a line on stdout.
EVAL = """echo "$@" > "$(dirname "$0")/eval_model.args"
echo "eval_model: completeness 1 of 2 points (50 %)" >&2
[ {rc} -eq 0 ] || exit {rc}
echo '{{"accuracy_mean_m": 0.125, "completeness_5cm_pct": 20.5, "completeness_10cm_pct": 40.25, "completeness_15cm_pct": 60.0}}' > "$4"
echo "eval_model: accuracy 0.125 m"
"""
# Fake scene_tool: records its arguments; `info` prints the boxes (or, with FAKE_SCENE_ERROR,
# fails as the loader does), `export-gt` writes a ground truth.
SCENE_TOOL = """echo "$@" >> "$(dirname "$0")/scene_tool.args"
case "$1" in
  info)
    if [ -n "${FAKE_SCENE_ERROR:-}" ]; then echo "scene_tool: $2: $FAKE_SCENE_ERROR" >&2; exit 1; fi
    echo "scene small: 7 meshes, 32 triangles (14 target), 7 textures"
    echo "bounding_box min [-8.00 -8.00 0.00] max [8.00 8.00 7.00]"
    echo "target_box   min [-3.00 -2.00 0.00] max [3.00 2.00 5.00]"
    echo "start        [0.00 -6.00 1.50]" ;;
  export-gt) mkdir -p "$3" && echo points > "$3/target_points.ply" ;;
esac
"""
EVAL_METRICS = {"accuracy_mean_m": 0.125, "completeness_5cm_pct": 20.5,
                "completeness_10cm_pct": 40.25, "completeness_15cm_pct": 60.0}


def read(path):
    with open(path) as f:
        return f.read()


def png_size(path):
    """(width, height) of a PNG from its IHDR chunk."""
    with open(path, "rb") as f:
        head = f.read(24)
    assert head[:8] == b"\x89PNG\r\n\x1a\n" and head[12:16] == b"IHDR", head
    return struct.unpack(">II", head[16:24])


def write_mesh_ply(path, vertices, faces):
    """A binary PLY of vertices (x y z) and faces (lists of indices), as scene_tool export-gt
    writes target_mesh.ply."""
    header = ("ply\nformat binary_little_endian 1.0\nelement vertex %d\nproperty float x\n"
              "property float y\nproperty float z\nelement face %d\n"
              "property list uchar int vertex_indices\nend_header\n" % (len(vertices), len(faces)))
    with open(path, "wb") as f:
        f.write(header.encode())
        for v in vertices:
            f.write(struct.pack("<fff", *v))
        for face in faces:
            f.write(struct.pack("<B%di" % len(face), len(face), *face))


class NodeStatsTest(unittest.TestCase):
    def test_cpu_and_peak_memory_by_node_name(self):
        # A child of this process named as roslaunch names a node, holding 64 MiB.
        child = subprocess.Popen(
            [sys.executable, "-c",
             "import sys, time; b = bytearray(64 << 20); sys.stdout.write('ready\\n'); "
             "sys.stdout.flush(); time.sleep(30)", "__name:=fake_node"],
            stdout=subprocess.PIPE, text=True)
        try:
            self.assertEqual(child.stdout.readline(), "ready\n")
            rss = ms.node_peak_rss_mb(os.getpid())
            self.assertIn("fake_node", rss)
            self.assertGreaterEqual(rss["fake_node"], 64.0)
            self.assertLess(rss["fake_node"], 1024.0)
            self.assertIn("fake_node", ms.node_cpu_seconds(os.getpid()))
        finally:
            child.kill()
            child.wait()
        self.assertEqual(ms.node_peak_rss_mb(2 ** 22 + 12345), {})  # no such process


class EndConditionTest(unittest.TestCase):
    def end(self, planner=None, sim=None, rc=None, sig=None, now=0.0, limit=100.0):
        return ms.end_condition(planner, sim, rc, sig, now, limit, ENDS)

    def test_goes_on_while_nothing_holds(self):
        self.assertIsNone(self.end())  # before the first status
        self.assertIsNone(self.end(status("exploring"), status("flying"), now=99.999))
        self.assertIsNone(self.end(status("waiting"), status("hovering")))
        self.assertIsNone(self.end(status("inspecting"), status("paused", "paused by the user")))

    def test_each_end(self):
        self.assertEqual(self.end(status("done")), "planner done")
        self.assertEqual(self.end(status("failed", "no path")), "planner failed")
        self.assertEqual(self.end(sim=status("failed", "collision at (1.0, 2.0, 3.0)")),
                         "collision: collision at (1.0, 2.0, 3.0)")
        self.assertEqual(self.end(rc=1),
                         "roslaunch exited (1): a required node died, see roslaunch.log")
        self.assertEqual(self.end(rc=0),
                         "roslaunch exited (0): a required node died, see roslaunch.log")
        self.assertEqual(self.end(sig="SIGINT"), "interrupted by SIGINT")
        self.assertEqual(self.end(sig="SIGTERM"), "interrupted by SIGTERM")
        self.assertEqual(self.end(now=100.0), "timeout")
        self.assertEqual(self.end(now=250.0), "timeout")

    def test_planner_ends_only_in_the_states_given(self):
        self.assertIsNone(ms.end_condition(status("done"), None, None, None, 0.0, 1.0, ()))
        self.assertEqual(ms.end_condition(status("stuck"), None, None, None, 0.0, 1.0, ("stuck",)),
                         "planner stuck")

    def test_priority(self):
        # timeout, then a signal, then the launch, then a collision, then the planner
        everything = dict(planner=status("done"), sim=status("failed", "hit"), rc=1, sig="SIGTERM")
        self.assertEqual(self.end(now=100.0, **everything), "timeout")
        self.assertEqual(self.end(**everything), "interrupted by SIGTERM")
        everything.pop("sig")
        self.assertEqual(self.end(**everything),
                         "roslaunch exited (1): a required node died, see roslaunch.log")
        everything.pop("rc")
        self.assertEqual(self.end(**everything), "collision: hit")
        everything.pop("sim")
        self.assertEqual(self.end(**everything), "planner done")

    def test_the_states_are_the_messages(self):
        # ENDS above and the "planner done" of exit_code are MissionStatus's constants.
        text = read(os.path.join(REPO, "msg", "MissionStatus.msg"))
        self.assertIn("string STATE_DONE=done\n", text)
        self.assertIn("string STATE_FAILED=failed\n", text)


class FollowMissionTest(unittest.TestCase):
    """The loop with a fake clock: the end condition once a second, progress every 30 s."""

    def run_loop(self, on_sleep=lambda watcher, t: None, rc=None, limit=1000.0):
        watcher = types.SimpleNamespace(lock=threading.Lock(), planner=None, sim=None,
                                        monitor=None)
        launch = types.SimpleNamespace(poll=lambda: rc)
        clock = {"t": 100.0}
        sleeps = []

        def sleep(s):
            sleeps.append(s)
            clock["t"] += s
            on_sleep(watcher, clock["t"])

        reason, out = logged(ms.follow_mission, watcher, launch, ms.SignalLatch(), 100.0, limit,
                             ENDS, clock=lambda: clock["t"], sleep=sleep)
        return reason, sleeps, out

    def test_timeout(self):
        reason, sleeps, out = self.run_loop(limit=165.0)
        self.assertEqual(reason, "timeout")
        self.assertEqual(sleeps, [1.0] * 65)
        self.assertEqual(out.splitlines(), [
            "mission:    0 s wall: sim - t=0 s, planner - ()",
            "mission:   31 s wall: sim - t=0 s, planner - ()",
            "mission:   62 s wall: sim - t=0 s, planner - ()"])

    def test_planner_done(self):
        def on_sleep(watcher, t):
            watcher.sim = status("flying", flight_time_s=t - 100.0)
            watcher.monitor = status("ok", "all nodes alive")
            watcher.planner = status("done" if t >= 103.0 else "exploring", "tour of 4")

        reason, sleeps, out = self.run_loop(on_sleep)
        self.assertEqual(reason, "planner done")
        self.assertEqual(len(sleeps), 3)
        self.assertEqual(out, "mission:    0 s wall: sim - t=0 s, planner - ()\n")

    def test_progress_line(self):
        line = ms.progress_line(61.4, status("exploring", "tour of 4"),
                                status("flying", flight_time_s=42.6), status("ok", "slow depth"))
        self.assertEqual(line, "  61 s wall: sim flying t=43 s, planner exploring (tour of 4), "
                               "monitor: slow depth")

    def test_launch_died(self):
        reason, sleeps, _ = self.run_loop(rc=-9)
        self.assertEqual(reason, "roslaunch exited (-9): a required node died, see roslaunch.log")
        self.assertEqual(sleeps, [])


class SignalLatchTest(unittest.TestCase):
    def test_first_signal_ends_the_flight_second_aborts(self):
        latch = ms.SignalLatch()
        self.assertIsNone(latch.signal)
        _, out = logged(latch, signal.SIGINT, None)
        self.assertEqual(latch.signal, "SIGINT")
        self.assertEqual(out, "mission: SIGINT: ending the flight, saving what was built "
                              "(again to abort)\n")
        with self.assertRaises(KeyboardInterrupt):
            latch(signal.SIGTERM, None)
        self.assertEqual(latch.signal, "SIGINT")

    def test_sigterm(self):
        latch = ms.SignalLatch()
        logged(latch, signal.SIGTERM, None)
        self.assertEqual(latch.signal, "SIGTERM")
        self.assertEqual(ms.end_condition(None, None, None, latch.signal, 0.0, 1.0, ENDS),
                         "interrupted by SIGTERM")


def alive(pid):
    """True while pid runs (a zombie, dead but not yet reaped, counts as gone)."""
    try:
        with open("/proc/%d/stat" % pid) as f:
            return f.read().rsplit(")", 1)[1].split()[0] != "Z"
    except OSError:
        return False


# A stand-in roslaunch that ignores SIGINT and starts a "node" in a session of its own, as
# roslaunch does, then prints the node's PID.
STUBBORN_LAUNCH = """import signal, subprocess, sys, time
signal.signal(signal.SIGINT, signal.SIG_IGN)
node = subprocess.Popen(["sleep", "120"], start_new_session=True)
print(node.pid, flush=True)
time.sleep(120)
"""


class StopLaunchTest(unittest.TestCase):
    def start(self, script):
        launch = subprocess.Popen([sys.executable, "-c", script], stdout=subprocess.PIPE,
                                  text=True, preexec_fn=os.setsid)
        node = int(launch.stdout.readline())
        self.addCleanup(lambda: alive(node) and os.kill(node, signal.SIGKILL))
        return launch, node

    def test_a_launch_that_does_not_stop_is_killed_with_its_nodes(self):
        launch, node = self.start(STUBBORN_LAUNCH)
        self.assertTrue(alive(node))
        _, printed = logged(ms.stop_launch, launch, grace_s=0.5)
        self.assertIsNotNone(launch.poll())
        for _ in range(50):  # SIGKILL is delivered asynchronously
            if not alive(node):
                break
            threading.Event().wait(0.02)
        self.assertFalse(alive(node), "the node roslaunch started is still running")
        self.assertIn("killing it and its 1 nodes", printed)

    def test_a_launch_that_stops_on_sigint_is_left_to_stop_its_nodes(self):
        # Exits at SIGINT (Python's KeyboardInterrupt, set explicitly: a test run in the
        # background inherits SIGINT ignored) and leaves its node to itself: stop_launch does
        # not kill what roslaunch is trusted to stop.
        launch, node = self.start(STUBBORN_LAUNCH.replace(
            "signal.SIG_IGN", "signal.default_int_handler"))
        _, printed = logged(ms.stop_launch, launch, grace_s=5.0)
        self.assertIsNotNone(launch.poll())
        self.assertTrue(alive(node))
        self.assertEqual(printed, "")
        # An ended launch: nothing to do.
        self.assertIsNone(ms.stop_launch(launch, grace_s=0.1))


class ExitCodeTest(unittest.TestCase):
    def test_zero_only_when_done_and_evaluated(self):
        model = {"accuracy_mean_m": 0.1}
        self.assertEqual(ms.exit_code({"end": "planner done", "model": model}), 0)
        self.assertEqual(ms.exit_code({"end": "planner done"}), 1)
        self.assertEqual(ms.exit_code({"end": "planner failed", "model": model}), 1)
        self.assertEqual(ms.exit_code({"end": "interrupted by SIGINT", "model": model}), 1)
        self.assertEqual(ms.exit_code({"end": "timeout", "model": model}), 1)
        self.assertEqual(ms.exit_code({"end": "collision: hit", "model": model}), 1)
        self.assertEqual(ms.exit_code({"end": "supervisor error: x", "model": model}), 1)


class IdleHoldTest(unittest.TestCase):
    def status(self, message):
        return types.SimpleNamespace(state="paused", message=message)

    def test_counter_and_holding(self):
        self.assertEqual(ms.sim_counter("images=3 lockstep_pending=12 x=1", "lockstep_pending"), 12)
        self.assertIsNone(ms.sim_counter("images=3", "lockstep_pending"))
        self.assertTrue(ms.holding(self.status("holding: the planner is done; lockstep_pending=2")))
        self.assertFalse(ms.holding(self.status("position (0 0 1) lockstep_pending=0")))
        self.assertFalse(ms.holding(None))

    def test_waits_for_the_hold_and_a_quiet_pipeline(self):
        watcher = types.SimpleNamespace(lock=threading.Lock(), sim=None, last_ack=7)
        now = [0.0]
        # Flying, then holding with 3 pending, then 2 (an ack came), then quiet.
        timeline = {0.5: ("hovering; lockstep_pending=0", 7),
                    1.0: ("holding: a; lockstep_pending=3", 7),
                    1.5: ("holding: a; lockstep_pending=2", 8)}

        def sleep(dt):
            now[0] = round(now[0] + dt, 6)
            if now[0] in timeline:
                message, ack = timeline[now[0]]
                watcher.sim, watcher.last_ack = self.status(message), ack
        self.assertTrue(ms.wait_for_idle_hold(watcher, 10.0, settle_s=2.0,
                                              clock=lambda: now[0], sleep=sleep))
        self.assertAlmostEqual(now[0], 3.5)  # 2 s after the last change
        # Never holding: False at the deadline.
        watcher.sim, now[0] = self.status("hovering; lockstep_pending=0"), 0.0
        self.assertFalse(ms.wait_for_idle_hold(watcher, 1.0, clock=lambda: now[0],
                                               sleep=lambda dt: now.__setitem__(0, now[0] + dt)))
        self.assertGreaterEqual(now[0], 1.0)


class FlushTest(unittest.TestCase):
    def test_total_from_the_answer(self):
        self.assertEqual(ms.flush_total("published 3 pending depth maps; 301 depth maps in all"),
                         301)
        self.assertIsNone(ms.flush_total("flushed 0 references"))
        self.assertIsNone(ms.flush_total(None))

    def test_waits_until_surfel_node_has_every_depth_map(self):
        now = [0.0]
        count = {"n": 295}

        def sleep(dt):
            now[0] = round(now[0] + dt, 6)
            if now[0] >= 0.5:
                count["n"] = 298  # the flushed maps arrive after the answer

        def call(service, timeout_s):
            return types.SimpleNamespace(
                success=True, message="published 3 pending depth maps; 298 depth maps in all")
        entry = ms.flush_depth(call, lambda: count["n"], clock=lambda: now[0], sleep=sleep)
        self.assertEqual((entry["published"], entry["surfel_received"]), (298, 298))
        self.assertGreaterEqual(now[0], 0.5)
        self.assertLess(now[0], 1.0)
        # A map that never arrives: saved anyway at the deadline, the shortfall recorded.
        now[0], count["n"] = 0.0, 10
        entry = ms.flush_depth(call, lambda: 10, timeout_s=2.0, clock=lambda: now[0],
                               sleep=lambda dt: now.__setitem__(0, now[0] + dt))
        self.assertEqual(entry["surfel_received"], 10)
        self.assertGreaterEqual(now[0], 2.0)
        # A failing call is recorded, not raised.

        def broken(service, timeout_s):
            raise RuntimeError("no service depth/flush")
        self.assertFalse(ms.flush_depth(broken, lambda: 0)["success"])


class SaveTest(unittest.TestCase):
    def test_both_saved_and_a_failure_recorded(self):
        calls = []

        def call(service, path, timeout_s):
            calls.append((service, path, timeout_s))
            if service == "octomap/save":
                raise RuntimeError("timeout exceeded while waiting for service /octomap/save")
            return types.SimpleNamespace(success=True, message="saved 12 surfels")

        saved, out = logged(ms.save_model_and_map, "/r", call)
        self.assertEqual(calls, [("surfel/save_model", "/r/model_surfels.ply", 20.0),
                                 ("octomap/save", "/r/octomap.bt", 10.0)])
        self.assertEqual(list(saved), ["save_model", "save_octomap"])
        # The service said it saved, but /r/model_surfels.ply cannot be read: no hash.
        self.assertEqual(saved["save_model"],
                         {"success": True, "message": "saved 12 surfels", "sha256": None})
        self.assertEqual(saved["save_octomap"], {
            "success": False,
            "message": "timeout exceeded while waiting for service /octomap/save"})
        self.assertEqual(out, "mission: save_model: {'success': True, 'message': "
                              "'saved 12 surfels', 'sha256': None}\n")

    def test_a_saved_file_gets_its_hash(self):
        with tempfile.TemporaryDirectory() as tmp:
            def call(service, path, timeout_s):
                with open(path, "wb") as f:
                    f.write(b"ply\n" if service == "surfel/save_model" else b"bt")
                return types.SimpleNamespace(success=True, message="saved")

            saved, _ = logged(ms.save_model_and_map, tmp, call)
        self.assertEqual(saved["save_model"]["sha256"],
                         hashlib.sha256(b"ply\n").hexdigest())
        self.assertEqual(saved["save_octomap"]["sha256"], hashlib.sha256(b"bt").hexdigest())

    def test_keyframe_record(self):
        # Ids after the flush's last one are not in the model; the hash is of the sorted list.
        record = ms.keyframe_record({7, 3, 5, 9}, 7)
        self.assertEqual(record, {"count": 3, "first_id": 3, "last_id": 7,
                                  "ids_sha256": hashlib.sha256(b"3\n5\n7\n").hexdigest()})
        self.assertEqual(ms.keyframe_record({1, 2}, 2), ms.keyframe_record({2, 1}, 2))
        self.assertNotEqual(ms.keyframe_record({1, 2}, 2)["ids_sha256"],
                            ms.keyframe_record({1, 3}, 3)["ids_sha256"])
        self.assertEqual(ms.keyframe_record(set(), None)["count"], 0)


class MeshAndEvaluateTest(unittest.TestCase):
    def setUp(self):
        self.tmp = tempfile.TemporaryDirectory()
        self.bin = os.path.join(self.tmp.name, "bin")
        self.out = os.path.join(self.tmp.name, "out")
        os.makedirs(self.bin)
        os.makedirs(self.out)
        self.surfels = os.path.join(self.out, "model_surfels.ply")
        self.mesh = os.path.join(self.out, "model_mesh.ply")

    def tearDown(self):
        self.tmp.cleanup()

    def run_tools(self, poisson_rc, eval_rc=0, surfels=True):
        write_tool(self.bin, "poisson_mesh", POISSON.format(rc=poisson_rc))
        write_tool(self.bin, "eval_model", EVAL.format(rc=eval_rc))
        if surfels:
            with open(self.surfels, "w") as f:
                f.write("surfels")
        return logged(ms.mesh_and_evaluate, self.out, "/gt/small", self.bin)

    def args_of(self, tool):
        path = os.path.join(self.bin, tool + ".args")
        return read(path).split() if os.path.exists(path) else None

    def test_mesh_evaluated(self):
        model, out = self.run_tools(0)
        self.assertEqual(model, dict(EVAL_METRICS, evaluated="model_mesh.ply"))
        self.assertEqual(self.args_of("poisson_mesh"), [self.surfels, self.mesh])
        self.assertEqual(self.args_of("eval_model"), [
            self.mesh, "/gt/small", "--json", os.path.join(self.out, "metrics_model.json"),
            "--progress", "30"])
        self.assertEqual(out.splitlines(), [
            "mission: poisson_mesh: 10 triangles",  # PCL's "Vertex pair" line is dropped
            "mission: eval_model: completeness 1 of 2 points (50 %)",
            "mission: eval_model: accuracy 0.125 m"])

    def test_poisson_failure_evaluates_the_surfels(self):
        model, _ = self.run_tools(1)
        self.assertEqual(model, dict(EVAL_METRICS, evaluated="model_surfels.ply"))
        self.assertEqual(self.args_of("eval_model")[0], self.surfels)
        self.assertFalse(os.path.exists(self.mesh))

    def test_evaluation_failure_is_no_model(self):
        model, out = self.run_tools(0, eval_rc=3)
        self.assertIsNone(model)
        self.assertTrue(out.endswith("mission: eval_model: no output\n"), out)

    def test_no_surfels_nothing_run(self):
        model, out = self.run_tools(0, surfels=False)
        self.assertIsNone(model)
        self.assertEqual(out, "mission: no model was saved: nothing to evaluate\n")
        self.assertIsNone(self.args_of("poisson_mesh"))
        self.assertIsNone(self.args_of("eval_model"))


class PiecesTest(unittest.TestCase):
    def test_results_dir_and_latest(self):
        with tempfile.TemporaryDirectory() as root:
            args = ms.parse_args(["--scene", "small", "--planner", "ours", "--depth",
                                  "ground_truth"])
            out = ms.make_results_dir(args, root, "20261216-193000")
            self.assertEqual(out, os.path.join(root, "results",
                                               "small-ours-gtdepth-20261216-193000"))
            self.assertTrue(os.path.isdir(out))
            self.assertEqual(os.readlink(os.path.join(root, "results", "latest")), out)
            args = ms.parse_args(["--results", os.path.join(root, "mine")])
            self.assertEqual(ms.make_results_dir(args, root, "x"), os.path.join(root, "mine"))
            self.assertEqual(os.readlink(os.path.join(root, "results", "latest")), out)

    def test_node_restarts_from_the_launch_log(self):
        with tempfile.TemporaryDirectory() as d:
            path = os.path.join(d, "roslaunch.log")
            with open(path, "w") as f:
                f.write("[depth_node-4] process has died [pid 12, exit code -9]\n"
                        "[depth_node-4] restarting process\n"
                        "[surfel_node-5] restarting process\n"
                        "[depth_node-4] restarting process\n")
            self.assertEqual(ms.node_restarts(path), {"depth_node": 2, "surfel_node": 1})
            self.assertEqual(ms.node_restarts(os.path.join(d, "none.log")), {})

    def test_launch_arguments(self):
        self.assertEqual(ms.launch_arguments(ms.parse_args([])), [
            "scene:=church", "planner:=circular", "headless:=true", "depth:=remode", "seed:=1"])
        self.assertEqual(ms.launch_arguments(ms.parse_args(
            ["--scene", "small", "--quick", "--seed", "7", "--headless", "false"])), [
            "scene:=small", "planner:=circular", "headless:=false", "depth:=remode", "seed:=7",
            "image_width_px:=376", "image_height_px:=240", "keyframe_interval:=5"])
        # The ablations of ours run mode ours with a launch argument.
        self.assertEqual(ms.launch_arguments(ms.parse_args(["--planner", "ours-explore"]))[1:],
                         ["planner:=ours", "headless:=true", "depth:=remode", "seed:=1",
                          "ablation:=explore"])
        self.assertEqual(ms.launch_arguments(ms.parse_args(["--planner", "ours-no-cmaes"]))[-1],
                         "ablation:=no_cmaes")
        # --image-size overrides --quick's size, not its keyframe interval.
        self.assertEqual(ms.launch_arguments(ms.parse_args(
            ["--scene", "small", "--quick", "--image-size", "188X120"]))[5:], [
            "image_width_px:=188", "image_height_px:=120", "keyframe_interval:=5"])
        # The loader's box goes to the nodes, over the scene file's (which may have none).
        self.assertEqual(ms.launch_arguments(ms.parse_args([]), "", ([-8, -8.5, 0], [8, 8, 7.25]))[5:],
                         ["bbox_min:=[-8,-8.5,0]", "bbox_max:=[8,8,7.25]"])
        self.assertEqual(ms.launch_arguments(ms.parse_args(["--image-size", "640x480"]))[5:], [
            "image_width_px:=640", "image_height_px:=480"])
        # The baselines fly with the rig pitched 20 degrees down (PAPER.md VI), unless told.
        self.assertEqual(ms.launch_arguments(ms.parse_args(["--planner", "nbv"]))[1:], [
            "planner:=nbv", "headless:=true", "depth:=remode", "seed:=1", "camera_pitch_deg:=20"])
        self.assertEqual(ms.launch_arguments(ms.parse_args(
            ["--planner", "subcov", "--camera-pitch-deg", "10", "--subcov-budget-s", "600"]))[5:],
            ["camera_pitch_deg:=10", "subcov_budget_s:=600"])
        self.assertEqual(ms.launch_arguments(ms.parse_args(
            ["--planner", "ours", "--camera-pitch-deg", "12.5"]))[5:], ["camera_pitch_deg:=12.5"])
        header = ms.mission_header(ms.parse_args(["--planner", "subcov", "--subcov-budget-s",
                                                  "600"]), "now")
        self.assertEqual((header["camera_pitch_deg"], header["subcov_budget_s"]), (20.0, 600.0))
        self.assertEqual(ms.mission_header(ms.parse_args([]), "now")["camera_pitch_deg"], 5.0)
        # ours' view's pass and flying on while a view's depth is awaited, recorded too.
        args = ms.parse_args(["--planner", "ours", "--view-pass-m", "0", "--fly-on", "false"])
        self.assertEqual(ms.launch_arguments(args)[5:], ["view_pass_m:=0", "fly_on:=false"])
        header = ms.mission_header(args, "now")
        self.assertEqual((header["view_pass_m"], header["fly_on"]), (0.0, False))
        self.assertNotIn("fly_on", ms.mission_header(ms.parse_args(["--planner", "ours"]), "now"))

    def test_progress_period(self):
        self.assertEqual(ms.parse_args([]).progress_s, 30.0)
        self.assertEqual(ms.parse_args(["--progress-s", "2.5"]).progress_s, 2.5)
        for bad in ("0", "-1", "nan", "inf", "soon"):
            with contextlib.redirect_stderr(io.StringIO()), self.assertRaises(SystemExit) as ctx:
                ms.parse_args(["--progress-s=" + bad])
            self.assertEqual(ctx.exception.code, 2, bad)

    def test_a_bad_image_size_exits_2_naming_it(self):
        for bad in ("640", "640x", "axb", "16x16", "640x480x3", "5000x480", "-64x48"):
            err = io.StringIO()
            with contextlib.redirect_stderr(err), self.assertRaises(SystemExit) as ctx:
                ms.parse_args(["--image-size=" + bad])
            self.assertEqual(ctx.exception.code, 2, bad)
            self.assertIn("--image-size", err.getvalue())
            self.assertIn("WIDTHxHEIGHT", err.getvalue())

    def test_status_dict(self):
        self.assertIsNone(ms.status_dict(None))
        msg = types.SimpleNamespace(state="done", flight_time_s=12.3456, path_length_m=7.891,
                                    keyframes=5, surfels=1000, explored_fraction=0.123456,
                                    message="no cluster left")
        self.assertEqual(ms.status_dict(msg), {
            "state": "done", "flight_time_s": 12.35, "path_length_m": 7.89, "keyframes": 5,
            "surfels": 1000, "explored_fraction": 0.1235, "message": "no cluster left"})

    def test_imports_without_ros(self):
        code = ("import sys; sys.modules.update(dict.fromkeys(['rospy', 'rosgraph', 'active_mvs', "
                "'nav_msgs', 'cv2'])); sys.path.insert(0, %r); import mission_supervisor as m; "
                "print(m.end_condition(None, None, None, 'SIGINT', 0, 1, ()))" % SCRIPTS)
        p = subprocess.run(["/usr/bin/python3", "-c", code], capture_output=True, text=True)
        self.assertEqual((p.returncode, p.stdout), (0, "interrupted by SIGINT\n"), p.stderr)


def tiny_ply(path):
    """A binary PLY of two surfels, as common::writePly writes it."""
    header = ("ply\nformat binary_little_endian 1.0\nelement vertex 2\nproperty float x\n"
              "property float y\nproperty float z\nproperty uchar red\nend_header\n")
    with open(path, "wb") as f:
        f.write(header.encode() + struct.pack("<fffB", 0, 0, 1, 90) +
                struct.pack("<fffB", 1, 1, 2, 200))


def plot_stand_in(calls):
    """A stand-in for plot_trajectory that only records its call (matplotlib takes about a
    second a plot: the tests of the mission's flow do not draw it; the plot's own tests and
    two mission tests do)."""
    def plot(path, bounding_box, png, **kw):
        calls.append((list(path), bounding_box, png))
        with open(png, "wb") as f:
            f.write(b"stand-in")
    return plot


class MainFixture(unittest.TestCase):
    """main() end to end with fake executables and the ROS part (supervise) replaced; the
    trajectory plot is drawn only where a test sets real_plot."""

    real_plot = False

    def setUp(self):
        self.tmp = tempfile.TemporaryDirectory()
        t = self.tmp.name
        self.root = os.path.join(t, "root")
        self.bin = os.path.join(t, "bin")
        self.path_bin = os.path.join(t, "path")
        for d in (os.path.join(self.root, "scenes"), self.bin, self.path_bin):
            os.makedirs(d)
        for name in ("church", "small"):
            with open(os.path.join(self.root, "scenes", name + ".yaml"), "w") as f:
                f.write("name: %s\nbounding_box:\n  min: [-8, -8, 0]\n  max: [8, 8, 7]\n" % name)
        write_tool(self.bin, "scene_tool", SCENE_TOOL)
        write_tool(self.bin, "poisson_mesh", POISSON.format(rc=0))
        write_tool(self.bin, "eval_model", EVAL.format(rc=0))
        # roslaunch: records its arguments and exits (the fake supervise waits for it).
        write_tool(self.path_bin, "roslaunch", 'echo "$@" > "%s/roslaunch.args"\necho launched\n'
                   % t)
        self.out = os.path.join(t, "out")

    def tearDown(self):
        self.tmp.cleanup()

    def fake_supervise(self, end_reason, flight_time_s):
        def supervise(launch, wall0, timeout_min, out, result, progress_s=30.0,
                      snapshot_min=0.0, screenshots=True):
            launch.wait()
            self.supervised = (timeout_min, out)
            self.snapshot_min = snapshot_min
            self.screenshots = screenshots
            tiny_ply(os.path.join(out, "model_surfels.ply"))
            result["save_model"] = {"success": True, "message": "saved 2 surfels"}
            result["save_octomap"] = {"success": True, "message": "saved"}
            result["end_status"] = {
                "planner": {"state": "done", "message": "no cluster left"},
                "sim": {"state": "hovering", "flight_time_s": flight_time_s,
                        "path_length_m": 384.5},
                "monitor": None}
            return end_reason, {"planner_node": 2.5}, [(10.0, 0.0, -6.0, 1.5),
                                                        (12.5, 1.0, -6.0, 1.5)]
        return supervise

    def run_main(self, argv, supervise):
        env = {"PATH": self.path_bin + os.pathsep + os.environ.get("PATH", "")}
        self.plots = []
        plot = ms.plot_trajectory if self.real_plot else plot_stand_in(self.plots)
        with mock.patch.object(ms, "ROOT", self.root), mock.patch.object(ms, "BIN", self.bin), \
                mock.patch.object(ms, "supervise", supervise), mock.patch.dict(os.environ, env), \
                mock.patch.object(ms, "plot_trajectory", plot):
            return logged(ms.main, argv)

    def check_metrics(self, end, flight_time_min, collided):
        metrics = json.loads(read(os.path.join(self.out, "metrics.json")))
        self.assertRegex(metrics.pop("started_utc"), r"^\d{8}-\d{6}$")
        wall = metrics.pop("wall_time_s")
        self.assertTrue(0.0 <= wall < 60.0, wall)
        self.assertEqual(metrics, {
            "scene": "small", "planner": "ours", "quick": True, "depth": "remode", "seed": 3,
            "camera_pitch_deg": 5.0, "slam": "ground_truth",
            "save_model": {"success": True, "message": "saved 2 surfels"},
            "save_octomap": {"success": True, "message": "saved"},
            "end_status": {
                "planner": {"state": "done", "message": "no cluster left"},
                "sim": {"state": "hovering", "flight_time_s": flight_time_min * 60.0,
                        "path_length_m": 384.5},
                "monitor": None},
            "end": end, "node_cpu_s": {"planner_node": 2.5},
            "flight_time_min": flight_time_min, "path_length_m": 384.5, "collided": collided,
            "model": dict(EVAL_METRICS, evaluated="model_mesh.ply")})
        # The order of the file's entries is part of its format.
        self.assertEqual(list(json.loads(read(os.path.join(self.out, "metrics.json")))), [
            "scene", "planner", "quick", "depth", "seed", "started_utc", "camera_pitch_deg",
            "slam", "save_model",
            "save_octomap", "end_status", "end", "wall_time_s", "node_cpu_s", "flight_time_min",
            "path_length_m", "collided", "model"])

    def args_of_eval(self):
        return read(os.path.join(self.bin, "eval_model.args")).split()

    def nothing_run(self, argv):
        def forbidden(*args, **kwargs):
            raise AssertionError("ran something")
        with mock.patch.object(ms.subprocess, "run", forbidden), \
                mock.patch.object(ms.subprocess, "Popen", forbidden):
            rc, out = self.run_main(argv, forbidden)
        self.assertEqual(os.listdir(self.root), ["scenes"])  # no results, no ground truth
        self.assertFalse(os.path.exists(self.out))
        return rc, out


class MainTest(MainFixture):
    """main(): a done, an interrupted and a collided mission; argument errors."""

    def test_done_mission(self):
        self.real_plot = True
        argv = ["--scene", "small", "--planner", "ours", "--quick", "--seed", "3",
                "--timeout-min", "5", "--results", self.out]
        rc, out = self.run_main(argv, self.fake_supervise("planner done", 750.0))
        self.assertEqual(rc, 0, out)
        self.check_metrics("planner done", 12.5, False)
        self.assertEqual(self.supervised, (5.0, self.out))
        gt = os.path.join(self.root, "results", "gt", "small")
        scene_file = os.path.join(self.root, "scenes", "small.yaml")
        self.assertEqual(read(os.path.join(self.bin, "scene_tool.args")).splitlines(), [
            "info " + scene_file, "export-gt %s %s 0.05" % (scene_file, gt)])
        launched = read(os.path.join(self.tmp.name, "roslaunch.args")).split()
        self.assertEqual(launched[0], "-p")
        self.assertEqual(launched[2:], [
            "active_mvs", "mission.launch", "scene:=small", "planner:=ours", "headless:=true",
            "depth:=remode", "seed:=3", "bbox_min:=[-8,-8,0]", "bbox_max:=[8,8,7]",
            "image_width_px:=376", "image_height_px:=240", "keyframe_interval:=5",
            "checkpoint_dir:=" + os.path.join(self.out, "checkpoints")])
        # The checkpoints served the flight: removed at its end.
        self.assertFalse(os.path.exists(os.path.join(self.out, "checkpoints")))
        self.assertEqual(read(os.path.join(self.out, "roslaunch.log")), "launched\n")
        self.assertEqual(self.args_of_eval()[:2], [os.path.join(self.out, "model_mesh.ply"), gt])
        self.assertRegex(out.splitlines()[-1], "^" + re.escape(
            "mission: small/ours: planner done; flight 12.50 min, path 384.5 m, wall ") +
            r"\d+" + re.escape(" s; accuracy 0.125 m, completeness 5/10/15 cm 20.5 / 40.25 / "
                               "60.0 %") + "$")
        self.assertFalse(os.path.exists(os.path.join(self.root, "results", "latest")))
        # The ground truth is exported once per scene.
        os.remove(os.path.join(self.out, "metrics.json"))
        rc, _ = self.run_main(argv, self.fake_supervise("planner done", 750.0))
        self.assertEqual(rc, 0)
        self.assertEqual(read(os.path.join(self.bin, "scene_tool.args")).count("export-gt"), 1)
        self.assertEqual(read(os.path.join(gt, ms.GT_VERSION_FILE)), ms.GT_VERSION + "\n")
        # ... and again when it was exported by another version of export-gt.
        with open(os.path.join(gt, ms.GT_VERSION_FILE), "w") as f:
            f.write("1\n")
        os.remove(os.path.join(self.out, "metrics.json"))
        rc, _ = self.run_main(argv, self.fake_supervise("planner done", 750.0))
        self.assertEqual(rc, 0)
        self.assertEqual(read(os.path.join(self.bin, "scene_tool.args")).count("export-gt"), 2)
        self.assertEqual(read(os.path.join(gt, ms.GT_VERSION_FILE)), ms.GT_VERSION + "\n")
        # The flown path: trajectory.csv (time from the first pose) and the plot.
        self.assertEqual(read(os.path.join(self.out, "trajectory.csv")),
                         "t_s,x_m,y_m,z_m\n0.000,0.000,-6.000,1.500\n2.500,1.000,-6.000,1.500\n")
        self.assertEqual(png_size(os.path.join(self.out, "trajectory.png")),
                         ms.TRAJECTORY_PLOT_PX)

    def test_interrupted_mission(self):
        argv = ["--scene", "small", "--planner", "ours", "--quick", "--seed", "3",
                "--results", self.out]
        rc, out = self.run_main(argv, self.fake_supervise("interrupted by SIGINT", 120.0))
        self.assertEqual(rc, 1, out)  # the model is evaluated, but the planner did not finish
        self.check_metrics("interrupted by SIGINT", 2.0, False)
        # The plot gets the path and the box that scene_tool info printed.
        self.assertEqual(self.plots, [([(10.0, 0.0, -6.0, 1.5), (12.5, 1.0, -6.0, 1.5)],
                                       ([-8.0, -8.0, 0.0], [8.0, 8.0, 7.0]),
                                       os.path.join(self.out, "trajectory.png"))])

    def test_collision(self):
        argv = ["--scene", "small", "--planner", "ours", "--quick", "--seed", "3",
                "--results", self.out]
        rc, _ = self.run_main(argv, self.fake_supervise("collision: hit the tower", 60.0))
        self.assertEqual(rc, 1)
        self.check_metrics("collision: hit the tower", 1.0, True)

    def test_unknown_scene(self):
        rc, out = self.nothing_run(["--scene", "nosuch", "--results", self.out])
        self.assertEqual(rc, 2)
        self.assertEqual(out, "mission: no scene %s (scenes/*.yaml: church, small; or give a "
                         "scene file: --scene PATH.yaml)\n"
                         % os.path.join(self.root, "scenes", "nosuch.yaml"))

    def test_unknown_planner(self):
        rc, out = self.nothing_run(["--scene", "small", "--planner", "nbvx", "--results",
                                    self.out])
        self.assertEqual(rc, 2)
        self.assertEqual(out, "mission: planner 'nbvx' does not exist; planners: circular, ours, "
                              "ours-no-cmaes, ours-explore, nbv, subcov. Nothing was run.\n")

    def test_bad_option_value(self):
        with contextlib.redirect_stderr(io.StringIO()) as err:
            with self.assertRaises(SystemExit) as cm:  # argparse's exit
                self.run_main(["--depth", "lidar"], None)
        self.assertEqual(cm.exception.code, 2)
        self.assertIn("invalid choice: 'lidar'", err.getvalue())
        self.assertEqual(os.listdir(self.root), ["scenes"])


class SceneFileTest(MainFixture):
    """--scene PATH.yaml: a scene file anywhere, checked before anything runs."""

    def scene(self, text, name="my_house.yaml"):
        path = os.path.join(self.tmp.name, "elsewhere", name)
        os.makedirs(os.path.dirname(path), exist_ok=True)
        with open(path, "w") as f:
            f.write(text)
        return path

    def test_names(self):
        self.assertFalse(ms.is_scene_path("church"))
        self.assertEqual(ms.scene_name("church"), "church")
        self.assertEqual(ms.scene_name("/a/b/my_house.yaml"), "my_house")
        self.assertEqual(ms.scene_name("barn.yml"), "barn")
        self.assertEqual(ms.scene_name("models/barn"), "barn")  # a directory part: a path
        args = ms.parse_args(["--scene", "church"])
        self.assertEqual((args.scene_name, args.scene_file), ("church", None))
        with mock.patch("os.getcwd", return_value="/work/here"):
            args = ms.parse_args(["--scene", "sub/house.yaml"])
        self.assertEqual((args.scene_name, args.scene_file), ("house", "/work/here/sub/house.yaml"))

    def test_launch_arguments_and_results_dir(self):
        path = self.scene("name: h\n")
        args = ms.parse_args(["--scene", path, "--planner", "ours", "--record"])
        self.assertEqual(ms.launch_arguments(args, "/r/out"), [
            "scene:=my_house", "planner:=ours", "headless:=true", "depth:=remode", "seed:=1",
            "scene_file:=" + path, "record:=true", "bag:=/r/out/flight.bag",
            "checkpoint_dir:=/r/out/checkpoints"])
        self.assertNotIn("checkpoint_dir:=/r/out/checkpoints", ms.launch_arguments(
            ms.parse_args(["--scene", path, "--respawn", "false"]), "/r/out"))
        self.assertEqual(ms.make_results_dir(args, self.root, "20260101-000000"),
                         os.path.join(self.root, "results", "my_house-ours-20260101-000000"))

    def test_ground_truth_dir_follows_the_file(self):
        named = ms.parse_args(["--scene", "small"])
        self.assertEqual(ms.ground_truth_dir(named, "unused", self.root),
                         os.path.join(self.root, "results", "gt", "small"))
        path = self.scene("name: h\nbounding_box: {min: [0, 0, 0], max: [1, 1, 1]}\n")
        args = ms.parse_args(["--scene", path])
        first = ms.ground_truth_dir(args, path, self.root)
        self.assertRegex(first, re.escape(os.path.join(self.root, "results", "gt", "my_house-")) +
                         "[0-9a-f]{8}$")
        self.assertEqual(ms.ground_truth_dir(args, path, self.root), first)
        self.scene("name: h\nbounding_box: {min: [0, 0, 0], max: [2, 1, 1]}\n")  # edited
        self.assertNotEqual(ms.ground_truth_dir(args, path, self.root), first)

    def rejected(self, scene_arg):
        rc, out = self.nothing_run(["--scene", scene_arg, "--results", self.out])
        self.assertEqual(rc, 2, out)
        return out

    def test_missing_file(self):
        path = os.path.join(self.tmp.name, "nowhere", "house.yaml")
        self.assertEqual(self.rejected(path),
                         "mission: no scene file %s. Nothing was run.\n" % path)

    def test_directory(self):
        path = os.path.join(self.tmp.name, "adir.yaml")
        os.makedirs(path)
        self.assertEqual(self.rejected(path),
                         "mission: scene %s is not a file. Nothing was run.\n" % path)

    def test_not_yaml(self):
        path = self.scene("name: h\nbounding_box: {min: [0, 0, 0], max: [1, 1\n")
        out = self.rejected(path)
        self.assertTrue(out.startswith("mission: scene file %s is not valid YAML: " % path), out)
        self.assertIn("line", out)  # where the parser stopped

    def test_not_a_mapping(self):
        self.assertEqual(self.rejected(self.scene("- church\n- capitol\n")),
                         "mission: scene file %s does not hold a scene: a YAML mapping "
                         "(bounding_box, start_pose, meshes, ...) was expected, it holds a list. "
                         "Nothing was run.\n" % self.scene("- church\n- capitol\n"))
        self.assertIn("it holds nothing", self.rejected(self.scene("")))

    def test_rejected_by_the_loader(self):
        path = self.scene("name: h\nbounding_box: {min: [0, 0, 0], max: [1, 1]}\n")
        env = {"FAKE_SCENE_ERROR": "bounding_box.max: must be a list of 3 numbers"}
        with mock.patch.dict(os.environ, env):
            rc, out = self.run_main(["--scene", path], None)
        self.assertEqual(rc, 2)
        self.assertEqual(out, "mission: the scene does not load: %s: bounding_box.max: must be a "
                              "list of 3 numbers. Nothing was run.\n" % path)
        self.assertEqual(os.listdir(self.root), ["scenes"])  # no results, no ground truth
        self.assertEqual(read(os.path.join(self.bin, "scene_tool.args")), "info %s\n" % path)

    def test_mission_on_a_scene_file(self):
        self.real_plot = True
        path = self.scene("name: h\nbounding_box: {min: [-8, -8, 0], max: [8, 8, 7]}\n")
        rc, out = self.run_main(["--scene", path, "--planner", "ours"],
                                self.fake_supervise("planner done", 60.0))
        self.assertEqual(rc, 0, out)
        runs = [d for d in os.listdir(os.path.join(self.root, "results"))
                if d not in ("gt", "latest")]
        self.assertEqual(len(runs), 1)
        self.assertRegex(runs[0], r"^my_house-ours-\d{8}-\d{6}$")
        out_dir = os.path.join(self.root, "results", runs[0])
        metrics = json.loads(read(os.path.join(out_dir, "metrics.json")))
        self.assertEqual((metrics["scene"], metrics["scene_file"]), ("my_house", path))
        launched = read(os.path.join(self.tmp.name, "roslaunch.args")).split()
        self.assertIn("scene:=my_house", launched)
        self.assertIn("scene_file:=" + path, launched)
        gt = os.listdir(os.path.join(self.root, "results", "gt"))
        self.assertEqual(len(gt), 1)
        self.assertRegex(gt[0], r"^my_house-[0-9a-f]{8}$")
        self.assertIn("export-gt %s %s 0.05" % (path, os.path.join(self.root, "results", "gt",
                                                                  gt[0])),
                      read(os.path.join(self.bin, "scene_tool.args")))
        self.assertEqual(png_size(os.path.join(out_dir, "trajectory.png")), ms.TRAJECTORY_PLOT_PX)


class RecordTest(MainFixture):
    """--record: the launch arguments and the "record" entry of metrics.json."""

    def test_off_by_default(self):
        self.assertFalse(ms.parse_args([]).record)
        self.assertNotIn("record:=true", ms.launch_arguments(ms.parse_args([]), "/o"))

    def test_no_bag(self):
        os.makedirs(self.out)
        self.assertEqual(ms.bag_summary(self.out, 2.0), {
            "success": False,
            "message": "no flight.bag was written (see roslaunch.log: flight_recorder)"})
        with open(os.path.join(self.out, "flight.bag.active"), "wb") as f:
            f.write(b"#ROSBAG V2.0\n")
        summary = ms.bag_summary(self.out, 2.0)
        self.assertFalse(summary["success"])
        self.assertIn("flight.bag.active was not closed", summary["message"])

    def write_bag(self, size):
        os.makedirs(self.out, exist_ok=True)
        with open(os.path.join(self.out, "flight.bag"), "wb") as f:
            f.write(b"x" * size)

    def test_summary(self):
        self.write_bag(3000000)
        counts = {"/slam/keyframe": 40, "/planner/status": 12}
        read_fake = mock.Mock(return_value=(119.96, "lz4", counts))
        self.assertEqual(ms.bag_summary(self.out, 2.0, read=read_fake), {
            "success": True, "file": "flight.bag", "size_mb": 3.0, "compression": "lz4",
            "duration_s": 120.0, "mb_per_flight_min": 1.5, "messages": counts})
        read_fake.assert_called_once_with(os.path.join(self.out, "flight.bag"))
        self.assertIsNone(ms.bag_summary(self.out, 0.0, read=read_fake)["mb_per_flight_min"])

    def test_unreadable_bag(self):
        self.write_bag(10)
        summary = ms.bag_summary(self.out, 1.0, read=mock.Mock(side_effect=ValueError("bad magic")))
        self.assertEqual(summary, {"success": False, "file": "flight.bag", "size_mb": 0.0,
                                   "message": "cannot read flight.bag: bad magic"})

    def test_mission_records(self):
        def supervise(launch, wall0, timeout_min, out, result, progress_s=30.0, snapshot_min=0.0,
                      screenshots=True):
            value = self.fake_supervise("planner done", 90.0)(launch, wall0, timeout_min, out,
                                                              result)
            with open(os.path.join(out, "flight.bag"), "wb") as f:
                f.write(b"x" * 1500000)
            return value
        fake_read = mock.Mock(return_value=(90.0, "lz4", {"/slam/keyframe": 9}))
        with mock.patch.object(ms, "read_bag", fake_read):
            rc, out = self.run_main(["--scene", "small", "--planner", "ours", "--record",
                                     "--results", self.out], supervise)
        self.assertEqual(rc, 0, out)
        launched = read(os.path.join(self.tmp.name, "roslaunch.args")).split()
        self.assertEqual(launched[-3:-1], ["record:=true",
                                           "bag:=" + os.path.join(self.out, "flight.bag")])
        metrics = json.loads(read(os.path.join(self.out, "metrics.json")))
        self.assertTrue(metrics["record"]["success"])
        self.assertEqual(metrics["record"]["mb_per_flight_min"], 1.0)  # 1.5 MB in 1.5 min
        self.assertEqual(list(metrics)[-2:], ["record", "model"])


# Fake eval_model MODEL GT --json FILE: completeness at 0.10 m = the model's vertex count (so
# that each row of completeness.csv shows which file it came from); fails for a model named
# *bad*.
EVAL_BY_COUNT = """case "$1" in *bad*) echo "eval_model: cannot read $1" >&2; exit 1;; esac
n=$(grep -a -m1 '^element vertex' "$1" | cut -d' ' -f3)
echo "{\\"accuracy_mean_m\\": 0.5, \\"model_points\\": $n, \\"completeness_5cm_pct\\": 1.0, \\"completeness_10cm_pct\\": $n, \\"completeness_15cm_pct\\": 99.0}" > "$4"
"""


def ply_of(path, count):
    """A PLY header of count vertices (what ply_vertex_count and the fake eval_model read)."""
    with open(path, "w") as f:
        f.write("ply\nformat binary_little_endian 1.0\nelement vertex %d\nproperty float x\n"
                "end_header\n" % count)


def csv_rows(path):
    import csv
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


class SnapshotTest(unittest.TestCase):
    """--snapshot-min: the saves during the flight (SurfelSnapshots, the tick of follow_mission)
    and their evaluation afterwards (evaluate_snapshots: completeness.csv)."""

    def setUp(self):
        self.tmp = tempfile.TemporaryDirectory()
        self.out = os.path.join(self.tmp.name, "out")
        self.bin = os.path.join(self.tmp.name, "bin")
        self.snap = os.path.join(self.out, "snapshots")
        os.makedirs(self.out)
        os.makedirs(self.bin)
        write_tool(self.bin, "eval_model", EVAL_BY_COUNT)

    def tearDown(self):
        self.tmp.cleanup()

    def test_a_snapshot_each_sim_minute(self):
        saved = []
        clock = {"t": 0.0}

        def call(service, path, timeout_s):
            saved.append((service, os.path.basename(path), timeout_s))
            clock["t"] += 0.25  # the save's wall time
            if len(saved) == 2:
                raise RuntimeError("service surfel/save_model unavailable")
            return types.SimpleNamespace(success=True, message="wrote 9 surfels")

        tick = ms.SurfelSnapshots(self.out, 1.0, call, clock=lambda: clock["t"])
        # 185 s passes the 120 and 180 s marks at once: one snapshot, named after the last.
        for t in (None, 0.0, 30.0, 59.9, 60.0, 61.0, 119.0, 185.0, 200.0, 240.5):
            tick(None if t is None else status("flying", flight_time_s=t, path_length_m=t / 2))
        self.assertEqual(saved, [("surfel/save_model", "surfels_000060s.ply", 20.0),
                                 ("surfel/save_model", "surfels_000180s.ply", 20.0),
                                 ("surfel/save_model", "surfels_000240s.ply", 20.0)])
        self.assertEqual(csv_rows(os.path.join(self.snap, "index.csv")), [
            {"file": "surfels_000060s.ply", "flight_time_s": "60.0", "path_length_m": "30.00",
             "save_wall_s": "0.250", "success": "1", "message": "wrote 9 surfels"},
            {"file": "surfels_000180s.ply", "flight_time_s": "185.0", "path_length_m": "92.50",
             "save_wall_s": "0.250", "success": "0",
             "message": "service surfel/save_model unavailable"},
            {"file": "surfels_000240s.ply", "flight_time_s": "240.5", "path_length_m": "120.25",
             "save_wall_s": "0.250", "success": "1", "message": "wrote 9 surfels"}])

    def test_half_minute_interval_and_off(self):
        saved = []
        tick = ms.SurfelSnapshots(self.out, 0.5, lambda s, p, t: saved.append(
            os.path.basename(p)) or types.SimpleNamespace(success=True, message=""))
        for t in (29.0, 30.0, 45.0, 60.0):
            tick(status("flying", flight_time_s=t))
        self.assertEqual(saved, ["surfels_000030s.ply", "surfels_000060s.ply"])
        self.assertIsNone(ms.start_snapshots(self.out, 0.0, None))

    def test_an_earlier_missions_snapshots_are_cleared(self):
        os.makedirs(self.snap)
        for name in ("surfels_000060s.ply", "surfels_000060s.json", "end.json", "notes.txt"):
            ply_of(os.path.join(self.snap, name), 1)
        ms.SurfelSnapshots(self.out, 1.0, None)
        self.assertEqual(sorted(os.listdir(self.snap)), ["index.csv", "notes.txt"])

    def write_index(self, rows):
        with open(os.path.join(self.snap, "index.csv"), "w") as f:
            f.write("file,flight_time_s,path_length_m,save_wall_s,success,message\n")
            for name, t, count, ok in rows:
                f.write("%s,%.1f,%.2f,0.5,%d,msg\n" % (name, t, t / 3, ok))
                if ok and count is not None:
                    ply_of(os.path.join(self.snap, name), count)

    def evaluate(self, keep=False):
        result = {"snapshot_min": 1.0, "end_status": {"sim": {
            "flight_time_s": 150.0, "path_length_m": 61.0}}}
        entry, out = logged(ms.evaluate_snapshots, self.out, "/gt/small", self.bin, result,
                            keep=keep)
        return entry, csv_rows(os.path.join(self.out, "completeness.csv"))

    def test_evaluated_after_the_flight(self):
        os.makedirs(self.snap)
        # Written out of order; one save failed; the final model has 7 surfels.
        self.write_index([("surfels_000120s.ply", 120.0, 5, 1), ("surfels_000060s.ply", 60.0, 3, 1),
                          ("surfels_000180s.ply", 180.0, None, 0)])
        ply_of(os.path.join(self.out, "model_surfels.ply"), 7)
        entry, rows = self.evaluate()
        self.assertEqual([(r["flight_time_s"], r["surfels"], r["completeness_10cm_pct"],
                           r["model"]) for r in rows], [
            ("60.0", "3", "3", "snapshots/surfels_000060s.ply"),
            ("120.0", "5", "5", "snapshots/surfels_000120s.ply"),
            ("150.0", "7", "7", "model_surfels.ply")])
        self.assertEqual(rows[0]["flight_time_min"], "1.000")
        self.assertEqual(rows[0]["path_length_m"], "20.00")
        self.assertEqual(rows[2]["path_length_m"], "61.00")
        self.assertEqual(rows[0]["accuracy_mean_m"], "0.5")
        # The snapshots' PLYs are deleted once evaluated, their metrics kept; the model stays.
        self.assertEqual(sorted(os.listdir(self.snap)), [
            "end.json", "index.csv", "surfels_000060s.json", "surfels_000120s.json"])
        self.assertTrue(os.path.isfile(os.path.join(self.out, "model_surfels.ply")))
        eval_wall = entry.pop("eval_wall_s")
        self.assertGreaterEqual(eval_wall, 0.0)
        self.assertEqual(entry, {"interval_min": 1.0, "taken": 2, "failed_saves": 1,
                                 "evaluated": 3, "failed_evaluations": 0,
                                 "save_wall_s_mean": 0.5, "save_wall_s_max": 0.5,
                                 "csv": "completeness.csv", "kept": False})

    def test_kept_and_failed_evaluations(self):
        os.makedirs(self.snap)
        self.write_index([("surfels_000060s.ply", 60.0, 3, 1), ("bad_000120s.ply", 120.0, 4, 1),
                          ("surfels_000180s.ply", 180.0, None, 1)])  # saved, then lost
        entry, rows = self.evaluate(keep=True)
        self.assertEqual([r["model"] for r in rows], ["snapshots/surfels_000060s.ply"])
        self.assertTrue(os.path.isfile(os.path.join(self.snap, "surfels_000060s.ply")))
        self.assertEqual((entry["taken"], entry["evaluated"], entry["failed_evaluations"],
                          entry["kept"]), (3, 1, 2, True))

    def test_no_snapshot_taken(self):
        entry, rows = self.evaluate()
        self.assertEqual(rows, [])
        self.assertEqual((entry["taken"], entry["evaluated"], entry["save_wall_s_mean"]),
                         (0, 0, None))

    def test_follow_mission_ticks_while_flying(self):
        seen = []
        watcher = types.SimpleNamespace(lock=threading.Lock(), planner=None, sim=None,
                                        monitor=None)
        clock = {"t": 0.0}

        def sleep(s):
            clock["t"] += s
            watcher.sim = status("flying", flight_time_s=clock["t"])
            watcher.planner = status("done" if clock["t"] >= 3.0 else "exploring")

        logged(ms.follow_mission, watcher, types.SimpleNamespace(poll=lambda: None),
               ms.SignalLatch(), 0.0, 100.0, ENDS, clock=lambda: clock["t"], sleep=sleep,
               tick=lambda sim: seen.append(sim and sim.flight_time_s))
        self.assertEqual(seen, [None, 1.0, 2.0])  # not after the end

    def test_argument(self):
        self.assertEqual(ms.parse_args([]).snapshot_min, 0.0)
        self.assertEqual(ms.parse_args(["--snapshot-min", "0.5"]).snapshot_min, 0.5)
        for bad in ("-1", "x", "inf"):
            with contextlib.redirect_stderr(io.StringIO()), self.assertRaises(SystemExit):
                ms.parse_args(["--snapshot-min", bad])


class SceneInfoTest(unittest.TestCase):
    TEXT = ("scene small: 7 meshes, 32 triangles (14 target), 7 textures\n"
            "bounding_box min [-8.00 -8.00 0.00] max [8.00 8.00 7.00]\n"
            "target_box   min [-3.00 -2.00 0.00] max [3.00 2.00 5.50]\n"
            "start        [0.00 -6.00 1.50]\n")

    def test_parse(self):
        self.assertEqual(ms.parse_scene_info(self.TEXT), {
            "bounding_box": ([-8.0, -8.0, 0.0], [8.0, 8.0, 7.0]),
            "target_box": ([-3.0, -2.0, 0.0], [3.0, 2.0, 5.5]), "start": [0.0, -6.0, 1.5]})

    def test_missing_box(self):
        with self.assertRaisesRegex(ValueError, "no target_box line"):
            ms.parse_scene_info(self.TEXT.replace("target_box", "targetbox"))
        with self.assertRaisesRegex(ValueError, "no bounding_box and no target_box line"):
            ms.parse_scene_info("scene x\n")


class TrajectoryPlotTest(unittest.TestCase):
    """trajectory.png: its size, and that the path (colours of the time scale) and the target's
    footprint (its grey) are drawn."""

    def setUp(self):
        self.tmp = tempfile.TemporaryDirectory()
        import numpy as np
        self.np = np
        a = np.linspace(0.0, 2.0 * np.pi, 200)
        # 10 minutes around a 6 x 4 m house, climbing from 1.5 to 4 m
        self.path = [(600.0 * i / 199, 6.0 * np.cos(v), 5.0 * np.sin(v), 1.5 + 2.5 * i / 199)
                     for i, v in enumerate(a)]
        gt = os.path.join(self.tmp.name, "gt")
        os.makedirs(gt)
        # a box 6 x 4 x 5 m: its 4 walls as 8 triangles
        c = [(-3, -2, 0), (3, -2, 0), (3, 2, 0), (-3, 2, 0),
             (-3, -2, 5), (3, -2, 5), (3, 2, 5), (-3, 2, 5)]
        walls = [(0, 1, 5), (0, 5, 4), (1, 2, 6), (1, 6, 5), (2, 3, 7), (2, 7, 6), (3, 0, 4),
                 (3, 4, 7), (4, 5, 6), (4, 6, 7)]
        write_mesh_ply(os.path.join(gt, "target_mesh.ply"), c, walls)
        self.gt = gt
        self.box = ([-8.0, -8.0, 0.0], [8.0, 8.0, 7.0])

    def tearDown(self):
        self.tmp.cleanup()

    def pixels(self, path, target):
        """(coloured pixels, target-grey pixels) of the plot."""
        from matplotlib import image
        png = os.path.join(self.tmp.name, "t.png")
        ms.plot_trajectory(path, self.box, png, target=target, title="small / circular")
        self.assertEqual(png_size(png), ms.TRAJECTORY_PLOT_PX)
        rgb = image.imread(png)[:, :, :3]
        self.assertEqual(rgb.shape, (ms.TRAJECTORY_PLOT_PX[1], ms.TRAJECTORY_PLOT_PX[0], 3))
        coloured = int(((rgb.max(axis=2) - rgb.min(axis=2)) > 0.3).sum())
        grey = int((self.np.abs(rgb - 0.72).max(axis=2) < 0.02).sum())
        return coloured, grey

    def test_mesh_read(self):
        tris = ms.target_triangles(self.gt)
        self.assertEqual(tris.shape, (10, 3, 3))
        self.assertEqual(tris[0].tolist(), [[-3, -2, 0], [3, -2, 0], [3, -2, 5]])
        self.assertIsNone(ms.target_triangles(os.path.join(self.tmp.name, "nothing")))
        quad = os.path.join(self.tmp.name, "quad")
        os.makedirs(quad)
        write_mesh_ply(os.path.join(quad, "target_mesh.ply"), [(0, 0, 0)] * 4, [(0, 1, 2, 3)])
        with self.assertRaisesRegex(ValueError, "only triangle faces"):
            ms.target_triangles(quad)
        write_mesh_ply(os.path.join(quad, "target_mesh.ply"), [(0, 0, 0)] * 3, [(0, 1, 3)])
        with self.assertRaisesRegex(ValueError, "a vertex that does not exist"):
            ms.target_triangles(quad)

    def test_time_axis(self):
        t, unit = ms.flight_time_axis([10.0, 70.0, 130.0])  # 2 minutes: still seconds
        self.assertEqual((t.tolist(), unit), ([0.0, 60.0, 120.0], "s"))
        t, unit = ms.flight_time_axis([10.0, 70.0, 190.0])
        self.assertEqual((t.tolist(), unit), ([0.0, 1.0, 3.0], "min"))
        self.assertEqual(ms.flight_time_axis([])[1], "s")

    def test_path_and_target_drawn(self):
        target = ms.target_triangles(self.gt)
        coloured, grey = self.pixels(self.path, target)
        coloured_no_path, grey_no_target = self.pixels([], None)
        # The colour bar is coloured in both; the path adds thousands of pixels in two views.
        self.assertGreater(coloured - coloured_no_path, 3000, (coloured, coloured_no_path))
        # The footprint: 6 x 4 m on top, 6 x 5 m from the side, at about 30 px per m.
        self.assertGreater(grey, 20000)
        self.assertLess(grey_no_target, 1500)  # the legend's patch

    def test_box_when_no_mesh(self):
        _, grey = self.pixels(self.path[:1], None)
        png = os.path.join(self.tmp.name, "b.png")
        ms.plot_trajectory(self.path, self.box, png, target_box=([-3, -2, 0], [3, 2, 5]))
        from matplotlib import image
        rgb = image.imread(png)[:, :, :3]
        boxed = int((self.np.abs(rgb - 0.72).max(axis=2) < 0.02).sum())
        self.assertGreater(boxed, 20000)
        self.assertLess(grey, 1500)


class FakeRos:
    """Stand-ins for rospy, rosgraph and the messages, for supervise() and Watcher: the master
    is up once the fake roslaunch has started, each subscriber gets its topic's message at once
    (ground_truth/odometry: three poses), the save services write their file. send_signal:
    raised at this process once the supervisor's handler is installed (as Ctrl-C would)."""

    def __init__(self, planner_state, sim_state="hovering", sim_message="", send_signal=None):
        self.calls = []
        self.master_file = None  # the master is up once this file exists
        self.status = {
            "planner/status": status(planner_state, "no cluster left"),
            "sim/status": status(sim_state, sim_message, flight_time_s=750.0, path_length_m=384.5),
            "monitor/status": status("ok", "all nodes alive"),
            "depth/ack": types.SimpleNamespace(data=41),
            "surfel/received": types.SimpleNamespace(data=42)}
        self.send_signal = send_signal
        self.finished = threading.Event()  # set when main() has returned: no signal after it

    def modules(self):
        rospy = types.ModuleType("rospy")
        rospy.init_node = lambda name, **kw: self.calls.append(("init_node", name, kw))
        rospy.Subscriber = self.subscriber
        rospy.wait_for_service = lambda name, timeout: self.calls.append(("wait", name, timeout))
        rospy.ServiceProxy = self.service
        rosgraph = types.ModuleType("rosgraph")
        rosgraph.Master = lambda name: types.SimpleNamespace(
            is_online=lambda: os.path.exists(self.master_file))
        pkg, msg, srv = (types.ModuleType(n) for n in ("active_mvs", "active_mvs.msg",
                                                       "active_mvs.srv"))
        msg.MissionStatus = types.SimpleNamespace(STATE_DONE="done", STATE_FAILED="failed")
        srv.SaveModel = "SaveModel"
        nav, nav_msg = types.ModuleType("nav_msgs"), types.ModuleType("nav_msgs.msg")
        nav_msg.Odometry = "Odometry"
        std, std_srv = types.ModuleType("std_srvs"), types.ModuleType("std_srvs.srv")
        std_srv.Trigger = "Trigger"
        std_msgs, std_msg = types.ModuleType("std_msgs"), types.ModuleType("std_msgs.msg")
        std_msg.UInt32 = "UInt32"
        return {"rospy": rospy, "rosgraph": rosgraph, "active_mvs": pkg, "active_mvs.msg": msg,
                "active_mvs.srv": srv, "nav_msgs": nav, "nav_msgs.msg": nav_msg,
                "std_srvs": std, "std_srvs.srv": std_srv, "std_msgs": std_msgs,
                "std_msgs.msg": std_msg}

    def subscriber(self, topic, _type, cb, queue_size=None):
        if topic == "ground_truth/odometry":
            for t, x, y, z in ((5.0, 0.0, -6.0, 1.5), (5.5, 0.0, -6.0, 1.6),
                               (7.0, 1.0, -6.0, 1.5)):
                p = types.SimpleNamespace(x=x, y=y, z=z)
                stamp = types.SimpleNamespace(to_sec=lambda t=t: t)
                cb(types.SimpleNamespace(header=types.SimpleNamespace(stamp=stamp),
                                         pose=types.SimpleNamespace(
                                             pose=types.SimpleNamespace(position=p))))
        else:
            cb(self.status[topic])
        if topic == "planner/status" and self.send_signal is not None:
            threading.Thread(target=self.signal_when_handled, daemon=True).start()

    def signal_when_handled(self):
        while not isinstance(signal.getsignal(self.send_signal), ms.SignalLatch):
            if self.finished.wait(0.01):
                return
        os.kill(os.getpid(), self.send_signal)

    def service(self, name, _type):
        def call(path=None):
            if name == "depth/flush":
                self.calls.append(("call", name))
                return types.SimpleNamespace(
                    success=True, message="published 0 pending depth maps; 42 depth maps in all")
            self.calls.append(("call", name, path))
            if name == "surfel/save_model":
                tiny_ply(path)
                return types.SimpleNamespace(success=True, message="saved 2 surfels")
            with open(path, "w") as f:
                f.write("octomap")
            return types.SimpleNamespace(success=True, message="saved")
        return call


@contextlib.contextmanager
def fake_modules(modules):
    """modules in sys.modules for a while (what was imported meanwhile stays: mock.patch.dict
    would drop numpy and cv2 again, and numpy warns when it is imported twice)."""
    saved = {name: sys.modules.get(name) for name in modules}
    sys.modules.update(modules)
    try:
        yield
    finally:
        for name, module in saved.items():
            if module is None:
                del sys.modules[name]
            else:
                sys.modules[name] = module


# Fake roslaunch: records its arguments (then its "master" is up), runs until SIGINT (exit 0)
# or, with FAKE_LAUNCH_RC, exits with it at once (a required node died).
ROSLAUNCH = """#!/usr/bin/python3
import os, signal, sys, time
signal.signal(signal.SIGINT, lambda *a: sys.exit(0))
with open(os.path.join(os.path.dirname(sys.argv[0]), "roslaunch.args"), "w") as f:
    f.write(" ".join(sys.argv[1:]))
print("launched", flush=True)
if os.environ.get("FAKE_LAUNCH_RC"):
    sys.exit(int(os.environ["FAKE_LAUNCH_RC"]))
time.sleep(60)
sys.exit(5)
"""


# Fake scripts/screenshot: records its arguments and whether the fake roslaunch in
# {launch_dir} still runs, writes model.png, prints two lines and exits with {rc}.
SHOT_TOOL = """out="$2"
mkdir -p "$out"
state="launch stopped"
if pgrep -f "{launch_dir}/roslaunch -p" > /dev/null; then state="launch running"; fi
echo "$@" "$state" > "$out/args"
printf 'PNG' > "$out/model.png"
echo "screenshot: Xvfb on :7 (1280x800)"
echo "screenshot: {saved}"
exit {rc}
"""


class TakeScreenshotsTest(unittest.TestCase):
    """take_screenshots(): scripts/screenshot's outcome in metrics.json and the log, its
    failures never raised, a hung one killed with what it started."""

    def setUp(self):
        self.tmp = tempfile.TemporaryDirectory()
        self.addCleanup(self.tmp.cleanup)
        self.out = self.tmp.name
        self.path = [(3.0, 0.0, -6.0, 1.5), (4.0, 1.0, -6.0, 1.5)]

    def tool(self, script):
        write_tool(self.out, "fake_screenshot", script)
        return os.path.join(self.out, "fake_screenshot")

    def test_saved(self):
        program = self.tool(SHOT_TOOL.format(rc=0, saved="5 of 5 views saved in x",
                                             launch_dir="/nonexistent"))
        entry, out = logged(ms.take_screenshots, self.out, self.path, program)
        self.assertEqual(entry, {"success": True, "message": "5 of 5 views saved in x",
                                 "files": ["model.png"]})
        # Each line it printed goes to the mission's log; the last is the entry's message.
        self.assertIn("mission: screenshot: Xvfb on :7 (1280x800)\n"
                      "mission: screenshots: 5 of 5 views saved in x\n", out)
        # The path it draws was written for it.
        self.assertEqual(read(os.path.join(self.out, "trajectory.csv")),
                         "t_s,x_m,y_m,z_m\n0.000,0.000,-6.000,1.500\n1.000,1.000,-6.000,1.500\n")

    def test_some_views_missing(self):
        program = self.tool(SHOT_TOOL.format(
            rc=1, saved="4 of 5 views saved in x; planner missing: nobody publishes "
                        "planner/markers", launch_dir="/nonexistent"))
        entry, out = logged(ms.take_screenshots, self.out, self.path, program)
        self.assertFalse(entry["success"])
        self.assertEqual(entry["files"], ["model.png"])
        self.assertIn("mission: screenshots missing: 4 of 5 views saved in x; planner missing: "
                      "nobody publishes planner/markers\n", out)

    def test_rviz_or_xvfb_failing_is_logged_not_raised(self):
        program = self.tool('echo "screenshot: no screenshots: Xvfb failed to start: it '
                            'exited (1)"\nexit 2\n')
        entry, out = logged(ms.take_screenshots, self.out, self.path, program)
        self.assertEqual(entry, {"success": False, "files": [],
                                 "message": "no screenshots: Xvfb failed to start: it exited (1)"})
        self.assertIn("mission: screenshots missing: no screenshots: Xvfb failed to start", out)

    def test_no_program(self):
        entry, out = logged(ms.take_screenshots, self.out, self.path,
                            os.path.join(self.out, "none"))
        self.assertFalse(entry["success"])
        self.assertIn("none", entry["message"])
        self.assertIn("mission: screenshots missing: ", out)

    def test_silent_failure(self):
        entry, _ = logged(ms.take_screenshots, self.out, self.path, self.tool("exit 3\n"))
        self.assertEqual(entry["message"], "scripts/screenshot exited 3, saying nothing")

    def test_a_hung_screenshot_is_killed_with_its_children(self):
        # It starts a child (as it starts Xvfb and rviz) and hangs.
        pid_file = os.path.join(self.out, "child.pid")
        program = self.tool('sleep 60 &\necho $! > "%s"\necho "screenshot: Xvfb on :7"\n'
                            'wait\n' % pid_file)
        entry, out = logged(ms.take_screenshots, self.out, self.path, program, limit_s=2.0)
        self.assertFalse(entry["success"])
        self.assertEqual(entry["message"], "still running after 2 s: killed")
        with open(pid_file) as f:
            child = int(f.read())
        for _ in range(50):  # reaped by init once killed
            if not alive(child):
                break
            time.sleep(0.1)
        self.assertFalse(alive(child))


class MissionWithFakeRosTest(unittest.TestCase):
    """main() with supervise() itself: the ROS modules faked, a fake roslaunch that runs until
    the supervisor stops it, fake poisson_mesh / eval_model / scene_tool."""

    def setUp(self):
        self.tmp = tempfile.TemporaryDirectory()
        t = self.tmp.name
        self.root = os.path.join(t, "root")
        self.bin = os.path.join(t, "bin")
        self.path_bin = os.path.join(t, "path")
        for d in (os.path.join(self.root, "scenes"), self.bin, self.path_bin):
            os.makedirs(d)
        with open(os.path.join(self.root, "scenes", "small.yaml"), "w") as f:
            f.write("name: small\nbounding_box:\n  min: [-8, -8, 0]\n  max: [8, 8, 7]\n")
        write_tool(self.bin, "scene_tool", SCENE_TOOL)
        write_tool(self.bin, "poisson_mesh", POISSON.format(rc=0))
        write_tool(self.bin, "eval_model", EVAL.format(rc=0))
        path = os.path.join(self.path_bin, "roslaunch")
        with open(path, "w") as f:
            f.write(ROSLAUNCH)
        os.chmod(path, 0o755)
        self.out = os.path.join(t, "out")
        self.handlers = {s: signal.getsignal(s) for s in (signal.SIGINT, signal.SIGTERM)}

    def tearDown(self):
        for s, h in self.handlers.items():  # supervise() installs its own
            signal.signal(s, h)
        self.tmp.cleanup()

    def fly(self, ros, launch_rc="", master_up=True, extra=()):
        ros.master_file = os.path.join(self.path_bin, "roslaunch.args" if master_up else "none")
        env = {"PATH": self.path_bin + os.pathsep + os.environ.get("PATH", ""),
               "FAKE_LAUNCH_RC": launch_rc}
        # A short limit, so that a broken end condition fails the test instead of hanging it.
        argv = ["--scene", "small", "--planner", "ours", "--results", self.out,
                "--timeout-min", "0.25"] + list(extra)
        self.plots = []
        # scripts/screenshot: a stand-in that says whether the launch still ran (SHOT_TOOL).
        screenshot = os.path.join(self.bin, "screenshot")
        write_tool(self.bin, "screenshot", SHOT_TOOL.format(
            rc=0, saved="1 of 1 views saved", launch_dir=self.path_bin))
        with mock.patch.object(ms, "ROOT", self.root), mock.patch.object(ms, "BIN", self.bin), \
                fake_modules(ros.modules()), mock.patch.dict(os.environ, env), \
                mock.patch.object(ms, "plot_trajectory", plot_stand_in(self.plots)), \
                mock.patch.object(ms, "SCREENSHOT", screenshot), \
                mock.patch.object(ms, "HOLD_WAIT_S", 0.3):
            try:
                rc, out = logged(ms.main, argv)
            finally:
                ros.finished.set()
        metrics = json.loads(read(os.path.join(self.out, "metrics.json")))
        return rc, out, metrics

    def check(self, metrics, end, collided, sim_state="hovering", sim_message=""):
        self.assertEqual(metrics["end"], end)
        self.assertEqual(metrics["collided"], collided)
        self.assertEqual(metrics["node_cpu_s"], {})  # the fake roslaunch has no children
        self.assertEqual(metrics["flight_time_min"], 12.5)
        self.assertEqual(metrics["path_length_m"], 384.5)
        model_hash = ms.file_sha256(os.path.join(self.out, "model_surfels.ply"))
        self.assertRegex(model_hash, "^[0-9a-f]{64}$")
        self.assertEqual(metrics["save_model"],
                         {"success": True, "message": "saved 2 surfels", "sha256": model_hash})
        self.assertEqual(metrics["save_octomap"], {"success": True, "message": "saved",
                                                   "sha256": hashlib.sha256(b"octomap").hexdigest()})
        self.assertEqual(metrics["end_status"]["sim"], {
            "state": sim_state, "flight_time_s": 750.0, "path_length_m": 384.5, "keyframes": 0,
            "surfels": 0, "explored_fraction": 0.0, "message": sim_message})
        self.assertEqual(metrics["end_status"]["monitor"]["message"], "all nodes alive")
        self.assertEqual(metrics["model"], dict(EVAL_METRICS, evaluated="model_mesh.ply"))
        # The last depth/ack before the flush: where a replay of the flight stops.
        self.assertEqual(metrics["flush_after_keyframe_id"], 41)
        self.assertEqual(metrics["keyframes"], ms.keyframe_record({41}, 41))
        # Saved once surfel_node had every depth map depth_node published.
        self.assertEqual(metrics["depth_flush"]["published"], 42)
        self.assertEqual(metrics["depth_flush"]["surfel_received"], 42)

    def test_no_screenshots_when_asked(self):
        ros = FakeRos("done")
        rc, out, metrics = self.fly(ros, extra=["--screenshots", "false"])
        self.assertEqual(rc, 0, out)
        self.check(metrics, "planner done", False)
        self.assertEqual(metrics["screenshots"],
                         {"success": False, "message": "not taken (--screenshots false)"})
        self.assertFalse(os.path.exists(os.path.join(self.out, "screenshots")))

    def test_done(self):
        ros = FakeRos("done")
        rc, out, metrics = self.fly(ros)
        self.assertEqual(rc, 0, out)
        self.check(metrics, "planner done", False)
        self.assertEqual(metrics["end_status"]["planner"]["state"], "done")
        self.assertIn("mission: end: planner done\n", out)
        self.assertEqual(ros.calls, [
            ("init_node", "mission_supervisor", {"anonymous": True, "disable_signals": True}),
            ("wait", "depth/flush", 10.0),
            ("call", "depth/flush"),
            ("wait", "surfel/save_model", 20.0),
            ("call", "surfel/save_model", os.path.join(self.out, "model_surfels.ply")),
            ("wait", "octomap/save", 10.0),
            ("call", "octomap/save", os.path.join(self.out, "octomap.bt"))])
        self.assertEqual(read(os.path.join(self.out, "roslaunch.log")), "launched\n")
        # The screenshots were taken before the launch was stopped, the path drawn.
        self.assertEqual(metrics["screenshots"], {
            "success": True, "message": "1 of 1 views saved", "files": ["model.png"]})
        self.assertEqual(read(os.path.join(self.out, "screenshots", "args")).split(), [
            "--out", os.path.join(self.out, "screenshots"),
            "--path", os.path.join(self.out, "trajectory.csv"), "launch", "running"])
        self.assertIn("mission: screenshots: 1 of 1 views saved\n", out)
        self.assertEqual(read(os.path.join(self.out, "octomap.bt")), "octomap")
        # The watcher keeps a pose every 0.2 m with its sim time: the second is 0.1 m away.
        self.assertEqual(read(os.path.join(self.out, "trajectory.csv")),
                         "t_s,x_m,y_m,z_m\n0.000,0.000,-6.000,1.500\n2.000,1.000,-6.000,1.500\n")

    def test_snapshots(self):
        ros = FakeRos("exploring")
        service = ros.service

        def done_after_a_snapshot(name, _type):  # the planner ends once a snapshot was saved
            call = service(name, _type)

            def snapshot_then_done(path=None):
                if path and os.sep + "snapshots" + os.sep in path:
                    ros.status["planner/status"].state = "done"
                return call(path)
            return snapshot_then_done
        ros.service = done_after_a_snapshot
        rc, out, metrics = self.fly(ros, extra=["--snapshot-min", "1"])
        self.assertEqual(rc, 0, out)
        self.assertEqual(metrics["end"], "planner done")
        self.assertEqual(metrics["snapshot_min"], 1.0)
        # sim/status says 750 s from the start: the 720 s mark, saved before the end's save.
        snap = os.path.join(self.out, "snapshots", "surfels_000720s.ply")
        saves = [c for c in ros.calls if c[:2] == ("call", "surfel/save_model")]
        self.assertEqual(saves[0], ("call", "surfel/save_model", snap))
        self.assertEqual(len(saves), 2)
        self.assertFalse(os.path.exists(snap))  # evaluated, then deleted
        self.assertEqual((metrics["snapshots"]["taken"], metrics["snapshots"]["evaluated"]),
                         (1, 2))
        with open(os.path.join(self.out, "completeness.csv")) as f:
            lines = f.read().splitlines()
        self.assertEqual(lines[0], ",".join(ms.COMPLETENESS_FIELDS))
        self.assertEqual(lines[1:], [
            "750.0,12.500,384.50,2,,0.125,20.5,40.25,60.0,snapshots/surfels_000720s.ply",
            "750.0,12.500,384.50,2,,0.125,20.5,40.25,60.0,model_surfels.ply"])

    def test_planner_failed(self):
        rc, out, metrics = self.fly(FakeRos("failed"))
        self.assertEqual(rc, 1, out)  # evaluated, but the planner did not finish
        self.check(metrics, "planner failed", False)

    def test_interrupted_by_sigint(self):
        rc, out, metrics = self.fly(FakeRos("exploring", send_signal=signal.SIGINT))
        self.assertEqual(rc, 1, out)  # saved and evaluated, but the planner did not finish
        self.check(metrics, "interrupted by SIGINT", False)
        self.assertIn("mission: SIGINT: ending the flight, saving what was built (again to "
                      "abort)\n", out)

    def test_sigterm(self):
        rc, _, metrics = self.fly(FakeRos("exploring", send_signal=signal.SIGTERM))
        self.assertEqual(rc, 1)
        self.assertEqual(metrics["end"], "interrupted by SIGTERM")

    def test_collision(self):
        rc, _, metrics = self.fly(FakeRos("done", "failed", "collision at (1.0, 2.0, 3.0)"))
        self.assertEqual(rc, 1)
        self.check(metrics, "collision: collision at (1.0, 2.0, 3.0)", True, "failed",
                   "collision at (1.0, 2.0, 3.0)")

    def test_required_node_died(self):
        ros = FakeRos("exploring")
        ms_supervise = ms.supervise

        def supervise(launch, *args, **kwargs):
            launch.wait()  # the fake roslaunch exits with FAKE_LAUNCH_RC at once
            return ms_supervise(launch, *args, **kwargs)

        with mock.patch.object(ms, "supervise", supervise):
            rc, _, metrics = self.fly(ros, launch_rc="3")
        self.assertEqual(rc, 1)
        self.assertEqual(metrics["end"],
                         "roslaunch exited (3): a required node died, see roslaunch.log")
        # The services are still asked (they fail for real when the nodes are gone).
        self.assertEqual(metrics["save_model"]["success"], True)

    def test_master_never_up(self):
        rc, out, metrics = self.fly(FakeRos("done"), launch_rc="1", master_up=False)
        self.assertEqual(rc, 1)
        metrics.pop("started_utc")
        metrics.pop("wall_time_s")
        self.assertEqual(metrics, {
            "scene": "small", "planner": "ours", "quick": False, "depth": "remode", "seed": 1,
            "camera_pitch_deg": 5.0, "slam": "ground_truth",
            "end": "supervisor error: the ROS master did not come up (see roslaunch.log)",
            "node_cpu_s": {}, "flight_time_min": 0.0, "path_length_m": 0.0, "collided": False})
        self.assertIn("mission: no model was saved: nothing to evaluate\n", out)


if __name__ == "__main__":
    if any(a.startswith("--gtest_output=xml:") for a in sys.argv):
        import rosunit  # make test: JUnit XML for catkin_test_results
        rosunit.unitrun("active_mvs", "mission_supervisor", "__main__")
    else:
        unittest.main(verbosity=2)
