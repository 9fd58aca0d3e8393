"""The experiment behind scripts/experiment (run it through that script, which sets up the
environment): the paper's Table I, every planner on every scene, several trials each.

Each trial is one scripts/mission command line with its own results folder and seed:

  <out>/<scene>-<planner>[-gtdepth]-trial<k>/   (out: results/experiment by default)
  scripts/mission --scene S --planner P --seed <seed base + k - 1> --results <that folder>
                  --snapshot-min 1 [--depth D] [--quick] [--image-size WxH] ...

`--list` prints those lines (the missions still to fly; with --all every one), one per line,
to be run from the repository root by any scheduler (GNU parallel, a Slurm job array): they
write the same results layout as the local pool. Without --list the missions are flown here,
up to -j at a time, each on its own ROS master (scripts/mission picks a free port). A mission
whose folder holds a complete metrics.json (the planner done, the model evaluated) is not
flown again; a failed one (metrics.json with another end) or a partial one (a folder without
metrics.json: killed, or still running elsewhere) is moved to <out>/failed/ and flown again.
After the missions (and with --table-only alone) it writes

  <out>/table.md                    Table I: per scene and planner the mean and standard
                                    deviation of our finished trials beside the paper's rows
  <out>/completeness_over_time.png  completeness at 5 / 10 / 15 cm over the flight time, per
                                    scene and planner, from each trial's completeness.csv
  <out>/trajectories.png            the flown paths side by side (top views), per scene and
                                    planner, the best trial by completeness at 0.10 m

The pieces (the mission list, the state of a folder, the pool, the table, the plots) are
functions without ROS, tested by test/unit/test_experiment.py with a stand-in mission command.
"""
import argparse
import contextlib
import csv
import datetime
import fcntl
import json
import math
import os
import shlex
import signal
import subprocess
import sys
import time
from collections import namedtuple

ROOT = os.path.dirname(os.path.dirname(os.path.realpath(__file__)))
sys.path.insert(0, os.path.join(ROOT, "scripts"))
import mission_supervisor as ms  # noqa: E402

DEFAULT_OUT = os.path.join("results", "experiment")
MISSION = os.path.join("scripts", "mission")

# Table I of the paper (Song, Kim & Jo, ICRA 2020, section VI; /work/shared/PAPER.md): the
# average of five executions per scenario and method, no standard deviation published.
# Scenario 1 is the church, scenario 2 the capitol. Values: time (min), path length (m),
# mean error (m), completeness within 0.05, 0.10, 0.15 m (%).
PAPER_TABLE = {
    "church": {"circular": (12.68, 239.6, 0.1596, 29.33, 52.77, 66.64),
               "nbv": (29.60, 643.8, 0.0987, 53.06, 71.97, 82.19),
               "subcov": (28.72, 654.5, 0.0805, 57.45, 73.98, 82.71),
               "ours": (18.37, 383.1, 0.0746, 56.85, 72.35, 84.46)},
    "capitol": {"circular": (15.60, 290.3, 0.1560, 30.10, 46.20, 59.70),
                "nbv": (43.12, 891.6, 0.1273, 48.38, 65.77, 77.67),
                "subcov": (46.65, 1016.5, 0.0961, 52.24, 69.60, 82.92),
                "ours": (29.64, 498.2, 0.0736, 62.51, 80.07, 86.75)},
}
PAPER_SCENARIO = {"church": "Scenario 1 (church)", "capitol": "Scenario 2 (capitol)"}
PAPER_PLANNERS = ["circular", "nbv", "subcov", "ours"]
PLANNER_LABEL = {"circular": "Circular", "nbv": "NBV", "subcov": "Sub-Cov", "ours": "Ours"}

# The columns of Table I: (header, how to read a trial's metrics.json, decimals).
COLUMNS = [
    ("Time (min)", lambda m: m.get("flight_time_min"), 2),
    ("Path length (m)", lambda m: m.get("path_length_m"), 1),
    ("Error (m)", lambda m: m.get("model", {}).get("accuracy_mean_m"), 4),
    ("Comp. 0.05 m (%)", lambda m: m.get("model", {}).get("completeness_5cm_pct"), 2),
    ("Comp. 0.10 m (%)", lambda m: m.get("model", {}).get("completeness_10cm_pct"), 2),
    ("Comp. 0.15 m (%)", lambda m: m.get("model", {}).get("completeness_15cm_pct"), 2),
]
THRESHOLDS_CM = (5, 10, 15)

Mission = namedtuple("Mission", "scene planner trial seed name folder")


def log(msg):
    print("experiment: " + msg, flush=True)


def csv_list(text):
    """argparse type of --scenes / --planners: a comma-separated list without empty items."""
    items = [t.strip() for t in text.split(",")]
    if not items or any(not t for t in items):
        raise argparse.ArgumentTypeError("'%s' is not a comma-separated list of names" % text)
    return items


# argparse type of --trials and -j: an integer >= 1.
positive_int = ms.number_reader(int, 1, inclusive=True)


