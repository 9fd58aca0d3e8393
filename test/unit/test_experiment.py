#!/usr/bin/python3
"""Unit test of scripts/experiment.py without ROS (no roscore, no build): the mission command
lines (--list, accepted by scripts/mission's own parser), the state of a results folder and
what is flown again, Table I's mean and standard deviation from fake metrics.json folders, the
time-left estimate, the -j pool with a stand-in mission command (a small script that writes a
metrics.json: two at a time with -j 2, one with -j 1, resumed, a failed one flown again, a
signal passed on), and the two plots.

  /usr/bin/python3 test/unit/test_experiment.py      (make test runs it through rosunit)
"""
import contextlib
import csv
import io
import json
import os
import re
import signal
import sys
import tempfile
import threading
import time
import unittest

REPO = os.path.normpath(os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", ".."))
sys.path.insert(0, os.path.join(REPO, "scripts"))
import experiment as ex  # noqa: E402
import mission_supervisor as ms  # noqa: E402

# The stand-in for scripts/mission: reads the mission's arguments with the supervisor's own
# parser, appends "start|end <results> <time>" to $STAND_IN_LOG, sleeps $STAND_IN_S, writes
# metrics.json (and trajectory.csv, completeness.csv) as a mission does: figures from the seed,
# a collision for a seed listed in $STAND_IN_FAIL (exit 1). SIGINT: "interrupted by SIGINT".
STAND_IN = r"""
import json, os, signal, sys, time
sys.path.insert(0, os.path.join(%(repo)r, "scripts"))
import mission_supervisor as ms
args = ms.parse_args(sys.argv[1:])
log = os.environ["STAND_IN_LOG"]
def note(what):
    with open(log, "a") as f:
        f.write("%%s %%s %%.3f\n" %% (what, args.results, time.time()))
stopped = []
signal.signal(signal.SIGINT, lambda *a: stopped.append("SIGINT"))
note("start")
deadline = time.time() + float(os.environ.get("STAND_IN_S", "0.3"))
while time.time() < deadline and not stopped:
    time.sleep(0.02)
fail = str(args.seed) in os.environ.get("STAND_IN_FAIL", "").split(",")
end = ("interrupted by SIGINT" if stopped else "collision: stand-in" if fail else
       "planner done")
os.makedirs(args.results, exist_ok=True)
m = {"scene": args.scene_name, "planner": args.planner, "quick": args.quick,
     "depth": args.depth, "seed": args.seed, "end": end, "wall_time_s": 0.3,
     "flight_time_min": 10.0 + args.seed, "path_length_m": 100.0 * args.seed,
     "model": {"accuracy_mean_m": 0.1, "completeness_5cm_pct": 20.0 + args.seed,
               "completeness_10cm_pct": 40.0 + args.seed, "completeness_15cm_pct": 60.0}}
if args.image_size:
    m["image_size_px"] = list(args.image_size)
with open(os.path.join(args.results, "trajectory.csv"), "w") as f:
    f.write("t_s,x_m,y_m,z_m\n0.0,0.0,-6.0,1.5\n60.0,4.0,-2.0,2.0\n120.0,0.0,6.0,3.0\n")
with open(os.path.join(args.results, "completeness.csv"), "w") as f:
    f.write(",".join(ms.COMPLETENESS_FIELDS) + "\n")
    for minute in (1, 2):
        f.write("%%.1f,%%.3f,10,5,5,0.1,%%d,%%d,%%d,snapshots/s.ply\n" %% (
            60.0 * minute, minute, 10 * minute, 20 * minute, 30 * minute))
with open(os.path.join(args.results, "metrics.json"), "w") as f:
    json.dump(m, f)
note("end")
sys.exit(0 if end == "planner done" else 1)
"""


def logged(fn, *args, **kwargs):
    """(fn's return value, what it printed on stdout)."""
    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        value = fn(*args, **kwargs)
    return value, buf.getvalue()


def read(path):
    with open(path) as f:
        return f.read()


def write_metrics(folder, scene="church", planner="circular", seed=1, end="planner done",
                  model=True, **figures):
    """A results folder with a metrics.json as scripts/mission writes it."""
    os.makedirs(folder, exist_ok=True)
    m = {"scene": scene, "planner": planner, "quick": False, "depth": "remode", "seed": seed,
         "end": end, "wall_time_s": figures.pop("wall_time_s", 1000.0)}
    m.update(figures)
    if model:
        m["model"] = {"accuracy_mean_m": 0.1, "completeness_5cm_pct": 20.0,
                      "completeness_10cm_pct": 40.0, "completeness_15cm_pct": 60.0}
        m["model"].update(model if isinstance(model, dict) else {})
    with open(os.path.join(folder, "metrics.json"), "w") as f:
        json.dump(m, f)


class TmpDir(unittest.TestCase):
    def setUp(self):
        self.tmp = tempfile.TemporaryDirectory()
        self.out = os.path.join(os.path.realpath(self.tmp.name), "exp")

    def tearDown(self):
        self.tmp.cleanup()

    def args(self, *argv):
        return ex.parse_args(["--out", self.out] + list(argv))


class CommandListTest(TmpDir):
    def test_missions_seeds_and_folders(self):
        args = self.args("--trials", "3", "--seed-base", "7")
        ms_list = ex.missions(args)
        self.assertEqual(len(ms_list), 2 * 2 * 3)
        self.assertEqual([(m.scene, m.planner, m.trial, m.seed, m.name) for m in ms_list[:4]], [
            ("church", "circular", 1, 7, "church-circular-trial1"),
            ("church", "circular", 2, 8, "church-circular-trial2"),
            ("church", "circular", 3, 9, "church-circular-trial3"),
            ("church", "ours", 1, 7, "church-ours-trial1")])
        self.assertEqual(ms_list[-1].folder, os.path.join(self.out, "capitol-ours-trial3"))
        self.assertEqual(len(set(m.folder for m in ms_list)), len(ms_list))

    def test_list_prints_one_mission_per_line(self):
        rc, out = logged(ex.main, ["--out", self.out, "--scenes", "small,capitol",
                                   "--planners", "ours", "--trials", "2", "--list"])
        self.assertEqual(rc, 0)
        self.assertEqual(out.splitlines(), [
            "scripts/mission --scene %s --planner ours --seed %d --results %s "
            "--timeout-min 180 --snapshot-min 1" % (
                scene, seed, os.path.join(self.out, "%s-ours-trial%d" % (scene, seed)))
            for scene in ("small", "capitol") for seed in (1, 2)])
        self.assertFalse(os.path.exists(self.out))  # --list writes nothing

    def test_options_reach_the_mission(self):
        args = self.args("--scenes", "small", "--planners", "circular", "--trials", "1",
                         "--depth", "ground_truth", "--quick", "--image-size", "188x120",
                         "--timeout-min", "30", "--snapshot-min", "0.5", "--keep-snapshots",
                         "--mission-cmd", "srun -n1 scripts/mission")
        (m,) = ex.missions(args)
        self.assertEqual(m.name, "small-circular-gtdepth-trial1")
        argv = ex.mission_argv(m, args)
        self.assertEqual(argv[:3], ["srun", "-n1", "scripts/mission"])
        # scripts/mission's own parser reads every option as meant.
        mission = ms.parse_args(argv[3:])
        self.assertEqual((mission.scene, mission.planner, mission.seed, mission.results,
                          mission.depth, mission.quick, mission.image_size,
                          mission.timeout_min, mission.snapshot_min, mission.keep_snapshots),
                         ("small", "circular", 1, m.folder, "ground_truth", True, (188, 120),
                          30.0, 0.5, True))

    def test_a_folder_inside_the_repository_is_named_from_its_root(self):
        cwd = os.getcwd()
        os.chdir(self.tmp.name)  # the default --out is in the repository, from anywhere
        try:
            args = ex.parse_args(["--trials", "1", "--scenes", "small", "--planners", "ours"])
        finally:
            os.chdir(cwd)
        (m,) = ex.missions(args)
        self.assertEqual(m.folder, os.path.join(ex.ROOT, "results", "experiment",
                                                "small-ours-trial1"))
        self.assertIn("--results results/experiment/small-ours-trial1 ",
                      ex.mission_line(m, args))

    def test_list_leaves_out_finished_missions(self):
        write_metrics(os.path.join(self.out, "small-ours-trial1"), "small", "ours", 1)
        write_metrics(os.path.join(self.out, "small-ours-trial2"), "small", "ours", 2,
                      end="collision: the roof")
        os.makedirs(os.path.join(self.out, "small-ours-trial3"))  # partial
        base = ["--out", self.out, "--scenes", "small", "--planners", "ours", "--trials", "4",
                "--list"]

        def trials(extra):
            rc, out = logged(ex.main, base + extra)
            self.assertEqual(rc, 0)
            return [int(re.search(r"--seed (\d+)", line).group(1)) for line in out.splitlines()]
        self.assertEqual(trials([]), [2, 3, 4])
        self.assertEqual(trials(["--keep-failed"]), [3, 4])
        self.assertEqual(trials(["--all"]), [1, 2, 3, 4])

    def test_list_says_when_a_ground_truth_is_missing(self):
        gt = os.path.join(self.tmp.name, "gt")
        self.assertFalse(ex.gt_current(gt))
        os.makedirs(gt)
        with open(os.path.join(gt, "target_points.ply"), "w") as f:
            f.write("ply\n")
        with open(os.path.join(gt, ms.GT_VERSION_FILE), "w") as f:
            f.write("1 rendered depth\n")  # an older export
        self.assertFalse(ex.gt_current(gt))
        with open(os.path.join(gt, ms.GT_VERSION_FILE), "w") as f:
            f.write(ms.GT_VERSION + "\n")
        self.assertTrue(ex.gt_current(gt))
        # A scene file of its own has not been exported: a note on stderr, the list on stdout.
        barn = os.path.join(self.tmp.name, "barn.yaml")
        with open(barn, "w") as f:
            f.write("name: barn\n")
        err = io.StringIO()
        with contextlib.redirect_stderr(err):
            rc, out = logged(ex.main, ["--out", self.out, "--scenes", barn, "--planners", "ours",
                                       "--trials", "1", "--list"])
        self.assertEqual(rc, 0)
        self.assertEqual(out.splitlines(), [
            "scripts/mission --scene %s --planner ours --seed 1 --results %s "
            "--timeout-min 180 --snapshot-min 1" % (barn, os.path.join(self.out,
                                                                       "barn-ours-trial1"))])
        self.assertIn("no current ground truth of barn: run scripts/experiment --prepare",
                      err.getvalue())

    def test_bad_arguments(self):
        for argv, why in (
                (["--planners", "nbvx"], "planner 'nbvx' does not exist"),
                (["--scenes", "atlantis"], "no scene atlantis"),
                (["--scenes", "small,small"], "two scenes are named small"),
                (["--scenes", "/no/such/barn.yaml"], "no scene file /no/such/barn.yaml")):
            rc, out = logged(ex.main, ["--out", self.out] + argv)
            self.assertEqual(rc, 2, argv)
            self.assertIn(why, out)
            self.assertIn("nothing was run", out)
        for argv in (["--trials", "0"], ["-j", "x"], ["--all"], ["--scenes", "a,,b"]):
            with contextlib.redirect_stderr(io.StringIO()), self.assertRaises(SystemExit):
                ex.parse_args(argv)


class StateTest(TmpDir):
    def state(self, **kw):
        args = self.args("--scenes", "small", "--planners", "ours", "--trials", "1")
        (m,) = ex.missions(args)
        if kw.pop("make", True):
            write_metrics(m.folder, "small", "ours", **kw)
        return ex.mission_state(m, args), m

    def test_states(self):
        (state, _), m = self.state(make=False)
        self.assertEqual(state, "missing")
        os.makedirs(m.folder)
        self.assertEqual(ex.mission_state(m, self.args("--scenes", "small", "--planners",
                                                       "ours", "--trials", "1")),
                         ("partial", "no metrics.json"))
        with open(os.path.join(m.folder, "metrics.json"), "w") as f:
            f.write('{"scene": "small", "plan')  # cut short
        self.assertEqual(ex.mission_state(m, self.args("--scenes", "small", "--planners",
                                                       "ours", "--trials", "1")),
                         ("partial", "metrics.json does not parse"))
        self.assertEqual(self.state()[0], ("done", "planner done"))
        self.assertEqual(self.state(end="timeout")[0], ("failed", "timeout"))
        self.assertEqual(self.state(model=False)[0],
                         ("failed", "planner done, but the model was not evaluated"))
        self.assertEqual(self.state(model={"completeness_10cm_pct": None})[0][0], "failed")
        self.assertEqual(self.state(seed=3)[0],
                         ("conflict", "holds another mission: seed 3 (not 1)"))

    def test_what_is_flown(self):
        self.assertEqual([s for s in ("missing", "partial", "failed", "done", "conflict")
                          if ex.to_fly(s, keep_failed=False)], ["missing", "partial", "failed"])
        self.assertEqual([s for s in ("missing", "partial", "failed", "done", "conflict")
                          if ex.to_fly(s, keep_failed=True)], ["missing", "partial"])


class TableTest(TmpDir):
    def test_mean_sd(self):
        self.assertEqual(ex.mean_sd([2.0]), (2.0, None))
        mean, sd = ex.mean_sd([1.0, 2.0, 3.0, 4.0])
        self.assertAlmostEqual(mean, 2.5)
        self.assertAlmostEqual(sd, 1.2909944, places=6)  # sample sd, n - 1
        self.assertEqual(ex.cell([1.0, 2.0, 3.0, 4.0], 2), "2.50 ± 1.29")
        self.assertEqual(ex.cell([0.25], 3), "0.250")
        self.assertEqual(ex.cell([None], 1), "-")

    def test_table_from_metrics_folders(self):
        args = self.args("--trials", "3")
        figures = [(12.0, 380.0, 0.30, 18.0, 33.0, 47.0), (13.0, 390.0, 0.40, 20.0, 35.0, 49.0),
                   (14.0, 400.0, 0.50, 22.0, 37.0, 51.0)]
        for trial, f in enumerate(figures, 1):
            write_metrics(os.path.join(self.out, "church-circular-trial%d" % trial), seed=trial,
                          flight_time_min=f[0], path_length_m=f[1], model={
                              "accuracy_mean_m": f[2], "completeness_5cm_pct": f[3],
                              "completeness_10cm_pct": f[4], "completeness_15cm_pct": f[5]})
        write_metrics(os.path.join(self.out, "church-ours-trial1"), planner="ours",
                      flight_time_min=20.0, path_length_m=500.0)
        write_metrics(os.path.join(self.out, "church-ours-trial2"), planner="ours", seed=2,
                      end="collision: hit the tower", flight_time_min=3.0, path_length_m=50.0)
        groups = ex.collect(ex.missions(args), args)
        text = ex.table_markdown(groups, args, when="2026-12-17 08:00")
        rows = [line for line in text.splitlines() if line.startswith("| ")]
        self.assertEqual(rows[0], "| Scenario | Method | Source | Trials | Time (min) | Path "
                         "length (m) | Error (m) | Comp. 0.05 m (%) | Comp. 0.10 m (%) | Comp. "
                         "0.15 m (%) |")
        self.assertEqual(rows[1], "| Scenario 1 (church) | Circular | paper | 5 | 12.68 | 239.6 "
                         "| 0.1596 | 29.33 | 52.77 | 66.64 |")
        self.assertEqual(rows[2], "|  |  | **measured** | 3 of 3 | 13.00 ± 1.00 | 390.0 ± 10.0 | "
                         "0.4000 ± 0.1000 | 20.00 ± 2.00 | 35.00 ± 2.00 | 49.00 ± 2.00 |")
        self.assertEqual(rows[3][:31], "|  | NBV | paper | 5 | 29.60 | ")
        self.assertEqual(rows[4], "|  |  | measured | not run |  |  |  |  |  |  |")
        # Ours: the collided trial is left out of the means (a single trial: no sd).
        self.assertEqual(rows[8], "|  |  | **measured** | 1 of 3 | 20.00 | 500.0 | 0.1000 | "
                         "20.00 | 40.00 | 60.00 |")
        self.assertEqual(rows[9][:53], "| Scenario 2 (capitol) | Circular | paper | 5 | 15.60")
        self.assertEqual(rows[10], "|  |  | **measured** | 0 of 3 | - | - | - | - | - | - |")
        self.assertIn("- church / ours trial 2: collision: hit the tower\n", text)
        self.assertIn("- church / ours: 1 trial not flown or not finished yet\n", text)
        self.assertIn("- capitol / circular: 3 trials not flown or not finished yet\n", text)
        self.assertIn("depth remode, images 752x480, seeds 1-3", text)

    def test_a_scene_of_our_own_has_no_paper_rows(self):
        args = self.args("--scenes", "small", "--planners", "ours", "--trials", "1")
        write_metrics(os.path.join(self.out, "small-ours-trial1"), "small", "ours",
                      flight_time_min=2.5, path_length_m=60.0)
        rows = ex.table_rows(ex.collect(ex.missions(args), args), args.scenes, args.planners)
        self.assertEqual(rows, [["small", "Ours", "**measured**", "1 of 1", "2.50", "60.0",
                                 "0.1000", "20.00", "40.00", "60.00"]])


class TimeLeftTest(unittest.TestCase):
    def mission(self, scene, planner):
        return ex.Mission(scene, planner, 1, 1, "%s-%s" % (scene, planner), "/nowhere")

    def test_estimates(self):
        walls = {("church", "circular"): [100.0, 300.0], ("church", "ours"): [1000.0]}
        self.assertEqual(ex.estimate_s(self.mission("church", "circular"), walls), 200.0)
        self.assertEqual(ex.estimate_s(self.mission("church", "nbv"), walls), 1400.0 / 3)
        self.assertEqual(ex.estimate_s(self.mission("capitol", "ours"), walls), 1400.0 / 3)
        self.assertIsNone(ex.estimate_s(self.mission("church", "ours"), {}))

    def test_two_slots(self):
        walls = {("church", "circular"): [100.0]}
        m = self.mission("church", "circular")
        # Running: 70 s left. Pending: three of 100 s on two slots: 70+100, 100+100.
        self.assertEqual(ex.time_left_s([m, m, m], [(m, 30.0)], walls, 2), 200.0)
        self.assertEqual(ex.time_left_s([m, m, m], [(m, 30.0)], walls, 1), 370.0)
        # A mission over its estimate still has 5 % of it to go.
        self.assertEqual(ex.time_left_s([], [(m, 500.0)], walls, 2), 5.0)
        self.assertIsNone(ex.time_left_s([m], [], {}, 2))
        self.assertEqual(ex.time_left_s([], [], {}, 2), 0.0)
        self.assertEqual(ex.duration(40), "40 s")
        self.assertEqual(ex.duration(7 * 60 + 10), "7 min")
        self.assertEqual(ex.duration(2 * 3600 + 5 * 60), "2 h 05 min")


class PoolTest(TmpDir):
    """main() flying with the stand-in mission command."""

    def setUp(self):
        super().setUp()
        self.stand_in = os.path.join(self.tmp.name, "stand_in.py")
        with open(self.stand_in, "w") as f:
            f.write(STAND_IN % {"repo": REPO})
        self.log = os.path.join(self.tmp.name, "stand_in.log")
        self.env = {"STAND_IN_LOG": self.log, "STAND_IN_S": "0.6", "STAND_IN_FAIL": ""}
        self.saved_env = {k: os.environ.get(k) for k in self.env}

    def tearDown(self):
        for k, v in self.saved_env.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v
        super().tearDown()

    def fly(self, *extra, **env):
        os.environ.update(self.env, **env)
        argv = ["--out", self.out, "--scenes", "small", "--planners", "circular,ours",
                "--trials", "2", "--mission-cmd", "/usr/bin/python3 " + self.stand_in,
                "--snapshot-min", "1"] + list(extra)
        return logged(ex.main, argv)

    def runs(self):
        """[(results folder name, start, end)] of every stand-in run so far."""
        if not os.path.exists(self.log):
            return []
        starts, spans = {}, []
        with open(self.log) as f:
            for line in f:
                what, folder, t = line.split()
                if what == "start":
                    starts[folder] = float(t)
                else:
                    spans.append((os.path.basename(folder), starts.pop(folder), float(t)))
        return spans

    def most_at_once(self):
        events = sorted([(s, 1) for _, s, _ in self.runs()] + [(e, -1) for _, _, e in self.runs()])
        at_once, most = 0, 0
        for _, d in events:
            at_once += d
            most = max(most, at_once)
        return most

    def test_two_at_a_time_then_resumed(self):
        # 1.5 s a mission: long enough for the second to start before the first ends, even on
        # a loaded machine.
        rc, out = self.fly("-j", "2", STAND_IN_S="1.5")
        self.assertEqual(rc, 0, out)
        self.assertEqual(sorted(r[0] for r in self.runs()), [
            "small-circular-trial1", "small-circular-trial2", "small-ours-trial1",
            "small-ours-trial2"])
        self.assertEqual(self.most_at_once(), 2)
        starts = [line for line in out.splitlines() if "] small-" in line and "[start" in line]
        ends = [line for line in out.splitlines() if "[done" in line]
        self.assertEqual(len(starts), 4)
        self.assertEqual(len(ends), 4)
        self.assertRegex(starts[0], r"^experiment: \[start 1/4\] small-circular-trial1 \(seed 1"
                                    r"\), 1 running, time left unknown; log .*small-circular-"
                                    r"trial1/mission.log$")
        # The third starts when one has finished: an estimate.
        self.assertRegex(starts[2], r"\[start 3/4\] .* [12] running, about \d+ s left; log ")
        # From the first end on there is a wall time to estimate from; the last end says
        # nothing is left.
        self.assertRegex(ends[0], r"\[done 1/4\] small-\w+-trial\d: exit 0 after \d+ s wall: "
                                  r"planner done; flight 1\d\.0 min, \d00 m, completeness "
                                  r"4\d\.0 % at 0.10 m; 2 to start, 1 running, about \d+ s left$")
        self.assertTrue(ends[-1].endswith("0 to start, 0 running, nothing left"), ends[-1])
        table = read(os.path.join(self.out, "table.md"))
        self.assertIn("| small | Circular | **measured** | 2 of 2 | 11.50 ± 0.71 | "
                      "150.0 ± 70.7 |",
                      table)
        self.assertTrue(os.path.isfile(os.path.join(self.out, "completeness_over_time.png")))
        self.assertTrue(os.path.isfile(os.path.join(self.out, "trajectories.png")))
        # Again: everything is finished, nothing is flown.
        rc, out = self.fly("-j", "2")
        self.assertEqual(rc, 0, out)
        self.assertEqual(len(self.runs()), 4)
        self.assertIn("experiment: 4 missions, 4 finished, 0 to fly", out)

    def test_one_at_a_time(self):
        rc, out = self.fly("-j", "1", STAND_IN_S="0.2")
        self.assertEqual(rc, 0, out)
        self.assertEqual(len(self.runs()), 4)
        self.assertEqual(self.most_at_once(), 1)

    def test_a_failed_mission_is_flown_again(self):
        rc, out = self.fly("-j", "2", STAND_IN_FAIL="2", STAND_IN_S="0.2")
        self.assertEqual(rc, 1, out)  # two trials collided
        self.assertEqual(len(re.findall(r"\[FAILED \d/4\] small-\w+-trial2: exit 1 after .*"
                                        r"collision: stand-in", out)), 2)
        table = read(os.path.join(self.out, "table.md"))
        self.assertIn("| small | Circular | **measured** | 1 of 2 |", table)
        self.assertIn("- small / ours trial 2: collision: stand-in", table)
        # --keep-failed: the collisions stand, nothing is flown.
        rc, out = self.fly("-j", "2", "--keep-failed")
        self.assertEqual(len(self.runs()), 4)
        # A partial folder (a mission killed before its metrics.json) is flown too.
        partial = os.path.join(self.out, "small-ours-trial1")
        os.remove(os.path.join(partial, "metrics.json"))
        rc, out = self.fly("-j", "2", STAND_IN_S="0.2")
        self.assertEqual(rc, 0, out)
        self.assertEqual(sorted(r[0] for r in self.runs()[4:]), [
            "small-circular-trial2", "small-ours-trial1", "small-ours-trial2"])
        moved = sorted(os.listdir(os.path.join(self.out, "failed")))
        self.assertEqual(len(moved), 3)
        self.assertTrue(all(re.match(r"small-\w+-trial\d-\d{8}-\d{6}$", n) for n in moved))
        kept = [n for n in moved if n.startswith("small-ours-trial2")][0]
        self.assertEqual(ex.read_metrics(os.path.join(self.out, "failed", kept))["end"],
                         "collision: stand-in")
        self.assertIn("|  | Ours | **measured** | 2 of 2 |",
                      read(os.path.join(self.out, "table.md")))

    def test_another_sweep_in_the_folder_is_refused(self):
        write_metrics(os.path.join(self.out, "small-ours-trial1"), "small", "ours", 1)
        rc, out = self.fly("--quick")
        self.assertEqual(rc, 2)
        self.assertIn("holds another mission: quick False (not True)", out)
        self.assertEqual(self.runs(), [])

    def test_a_command_that_does_not_start(self):
        os.environ.update(self.env)
        rc, out = logged(ex.main, ["--out", self.out, "--scenes", "small", "--planners", "ours",
                                   "--trials", "2", "--mission-cmd", "/no/such/mission"])
        self.assertEqual(rc, 1)
        self.assertEqual(len(re.findall(r"\[FAILED \d/2\] small-ours-trial\d: cannot start "
                                        r"/no/such/mission", out)), 2)
        self.assertIn("- small / ours: 2 trials not flown or not finished yet", out + read(
            os.path.join(self.out, "table.md")))

    def test_one_experiment_per_folder(self):
        with ex.experiment_lock(self.out):
            rc, out = self.fly()
        self.assertEqual(rc, 2)
        self.assertIn("another scripts/experiment flies into %s. Nothing was run" % self.out, out)
        self.assertEqual(self.runs(), [])

    def test_a_signal_is_passed_on(self):
        def interrupt():  # once the first two missions have started
            deadline = time.time() + 10.0
            while (read(self.log) if os.path.exists(self.log) else "").count("\n") < 2:
                if time.time() > deadline:
                    return
                time.sleep(0.02)
            os.kill(os.getpid(), signal.SIGINT)
        threading.Thread(target=interrupt, daemon=True).start()
        handlers = {s: signal.getsignal(s) for s in (signal.SIGINT, signal.SIGTERM)}
        rc, out = self.fly("-j", "2", STAND_IN_S="20")
        self.assertEqual({s: signal.getsignal(s) for s in handlers}, handlers)  # restored
        self.assertEqual(rc, 130, out)
        runs = self.runs()
        self.assertEqual(len(runs), 2)  # the other two were never started
        self.assertTrue(all(end - start < 10.0 for _, start, end in runs))
        self.assertIn("experiment: SIGINT: no more missions are started; passed on to the 2 "
                      "running", out)
        for name, _, _ in runs:
            self.assertEqual(ex.read_metrics(os.path.join(self.out, name))["end"],
                             "interrupted by SIGINT")


class PlotTest(TmpDir):
    def make_trials(self, args):
        for i, m in enumerate(ex.missions(args)):
            write_metrics(m.folder, m.scene, m.planner, m.seed, flight_time_min=2.0 + i,
                          path_length_m=50.0)
            with open(os.path.join(m.folder, "trajectory.csv"), "w") as f:
                f.write("t_s,x_m,y_m,z_m\n0,0,-6,1.5\n60,%d,0,2\n120,0,6,3\n" % (2 + i))
            if m.trial == 1:
                with open(os.path.join(m.folder, "completeness.csv"), "w") as f:
                    w = csv.writer(f)
                    w.writerow(ms.COMPLETENESS_FIELDS)
                    w.writerow([60, 1, 20, 5, 5, 0.1, 10, 20, 30, "snapshots/a.ply"])
                    w.writerow([120, 2, 40, 9, 9, 0.1, 15, 30, 45, "model_surfels.ply"])

    def test_plots(self):
        from matplotlib import image
        args = self.args("--scenes", "small,church", "--planners", "circular,ours",
                         "--trials", "2")
        self.make_trials(args)
        ms_list = ex.missions(args)
        png = os.path.join(self.tmp.name, "c.png")
        self.assertEqual(ex.plot_completeness(ms_list, args, png), 4)  # trial 1 of each
        img = image.imread(png)
        self.assertEqual(img.shape[:2], (2 * 380, 3 * 500))
        self.assertGreater(len({tuple(p) for p in img.reshape(-1, img.shape[2])[::97]}), 10)

        def geometry(scene):
            return ([-8.0, -8.0, 0.0], [8.0, 8.0, 7.0]), ([-3, -3, 0], [3, 3, 4]), None
        png = os.path.join(self.tmp.name, "t.png")
        self.assertEqual(ex.plot_trajectories(ms_list, args, png, geometry=geometry), 4)
        self.assertTrue(os.path.getsize(png) > 10000)
        best = ex.best_trial(ms_list)
        self.assertEqual(set(best), {("small", "circular"), ("small", "ours"),
                                     ("church", "circular"), ("church", "ours")})

    def test_best_trial(self):
        args = self.args("--scenes", "small", "--planners", "ours", "--trials", "3")
        for m, c10, end in zip(ex.missions(args), (50.0, 70.0, 90.0),
                               ("planner done", "planner done", "collision: wall")):
            write_metrics(m.folder, "small", "ours", m.seed, end=end,
                          model={"completeness_10cm_pct": c10})
            with open(os.path.join(m.folder, "trajectory.csv"), "w") as f:
                f.write("t_s,x_m,y_m,z_m\n0,0,0,1\n")
        # The collided trial is not the best, however complete.
        self.assertEqual(ex.best_trial(ex.missions(args))[("small", "ours")].trial, 2)


if __name__ == "__main__":
    if any(a.startswith("--gtest_output=xml:") for a in sys.argv):
        import rosunit  # make test: JUnit XML for catkin_test_results
        rosunit.unitrun("active_mvs", "experiment", "__main__")
    else:
        unittest.main(verbosity=2)
