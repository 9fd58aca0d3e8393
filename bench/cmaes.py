#!/usr/bin/python3
"""CMA-ES benchmark: our planning::Cmaes (through the bench_cmaes binary) side by side with
Debian's python3-cmaes (CyberAgent `cmaes` 0.9, `from cmaes import CMA`) on the same
functions, start points, step sizes, target and budget.

Figure: evaluations until the first f < 1e-8, median over the seeds (a run that misses the
target within the budget counts as infinitely many), and the wall time per generation.

usage: scripts/bench cmaes [--seeds N] [--binary PATH]
Last line: `cmaes: evals_ratio=... ...`, evals_ratio = worst over the functions of
median evals ours / median evals python3-cmaes.
"""
import argparse
import math
import os
import re
import statistics
import subprocess
import sys
import time

import numpy as np

# This script is itself named cmaes.py: drop its folder from the path so that `cmaes` is the
# installed library, not this file.
_HERE = os.path.dirname(os.path.abspath(__file__))
sys.path = [p for p in sys.path if os.path.abspath(p or os.getcwd()) != _HERE]
try:
    from cmaes import CMA
except ImportError:  # pragma: no cover
    sys.exit("bench cmaes: python3-cmaes is missing (apt-get install python3-cmaes)")

# name, function, dimension, x0 (every coordinate), sigma0
CASES = [
    ("sphere10", "sphere", 10, 3.0, 2.0),
    ("sphere30", "sphere", 30, 3.0, 2.0),
    ("ellipsoid10", "ellipsoid", 10, 3.0, 2.0),
    ("rosenbrock10", "rosenbrock", 10, 0.0, 0.5),
]
TARGET = 1e-8
BUDGET = 100000


def objective(name, dim):
    if name == "sphere":
        return lambda x: float(np.dot(x, x))
    if name == "ellipsoid":
        coef = np.array([1e6 ** (i / (dim - 1.0)) for i in range(dim)])
        return lambda x: float(np.dot(coef, x * x))
    if name == "rosenbrock":
        return lambda x: float(np.sum(100.0 * (x[1:] - x[:-1] ** 2) ** 2 + (1.0 - x[:-1]) ** 2))
    raise ValueError(name)


def run_python(name, dim, x0, sigma0, seed):
    """Evaluations to the first f < TARGET (inf if never) and seconds per generation."""
    f = objective(name, dim)
    opt = CMA(mean=np.full(dim, x0), sigma=sigma0, seed=seed)
    evals = 0
    generations = 0
    t0 = time.perf_counter()
    while evals < BUDGET:
        solutions = []
        for _ in range(opt.population_size):
            x = opt.ask()
            value = f(x)
            evals += 1
            if value < TARGET:
                return evals, (time.perf_counter() - t0) / max(generations, 1)
            solutions.append((x, value))
            if evals >= BUDGET:
                break
        if len(solutions) < opt.population_size:
            break
        opt.tell(solutions)
        generations += 1
        if opt.should_stop():
            break
    return math.inf, (time.perf_counter() - t0) / max(generations, 1)


def find_binary(explicit):
    if explicit:
        return explicit
    ws = os.environ.get("AMVS_WS", os.path.join(os.path.dirname(os.path.abspath(__file__)),
                                                "..", ".ws"))
    return os.path.join(ws, "devel", "lib", "active_mvs", "bench_cmaes")


def run_ours(binary, name, dim, x0, sigma0, seeds):
    out = subprocess.run(
        [binary, "--function", name, "--dim", str(dim), "--x0", repr(x0), "--sigma",
         repr(sigma0), "--seeds", str(seeds), "--target", repr(TARGET), "--budget", str(BUDGET)],
        check=True, capture_output=True, text=True).stdout
    last = out.strip().splitlines()[-1]
    fields = dict(re.findall(r"(\w+)=(\S+)", last))
    return float(fields["median_evals"]), float(fields["us_per_generation"]) * 1e-6, int(
        fields["failures"])


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=10)
    parser.add_argument("--binary", default="")
    args = parser.parse_args()
    binary = find_binary(args.binary)
    if not os.path.exists(binary):
        sys.exit("bench cmaes: %s not found (build the bench_cmaes target)" % binary)

    ratios = {}
    time_ratios = []
    print("%-13s %12s %12s %7s %14s %14s" % ("function", "ours_evals", "py_evals", "ratio",
                                             "ours_us/gen", "py_us/gen"))
    for label, name, dim, x0, sigma0 in CASES:
        ours, ours_gen_s, ours_fail = run_ours(binary, name, dim, x0, sigma0, args.seeds)
        py_evals, py_gen = [], []
        for seed in range(1, args.seeds + 1):
            e, g = run_python(name, dim, x0, sigma0, seed)
            py_evals.append(e)
            py_gen.append(g)
        py = statistics.median(py_evals)
        py_fail = sum(1 for e in py_evals if math.isinf(e))
        ratio = ours / py if py > 0 else math.inf
        ratios[label] = ratio
        gen_ratio = ours_gen_s / statistics.median(py_gen)
        time_ratios.append(gen_ratio)
        print("%-13s %12g %12g %7.3f %14.1f %14.1f   (failures ours %d, python %d of %d)" %
              (label, ours, py, ratio, ours_gen_s * 1e6, statistics.median(py_gen) * 1e6,
               ours_fail, py_fail, args.seeds))
        sys.stdout.flush()
    worst = max(ratios.values())
    print("cmaes: evals_ratio=%.3f %s time_per_generation_ratio=%.4f seeds=%d target=%g" %
          (worst, " ".join("%s_ratio=%.3f" % (k, v) for k, v in ratios.items()),
           max(time_ratios), args.seeds, TARGET))


if __name__ == "__main__":
    main()