def parse_args(argv=None):
    """The command line of scripts/experiment (argv without the program name)."""
    ap = argparse.ArgumentParser(
        prog="scripts/experiment",
        description="The paper's experiment (Table I): every planner on every scene, several "
                    "trials, each one scripts/mission; resumable; writes <out>/table.md and "
                    "the plots. See docs/experiment.md.")
    ap.add_argument("--scenes", type=csv_list, default=["church", "capitol"],
                    help="scenes under scenes/ or scene files PATH.yaml (default church,capitol)")
    ap.add_argument("--planners", type=csv_list, default=["circular", "ours"],
                    help="planners (default circular,ours; planner_node has %s)" %
                         ", ".join(ms.PLANNERS))
    ap.add_argument("--trials", type=positive_int, default=5, help="trials per scene and "
                    "planner (default 5, as the paper)")
    ap.add_argument("--seed-base", type=int, default=1, metavar="S",
                    help="trial k flies with --seed S+k-1 (default 1: trial 1 is the default "
                         "mission)")
    ap.add_argument("-j", "--jobs", type=positive_int, default=1, metavar="N",
                    help="missions flown at once (default 1; each mission uses about 2 cores)")
    ap.add_argument("--out", default=None,
                    help="the experiment's folder: one results folder per mission, table.md, "
                         "plots (default results/experiment in the repository)")
    ap.add_argument("--list", action="store_true",
                    help="print the mission command lines still to fly, one per line (run "
                         "them from the repository root), and exit")
    ap.add_argument("--all", action="store_true", help="with --list: every mission, finished "
                    "ones included")
    ap.add_argument("--dry-run", action="store_true",
                    help="say what each mission's folder holds and what would be flown; fly "
                         "nothing, write nothing")
    ap.add_argument("--table-only", action="store_true",
                    help="fly nothing: write table.md and the plots from the folders there are")
    ap.add_argument("--prepare", action="store_true",
                    help="export the scenes' ground truths (what parallel missions of one scene "
                         "would otherwise all export at once) and exit; for --list sweeps")
    ap.add_argument("--keep-failed", action="store_true",
                    help="do not fly again a mission that ended otherwise than 'planner done' "
                         "(a collision is deterministic: it happens again); not in the table")
    ap.add_argument("--depth", default="remode", choices=["remode", "ground_truth"],
                    help="the missions' depth maps (folders of ground_truth missions are named "
                         "-gtdepth)")
    ap.add_argument("--quick", action="store_true", help="the missions' --quick (376x240)")
    ap.add_argument("--image-size", type=ms.image_size, default=None, metavar="WxH",
                    help="the missions' --image-size")
    ap.add_argument("--timeout-min", type=float, default=180.0,
                    help="each mission's wall-clock limit (default 180)")
    ap.add_argument("--snapshot-min", type=ms.non_negative_minutes, default=1.0, metavar="M",
                    help="a surfel snapshot every M sim minutes for the completeness curves "
                         "(default 1; 0: none)")
    ap.add_argument("--keep-snapshots", action="store_true",
                    help="the missions' --keep-snapshots (the snapshot PLYs stay)")
    ap.add_argument("--mission-cmd", default=MISSION, metavar="CMD",
                    help="the command that flies one mission (default scripts/mission; the "
                         "arguments above are appended)")
    args = ap.parse_args(argv)
    if args.all and not args.list:
        ap.error("--all goes with --list")
    # From the caller's directory, as scripts/mission reads them; the missions run from the
    # repository root and are given the paths from there (absolute outside it).
    args.out = os.path.realpath(args.out or os.path.join(ROOT, DEFAULT_OUT))
    args.scenes = [os.path.abspath(s) if ms.is_scene_path(s) else s for s in args.scenes]
    return args


def shown(path, root=ROOT):
    """path as a mission's command line names it: from the repository root if it is inside,
    else absolute."""
    rel = os.path.relpath(os.path.realpath(path), os.path.realpath(root))
    return path if rel == os.pardir or rel.startswith(os.pardir + os.sep) else rel


def check_args(args, root=ROOT):
    """What is wrong with args (a list of lines; empty if nothing): unknown planners, missing
    scenes, one scene name given twice."""
    problems = []
    for p in args.planners:
        if p not in ms.PLANNERS:
            problems.append("planner '%s' does not exist; planners: %s" % (
                p, ", ".join(ms.PLANNERS)))
    names = []
    for s in args.scenes:
        if ms.is_scene_path(s):
            if not os.path.isfile(s):
                problems.append("no scene file %s" % s)
        elif not os.path.isfile(os.path.join(root, "scenes", s + ".yaml")):
            problems.append("no scene %s (scenes/%s.yaml)" % (s, s))
        names.append(ms.scene_name(s))
    for n in sorted(set(n for n in names if names.count(n) > 1)):
        problems.append("two scenes are named %s (results are filed by name)" % n)
    if len(set(args.planners)) != len(args.planners):
        problems.append("a planner is given twice")
    return problems


def mission_name(scene, planner, depth, trial):
    """The results folder's name of one trial."""
    return "%s-%s%s-trial%d" % (ms.scene_name(scene), planner,
                                "-gtdepth" if depth == "ground_truth" else "", trial)


