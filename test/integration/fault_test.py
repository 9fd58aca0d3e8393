#!/usr/bin/python3
"""Fault test of a mission (issue 15): `kill -9` of planner_node, depth_node, surfel_node and
volumetric_node, one after another, in the middle of a `small` mission (the Circular
planner, true depth, 188x120 images, as test/integration/mission_test.py). roslaunch respawns
each; surfel_node and volumetric_node restore their checkpoints (every 30 sim s), the
simulator's lockstep gate releases what a dead node held, and the mission must end by itself
with the model saved and evaluated, close to the same mission flown undisturbed.

  /usr/bin/python3 test/integration/fault_test.py     (make test runs it after the build)
"""
import json
import os
import re
import signal
import subprocess
import sys
import tempfile
import threading
import time
import unittest

REPO = os.path.normpath(os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", ".."))
MISSION = os.path.join(REPO, "scripts", "mission")
ARGS = ["--scene", "small", "--planner", "circular", "--depth", "ground_truth", "--quick",
        "--image-size", "188x120", "--timeout-min", "10", "--screenshots", "false",
        "--progress-s", "1"]
# (sim seconds, node): killed at the first progress line at or after that sim time.
KILLS = ((20.0, "planner_node"), (45.0, "depth_node"), (70.0, "surfel_node"),
         (95.0, "volumetric_node"))


def environment():
    """ROS tools need the Debian python3 first on PATH (a pyenv one may come first)."""
    return dict(os.environ, PATH="/usr/bin:" + os.environ.get("PATH", ""))


def children(pid):
    """The pids whose parent is pid (from /proc)."""
    out = []
    for entry in os.listdir("/proc"):
        if not entry.isdigit():
            continue
        try:
            with open("/proc/%s/stat" % entry) as f:
                stat = f.read()
        except OSError:
            continue
        # The command name is in parentheses and may hold spaces: the ppid follows it.
        if int(stat[stat.rindex(")") + 2:].split()[1]) == pid:
            out.append(int(entry))
    return out


def node_pid(launch_pid, name):
    """The pid of the launch's child process that runs node `name` (its __name:= argument)."""
    for pid in children(launch_pid):
        try:
            with open("/proc/%d/cmdline" % pid, "rb") as f:
                argv = f.read().split(b"\0")
        except OSError:
            continue
        if ("__name:=" + name).encode() in argv:
            return pid
    return None


def fly(out, kills=()):
    """Runs the mission; at each progress line whose sim time has passed a kill's, kill -9 of
    that node (found under the launch's pid, which the supervisor prints). Returns
    (exit code, stdout, [(sim s, node, pid killed or None)])."""
    proc = subprocess.Popen([MISSION] + ARGS + ["--results", out], env=environment(),
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    lines, done, pending = [], [], list(kills)
    launch_pid = None
    timer = threading.Timer(900.0, proc.kill)
    timer.start()
    try:
        for line in proc.stdout:
            lines.append(line)
            m = re.search(r"master on port \d+, pid (\d+)", line)
            if m:
                launch_pid = int(m.group(1))
            m = re.search(r"\bt=(\d+(?:\.\d+)?) s", line)
            if m and pending and launch_pid is not None and float(m.group(1)) >= pending[0][0]:
                t, name = pending.pop(0)
                pid = node_pid(launch_pid, name)
                if pid is not None:
                    os.kill(pid, signal.SIGKILL)
                done.append((float(m.group(1)), name, pid))
        proc.wait()
    finally:
        timer.cancel()
    return proc.returncode, "".join(lines), done


def metrics(out):
    with open(os.path.join(out, "metrics.json")) as f:
        return json.load(f)


class FaultTest(unittest.TestCase):
    def test_killed_nodes_are_respawned_and_the_mission_ends_with_its_model(self):
        with tempfile.TemporaryDirectory(prefix="amvs_fault_test_") as tmp:
            calm_out, hit_out = os.path.join(tmp, "calm"), os.path.join(tmp, "hit")
            rc, log, _ = fly(calm_out)
            self.assertEqual(rc, 0, log[-3000:])
            calm = metrics(calm_out)
            rc, log, killed = fly(hit_out, KILLS)
            self.assertEqual(rc, 0, log[-4000:])
            self.assertEqual([name for _, name, pid in killed if pid is not None],
                             [name for _, name in KILLS], log[-3000:])
            hit = metrics(hit_out)
            self.assertEqual(hit["end"], "planner done", log[-3000:])
            self.assertEqual(hit.get("node_restarts"),
                             {name: 1 for _, name in KILLS}, log[-3000:])
            self.assertFalse(hit["collided"])
            self.assertTrue(hit["save_model"]["success"], hit["save_model"])
            self.assertTrue(hit["save_octomap"]["success"], hit["save_octomap"])
            self.assertFalse(os.path.exists(os.path.join(hit_out, "checkpoints")))
            self.assertIn("restored", open(os.path.join(hit_out, "roslaunch.log")).read())
            n_calm = int(re.search(r"wrote (\d+) surfels", calm["save_model"]["message"]).group(1))
            n_hit = int(re.search(r"wrote (\d+) surfels", hit["save_model"]["message"]).group(1))
            c_calm = calm["model"]["completeness_10cm_pct"]
            c_hit = hit["model"]["completeness_10cm_pct"]
            sys.stderr.write("fault_test: killed %s; surfels %d against %d undisturbed, "
                             "completeness at 0.10 m %.1f %% against %.1f %%, flight %.2f "
                             "against %.2f min\n" % (
                                 ", ".join("%s at t=%.0f s" % (n, t) for t, n, _ in killed),
                                 n_hit, n_calm, c_hit, c_calm, hit["flight_time_min"],
                                 calm["flight_time_min"]))
            # At most one checkpoint interval (30 of about 160 sim s) of surfel_node's depth
            # maps is lost; the rings see the house again afterwards.
            self.assertGreater(n_hit, 0.7 * n_calm)
            self.assertGreater(c_hit, c_calm - 10.0)


if __name__ == "__main__":
    import rosunit
    rosunit.unitrun("active_mvs", "fault", FaultTest)