def missions(args):
    """Every mission of the experiment, by scene, planner, trial: its seed and folder."""
    out = []
    for scene in args.scenes:
        for planner in args.planners:
            for trial in range(1, args.trials + 1):
                name = mission_name(scene, planner, args.depth, trial)
                out.append(Mission(scene, planner, trial, args.seed_base + trial - 1, name,
                                   os.path.join(args.out, name)))
    return out


def mission_argv(m, args):
    """The command line that flies mission m (run from the repository root)."""
    argv = shlex.split(args.mission_cmd) + [
        "--scene", m.scene, "--planner", m.planner, "--seed", str(m.seed),
        "--results", shown(m.folder), "--timeout-min", "%g" % args.timeout_min,
        "--snapshot-min", "%g" % args.snapshot_min]
    if args.depth != "remode":
        argv += ["--depth", args.depth]
    if args.quick:
        argv.append("--quick")
    if args.image_size is not None:
        argv += ["--image-size", "%dx%d" % args.image_size]
    if args.keep_snapshots:
        argv.append("--keep-snapshots")
    return argv


def read_metrics(folder):
    """The folder's metrics.json as a dict, or None if there is none or it does not parse."""
    try:
        with open(os.path.join(folder, "metrics.json")) as f:
            metrics = json.load(f)
    except (OSError, ValueError):
        return None
    return metrics if isinstance(metrics, dict) else None


def is_complete(metrics):
    """A finished mission: the planner done and the model evaluated (its completeness at the
    three thresholds and its error there)."""
    model = metrics.get("model") or {}
    return (metrics.get("end") == "planner done" and isinstance(model, dict) and
            all(isinstance(model.get(k), (int, float)) for k in
                ["accuracy_mean_m"] + ["completeness_%dcm_pct" % t for t in THRESHOLDS_CM]))


def settings_mismatch(metrics, m, args):
    """How metrics.json's header differs from what mission m asks ("" if it does not): a folder
    of another sweep in the same --out must not count as this one's trial."""
    want = {"scene": ms.scene_name(m.scene), "planner": m.planner, "seed": m.seed,
            "depth": args.depth, "quick": args.quick}
    diffs = ["%s %s (not %s)" % (k, metrics.get(k), v) for k, v in want.items()
             if metrics.get(k) != v]
    size = list(args.image_size) if args.image_size else None
    if metrics.get("image_size_px") != size:
        diffs.append("image size %s (not %s)" % (metrics.get("image_size_px"), size))
    return ", ".join(diffs)


def mission_state(m, args):
    """(state, detail) of mission m's folder: "missing" (no folder), "partial" (no readable
    metrics.json: killed, crashed, or flying elsewhere), "conflict" (a mission with other
    settings), "failed" (another end than 'planner done', or no model: detail says), "done"."""
    if not os.path.isdir(m.folder):
        return "missing", ""
    metrics = read_metrics(m.folder)
    if metrics is None:
        return "partial", "no metrics.json" if not os.path.exists(
            os.path.join(m.folder, "metrics.json")) else "metrics.json does not parse"
    mismatch = settings_mismatch(metrics, m, args)
    if mismatch:
        return "conflict", "holds another mission: " + mismatch
    if is_complete(metrics):
        return "done", metrics.get("end", "")
    if metrics.get("end") != "planner done":
        return "failed", metrics.get("end", "no end recorded")
    return "failed", "planner done, but the model was not evaluated"


def to_fly(state, keep_failed):
    """Whether a mission in that state is flown (again)."""
    return state in ("missing", "partial") or (state == "failed" and not keep_failed)


def mission_line(m, args):
    """One line of --list: the mission's command, shell-quoted."""
    return " ".join(shlex.quote(a) for a in mission_argv(m, args))


# ---- the local pool --------------------------------------------------------------------

def move_aside(folder, out, stamp):
    """Moves a failed or partial results folder to <out>/failed/<name>-<stamp> (kept for its
    logs); returns the new path."""
    dest_dir = os.path.join(out, "failed")
    os.makedirs(dest_dir, exist_ok=True)
    dest = os.path.join(dest_dir, "%s-%s" % (os.path.basename(folder), stamp))
    n = 1
    while os.path.exists(dest):
        n += 1
        dest = os.path.join(dest_dir, "%s-%s-%d" % (os.path.basename(folder), stamp, n))
    os.rename(folder, dest)
    return dest


def estimate_s(m, walls):
    """The expected wall seconds of mission m from walls {(scene, planner): [wall s of finished
    missions]}: the mean of its scene and planner, else of its scene, else of all; None if no
    mission finished."""
    same = walls.get((m.scene, m.planner), [])
    scene = [w for (s, _), ws in walls.items() if s == m.scene for w in ws]
    every = [w for ws in walls.values() for w in ws]
    for pool in (same, scene, every):
        if pool:
            return sum(pool) / len(pool)
    return None


def time_left_s(pending, running, walls, jobs):
    """The wall seconds until the last mission ends, or None if unknown: the running missions
    (mission, elapsed s) take what their estimate leaves (at least 5 % of it), the pending ones
    are given in order to the first free of jobs slots."""
    slots = []
    for m, elapsed in running:
        est = estimate_s(m, walls)
        if est is None:
            return None
        slots.append(max(est - elapsed, 0.05 * est))
    slots += [0.0] * max(jobs - len(slots), 0)
    for m in pending:
        est = estimate_s(m, walls)
        if est is None:
            return None
        i = min(range(len(slots)), key=lambda k: slots[k])
        slots[i] += est
    return max(slots) if slots else 0.0


def duration(s):
    """s seconds as '2 h 05 min', '7 min', '40 s'."""
    s = int(round(s))
    if s >= 3600:
        return "%d h %02d min" % (s // 3600, (s % 3600) // 60)
    if s >= 60:
        return "%d min" % round(s / 60.0)
    return "%d s" % s


def outcome(m):
    """What a finished mission's metrics.json says, for its progress line."""
    metrics = read_metrics(m.folder)
    if metrics is None:
        return "no metrics.json"
    model = metrics.get("model") or {}
    text = "%s; flight %.1f min, %.0f m" % (metrics.get("end", "?"),
                                            metrics.get("flight_time_min", 0.0),
                                            metrics.get("path_length_m", 0.0))
    if "completeness_10cm_pct" in model:
        text += ", completeness %.1f %% at 0.10 m" % model["completeness_10cm_pct"]
    return text


class Forwarder:
    """SIGINT / SIGTERM to the experiment: no mission is started any more, and the signal goes
    to every running mission once (a mission ends its flight and saves what it has; a second
    Ctrl-C aborts the missions at once, as for scripts/mission). The missions run in sessions
    of their own, so that the terminal's Ctrl-C reaches them only through here."""

    def __init__(self):
        self.signal = None
        self.procs = []

    def __call__(self, signum, _frame):
        self.signal = signal.Signals(signum).name
        log("%s: no more missions are started; passed on to the %d running" % (
            self.signal, len(self.procs)))
        for p in self.procs:
            with contextlib.suppress(OSError):
                p.send_signal(signum)

    def install(self):
        previous = {s: signal.signal(s, self) for s in (signal.SIGINT, signal.SIGTERM)}
        return previous


def run_pool(todo, jobs, argv_of, walls, out, cwd=ROOT, clock=time.time, poll_s=1.0,
             forwarder=None):
    """Flies the missions todo, up to jobs at a time (each a subprocess of argv_of(mission),
    run in cwd, its output in <folder>/mission.log); a folder already there (failed or partial)
    is moved aside first. One line when a mission starts and one when it ends, with the time
    left estimated from walls (updated with each finished mission). Returns {mission name:
    exit status} (None: not started, after a signal)."""
    forwarder = forwarder or Forwarder()
    pending, running, status = list(todo), [], {m.name: None for m in todo}
    total, started, finished = len(todo), 0, 0
    stamp = datetime.datetime.utcnow().strftime("%Y%m%d-%H%M%S")
    while pending or running:
        while pending and len(running) < jobs and forwarder.signal is None:
            m = pending.pop(0)
            if os.path.exists(m.folder):
                log("%s: moved the earlier attempt to %s" % (
                    m.name, shown(move_aside(m.folder, out, stamp), cwd)))
            os.makedirs(m.folder)
            started += 1
            with open(os.path.join(m.folder, "mission.log"), "w") as log_file:
                try:
                    proc = subprocess.Popen(argv_of(m), cwd=cwd, stdout=log_file,
                                            stderr=subprocess.STDOUT, start_new_session=True)
                except OSError as e:
                    log("[FAILED %d/%d] %s: cannot start %s: %s" % (
                        started, total, m.name, argv_of(m)[0], e))
                    status[m.name] = 127
                    finished += 1
                    continue
            forwarder.procs.append(proc)
            running.append((m, proc, clock()))
            log("[start %d/%d] %s (seed %d), %d running, %s; log %s" % (
                started, total, m.name, m.seed, len(running),
                left_text(pending, running, walls, jobs, clock),
                shown(os.path.join(m.folder, "mission.log"), cwd)))
        if forwarder.signal is not None:
            pending = []
        if running:
            time.sleep(poll_s)
        for entry in list(running):
            m, proc, t0 = entry
            rc = proc.poll()
            if rc is None:
                continue
            running.remove(entry)
            forwarder.procs.remove(proc)
            wall = clock() - t0
            status[m.name] = rc
            finished += 1
            if rc == 0:
                walls.setdefault((m.scene, m.planner), []).append(wall)
            log("[%s %d/%d] %s: exit %d after %s wall: %s; %d to start, %d running, %s" % (
                "done" if rc == 0 else "FAILED", finished, total,
                m.name, rc, duration(wall), outcome(m), len(pending), len(running),
                left_text(pending, running, walls, jobs, clock)))
    return status


def left_text(pending, running, walls, jobs, clock):
    """The progress lines' estimate: 'about 2 h 05 min left', 'time left unknown' (no mission
    finished yet) or 'nothing left'. running: [(mission, process, start time)]."""
    if not pending and not running:
        return "nothing left"
    left = time_left_s(pending, [(r[0], clock() - r[2]) for r in running], walls, jobs)
    return "time left unknown" if left is None else "about %s left" % duration(left)


def prior_walls(ms_list):
    """{(scene, planner): [wall_time_s]} of the finished missions among ms_list."""
    walls = {}
    for m in ms_list:
        metrics = read_metrics(m.folder)
        if metrics and is_complete(metrics) and metrics.get("wall_time_s"):
            walls.setdefault((m.scene, m.planner), []).append(float(metrics["wall_time_s"]))
    return walls


# ---- the table -------------------------------------------------------------------------

def mean_sd(values):
    """(mean, sample standard deviation (n - 1); None for a single value) of values."""
    n = len(values)
    mean = sum(values) / n
    sd = math.sqrt(sum((v - mean) ** 2 for v in values) / (n - 1)) if n > 1 else None
    return mean, sd


def cell(values, decimals):
    """A table cell: 'mean ± sd' of values, the mean alone for one, '-' for none."""
    values = [v for v in values if isinstance(v, (int, float))]
    if not values:
        return "-"
    mean, sd = mean_sd(values)
    text = "%.*f" % (decimals, mean)
    return text if sd is None else text + " ± %.*f" % (decimals, sd)


def collect(ms_list, args):
    """{(scene name, planner): {"done": [metrics], "failed": [(trial, why)], "other": n}}."""
    groups = {}
    for m in ms_list:
        g = groups.setdefault((ms.scene_name(m.scene), m.planner),
                              {"done": [], "failed": [], "other": 0, "trials": 0})
        g["trials"] += 1
        state, detail = mission_state(m, args)
        if state == "done":
            g["done"].append(read_metrics(m.folder))
        elif state == "failed":
            g["failed"].append((m.trial, detail))
        else:
            g["other"] += 1
    return groups


def table_rows(groups, scenes, planners):
    """The rows of table.md: (scenario, method, source, trials, cells...) per scene and planner
    (the paper's four methods in its order, then any other planner), the paper's row first."""
    rows = []
    for scene in scenes:
        name = ms.scene_name(scene)
        paper = PAPER_TABLE.get(name, {})
        order = [p for p in PAPER_PLANNERS if p in paper or p in planners]
        order += [p for p in planners if p not in order]
        first = True
        for p in order:
            label = PLANNER_LABEL.get(p, p)
            scenario = PAPER_SCENARIO.get(name, name) if first else ""
            first = False
            if p in paper:
                rows.append([scenario, label, "paper", "5"] +
                            ["%.*f" % (c[2], v) for c, v in zip(COLUMNS, paper[p])])
                scenario, label = "", ""
            g = groups.get((name, p))
            if g is None:
                rows.append([scenario, label, "measured", "not run"] + [""] * len(COLUMNS))
                continue
            done = g["done"]
            rows.append([scenario, label, "**measured**", "%d of %d" % (len(done), g["trials"])] +
                        [cell([c[1](mt) for mt in done], c[2]) for c in COLUMNS])
    return rows


def settings_text(args):
    """The missions' settings, for the table's caption."""
    size = ("%dx%d" % args.image_size if args.image_size else
            "376x240" if args.quick else "752x480")
    seeds = ("seed %d" % args.seed_base if args.trials == 1 else
             "seeds %d-%d" % (args.seed_base, args.seed_base + args.trials - 1))
    return ("depth %s, images %s%s, %s, %s" % (
        args.depth, size, ", keyframe every 5 frames (--quick)" if args.quick else "", seeds,
        "a surfel snapshot every %g sim min" % args.snapshot_min if args.snapshot_min > 0
        else "no snapshots"))


def table_markdown(groups, args, when=None):
    """table.md: Table I's layout with our rows (mean ± sd over the finished trials) under
    the paper's, then the trials that failed or are missing."""
    header = ["Scenario", "Method", "Source", "Trials"] + [c[0] for c in COLUMNS]
    lines = ["# Table I: our trials beside the paper's", "",
             "Written by `scripts/experiment` %s UTC; %s. Rows *measured*: mean ± sample standard "
             "deviation (n - 1) over the trials that finished (planner done, model evaluated), "
             "the model being the screened Poisson mesh of the surfels as in the paper. The "
             "paper's rows: its averages of five executions (Song, Kim & Jo, ICRA 2020, "
             "Table I; no deviation published). Time: sim flight time; path: flown length; "
             "error: mean distance of the model to the truth; completeness: the share of the "
             "truth's surface samples within 0.05 / 0.10 / 0.15 m of the model." % (
                 when or datetime.datetime.utcnow().strftime("%Y-%m-%d %H:%M"),
                 settings_text(args)), "",
             "| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(r) + " |" for r in table_rows(groups, args.scenes,
                                                              args.planners)]
    notes = []
    for (scene, planner), g in sorted(groups.items()):
        for trial, why in g["failed"]:
            notes.append("- %s / %s trial %d: %s" % (scene, planner, trial, why))
        if g["other"]:
            notes.append("- %s / %s: %d trial%s not flown or not finished yet" % (
                scene, planner, g["other"], "" if g["other"] == 1 else "s"))
    if notes:
        lines += ["", "Not in the means:", ""] + notes
    return "\n".join(lines) + "\n"


# ---- the plots -------------------------------------------------------------------------

def read_completeness(folder):
    """The rows of folder/completeness.csv as dicts of floats (the model column dropped), []
    if there is none."""
    path = os.path.join(folder, ms.COMPLETENESS_CSV)
    if not os.path.isfile(path):
        return []
    rows = []
    with open(path, newline="") as f:
        for r in csv.DictReader(f):
            try:
                rows.append({k: float(v) for k, v in r.items() if k != "model" and v != ""})
            except ValueError:
                continue
    return rows


def planner_colours(planners):
    """A colour per planner, the same in every plot."""
    from matplotlib import colormaps
    cmap = colormaps["tab10"]
    return {p: cmap(i % 10) for i, p in enumerate(planners)}


def plot_completeness(ms_list, args, png):
    """completeness_over_time.png: a row per scene, a column per threshold; per planner a
    colour, per trial a line of its surfel snapshots (completeness.csv) and a dot at its end
    for the final mesh (the table's figure); the paper's final figure as a star. Returns the
    number of curves drawn."""
    from matplotlib.figure import Figure
    from matplotlib.lines import Line2D
    scenes = [ms.scene_name(s) for s in args.scenes]
    colours = planner_colours(args.planners)
    fig = Figure(figsize=(5.0 * len(THRESHOLDS_CM), 3.8 * len(scenes)), dpi=100,
                 layout="constrained")
    axes = fig.subplots(len(scenes), len(THRESHOLDS_CM), squeeze=False)
    curves = 0
    for m in ms_list:
        row = scenes.index(ms.scene_name(m.scene))
        points = read_completeness(m.folder)
        metrics = read_metrics(m.folder)
        final = metrics and is_complete(metrics)
        for col, cm in enumerate(THRESHOLDS_CM):
            ax = axes[row][col]
            key = "completeness_%dcm_pct" % cm
            pts = [(p["flight_time_min"], p[key]) for p in points if key in p]
            if pts:
                pts.insert(0, (0.0, 0.0))  # the model is empty at take-off
                ax.plot([p[0] for p in pts], [p[1] for p in pts], "-", color=colours[m.planner],
                        linewidth=1.2, alpha=0.8)
                curves += col == 0
            if final:
                ax.plot(metrics["flight_time_min"], metrics["model"][key], "o",
                        color=colours[m.planner], markersize=5)
    for row, scene in enumerate(scenes):
        for col, cm in enumerate(THRESHOLDS_CM):
            ax = axes[row][col]
            for p in args.planners:
                paper = PAPER_TABLE.get(scene, {}).get(p)
                if paper:
                    ax.plot(paper[0], paper[3 + col], "*", color=colours[p], markersize=13,
                            markeredgecolor="black", markeredgewidth=0.6)
            ax.set_xlabel("flight time (sim min)")
            ax.set_ylabel("completeness within %.2f m (%%)" % (cm / 100.0))
            ax.set_ylim(0, 100)
            ax.set_xlim(left=0)
            ax.grid(True, linewidth=0.3, alpha=0.5)
            ax.set_title("%s: completeness at %d cm" % (scene, cm))
    handles = [Line2D([], [], color=colours[p], linewidth=1.5,
                      label="%s (a line per trial)" % PLANNER_LABEL.get(p, p))
               for p in args.planners]
    handles += [Line2D([], [], color="0.3", linestyle="-", label="surfel snapshots"),
                Line2D([], [], color="0.3", marker="o", linestyle="", label="final mesh (table)"),
                Line2D([], [], color="0.6", marker="*", markersize=12, markeredgecolor="black",
                       linestyle="", label="paper's result (Table I)")]
    axes[0][0].legend(handles=handles, loc="upper left", fontsize=8, framealpha=0.85)
    fig.suptitle("Completeness over the flight (%s)" % settings_text(args))
    fig.savefig(png)
    return curves


def read_trajectory(folder):
    """folder/trajectory.csv as [(t_s, x, y, z)], [] if there is none."""
    path = os.path.join(folder, "trajectory.csv")
    if not os.path.isfile(path):
        return []
    with open(path, newline="") as f:
        return [tuple(float(r[k]) for k in ("t_s", "x_m", "y_m", "z_m"))
                for r in csv.DictReader(f)]


def best_trial(ms_list):
    """{(scene name, planner): the finished mission with the highest completeness at 0.10 m
    (the paper's Fig. 5 shows its best trials), else any with a trajectory}."""
    best = {}
    for m in ms_list:
        if not os.path.isfile(os.path.join(m.folder, "trajectory.csv")):
            continue
        metrics = read_metrics(m.folder) or {}
        score = (metrics["model"]["completeness_10cm_pct"] if is_complete(metrics) else -1.0)
        key = (ms.scene_name(m.scene), m.planner)
        if key not in best or score > best[key][0]:
            best[key] = (score, m)
    return {k: v[1] for k, v in best.items()}


def scene_geometry(scene, root=ROOT, bin_dir=None):
    """(exploration box (min, max), target box or None, target triangles or None) of a scene:
    the simulator's loader (scene_tool info) when built, else the YAML's bounding_box; the
    triangles from its exported ground truth."""
    bin_dir = bin_dir or ms.BIN
    _, scene_file, gt_dir = scene_gt(scene, root)
    box, target_box = None, None
    try:
        info = ms.scene_info(scene_file, bin_dir)
        box, target_box = info["bounding_box"], info["target_box"]
    except (OSError, ValueError):
        import yaml
        with open(scene_file) as f:
            bb = (yaml.safe_load(f) or {}).get("bounding_box", {})
        box = (bb["min"], bb["max"])
    try:
        target = ms.target_triangles(gt_dir)
    except (OSError, ValueError):
        target = None
    return box, target_box, target


def plot_trajectories(ms_list, args, png, geometry=scene_geometry):
    """trajectories.png: a row per scene, a column per planner, the top view (x-y, m) of the
    best trial's path coloured by flight time over the exploration box and the target's
    footprint (mission_supervisor's draw_view). Returns the number of paths drawn."""
    from matplotlib import colormaps, colors
    from matplotlib.collections import LineCollection
    from matplotlib.figure import Figure
    import numpy as np
    scenes = [ms.scene_name(s) for s in args.scenes]
    best = best_trial(ms_list)
    paths = {k: read_trajectory(m.folder) for k, m in best.items()}
    t_max = max([p[-1][0] / 60.0 for p in paths.values() if p] + [1.0])
    cmap, norm = colormaps["viridis"], colors.Normalize(0.0, t_max)
    fig = Figure(figsize=(max(5.2 * len(args.planners) + 1.2, 8.0), 4.6 * len(scenes)), dpi=100,
                 layout="constrained")
    axes = fig.subplots(len(scenes), len(args.planners), squeeze=False)
    drawn = 0
    for row, scene in enumerate(args.scenes):
        box, target_box, target = geometry(scene)
        lo, hi = np.asarray(box[0], float), np.asarray(box[1], float)
        for col, planner in enumerate(args.planners):
            ax = axes[row][col]
            key = (scenes[row], planner)
            path = paths.get(key, [])
            p = np.asarray([q[1:] for q in path], float).reshape(-1, 3)
            t = np.asarray([q[0] / 60.0 for q in path], float)
            ms.draw_view(ax, (0, 1), (lo, hi), p, t, (cmap, norm), target, target_box)
            m = best.get(key)
            if m is None:
                ax.set_title("%s / %s: no trajectory yet" % key)
                continue
            drawn += 1
            metrics = read_metrics(m.folder) or {}
            ax.set_title("%s / %s, trial %d: %.1f min, %.0f m" % (
                key[0], PLANNER_LABEL.get(planner, planner), m.trial,
                metrics.get("flight_time_min", t[-1] if len(t) else 0.0),
                metrics.get("path_length_m", 0.0)), fontsize=10)
    axes[0][0].legend(handles=ms.legend_handles(cmap), loc="upper right", fontsize=7,
                      framealpha=0.85)
    fig.colorbar(LineCollection([], cmap=cmap, norm=norm), ax=axes, shrink=0.8,
                 label="flight time (sim min)")
    fig.suptitle("Flown paths (top view), the best trial per scene and planner by "
                 "completeness at 0.10 m")
    fig.savefig(png)
    return drawn


def write_outputs(ms_list, args):
    """table.md and the two plots in args.out (a plot that fails is reported, not raised)."""
    os.makedirs(args.out, exist_ok=True)
    groups = collect(ms_list, args)
    table = os.path.join(args.out, "table.md")
    with open(table, "w") as f:
        f.write(table_markdown(groups, args))
    log("wrote %s" % table)
    for name, plot in (("completeness_over_time.png", plot_completeness),
                       ("trajectories.png", plot_trajectories)):
        try:
            n = plot(ms_list, args, os.path.join(args.out, name))
            log("wrote %s (%d trials)" % (os.path.join(args.out, name), n))
        except Exception as e:  # a plot is no reason to lose the table
            log("%s: %s: %s" % (name, type(e).__name__, e))
    return groups


# ---- the driver ------------------------------------------------------------------------

def scene_gt(scene, root=ROOT):
    """(results name, scene file, ground-truth folder) of a scene name or PATH.yaml."""
    ns = argparse.Namespace(scene_name=ms.scene_name(scene),
                            scene_file=os.path.abspath(scene) if ms.is_scene_path(scene)
                            else None)
    scene_file = ns.scene_file or os.path.join(root, "scenes", scene + ".yaml")
    return ns.scene_name, scene_file, ms.ground_truth_dir(ns, scene_file, root)


def gt_current(gt_dir):
    """Whether gt_dir holds a ground truth of the version scripts/mission exports (else the
    first mission of the scene exports it)."""
    try:
        with open(os.path.join(gt_dir, ms.GT_VERSION_FILE)) as f:
            version = f.read().strip()
    except OSError:
        return False
    return version == ms.GT_VERSION and os.path.isfile(os.path.join(gt_dir, "target_points.ply"))


def prepare_ground_truth(scenes, root=ROOT, bin_dir=None):
    """Exports the ground truth of each scene that has none of the current version (what each
    mission would do on its own, at once for parallel missions of one scene)."""
    bin_dir = bin_dir or ms.BIN
    for scene in scenes:
        ms.export_ground_truth(*scene_gt(scene, root), bin_dir)


@contextlib.contextmanager
def experiment_lock(out):
    """Holds <out>/.experiment.lock: two experiments flying into one folder would fly each
    other's missions. Raises RuntimeError if another holds it."""
    os.makedirs(out, exist_ok=True)
    with open(os.path.join(out, ".experiment.lock"), "w") as f:
        try:
            fcntl.flock(f, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            raise RuntimeError("another scripts/experiment flies into %s" % out)
        f.write("%d\n" % os.getpid())
        f.flush()
        yield


def report_states(ms_list, args):
    """The state of every mission (--dry-run), a line each; returns those to fly."""
    todo = []
    for m in ms_list:
        state, detail = mission_state(m, args)
        fly = to_fly(state, args.keep_failed)
        log("%-32s %-8s %s%s" % (m.name, state, detail + "; " if detail else "",
                                 "would fly" if fly else "kept"))
        if fly:
            todo.append(m)
    return todo


def fly(args, ms_list, states):
    """Flies the missions of ms_list that are to fly (states: {name: mission_state}) in the
    local pool; returns the exit status that stops here (2: another sweep's folders, not built,
    the folder taken), or None, and the Forwarder (its signal, if one came)."""
    forwarder = Forwarder()
    conflicts = [(m, states[m.name][1]) for m in ms_list if states[m.name][0] == "conflict"]
    if conflicts:
        for m, why in conflicts:
            log("%s %s" % (m.folder, why))
        log("another sweep's missions are in %s: use another --out. Nothing was run" % args.out)
        return 2, forwarder
    default_cmd = args.mission_cmd == MISSION
    if default_cmd and not os.path.isfile(os.path.join(ms.BIN, "planner_node")):
        log("not built yet (run scripts/build or make build). Nothing was run")
        return 2, forwarder
    todo = [m for m in ms_list if to_fly(states[m.name][0], args.keep_failed)]
    log("%d missions, %d finished, %d to fly, up to %d at a time; results in %s" % (
        len(ms_list), sum(1 for m in ms_list if states[m.name][0] == "done"), len(todo),
        args.jobs, args.out))
    previous = forwarder.install()
    t0 = time.time()
    try:
        with experiment_lock(args.out):
            if todo and default_cmd and args.jobs > 1:
                prepare_ground_truth(args.scenes)
            status = run_pool(todo, args.jobs, lambda m: mission_argv(m, args),
                              prior_walls(ms_list), args.out, forwarder=forwarder)
    except RuntimeError as e:
        log("%s. Nothing was run" % e)
        return 2, forwarder
    finally:
        for s, h in previous.items():
            signal.signal(s, h)
    log("flew %d missions in %s wall (-j %d)" % (
        sum(1 for rc in status.values() if rc is not None), duration(time.time() - t0),
        args.jobs))
    return None, forwarder


def main(argv=None):
    args = parse_args(argv)
    problems = check_args(args)
    if problems:
        for p in problems:
            log(p)
        log("nothing was run")
        return 2
    ms_list = missions(args)
    states = {m.name: mission_state(m, args) for m in ms_list}
    if args.list:
        for m in ms_list:
            if args.all or to_fly(states[m.name][0], args.keep_failed):
                print(mission_line(m, args))
        missing = [ms.scene_name(s) for s in args.scenes if not gt_current(scene_gt(s)[2])]
        if missing:  # on stderr: stdout is the list
            print("experiment: no current ground truth of %s: run scripts/experiment --prepare "
                  "before missions of one scene start at once" % ", ".join(missing),
                  file=sys.stderr)
        return 0
    if args.dry_run:
        todo = report_states(ms_list, args)
        log("%d of %d missions would fly, -j %d" % (len(todo), len(ms_list), args.jobs))
        return 0
    if args.prepare:
        prepare_ground_truth(args.scenes)
        return 0
    signalled = False
    if not args.table_only:
        rc, forwarder = fly(args, ms_list, states)
        if rc is not None:
            return rc
        signalled = forwarder.signal is not None
    groups = write_outputs(ms_list, args)
    finished = sum(len(g["done"]) for g in groups.values())
    log("%d of %d missions finished" % (finished, len(ms_list)))
    if signalled:
        return 130
    return 0 if finished == len(ms_list) else 1


if __name__ == "__main__":
    sys.exit(main())
