"""Timing of the Python package against the command line and against NumPy (not a test):

1. `sosh.run` on the paper's config against `sosh run` for the same work: the command line
   process for `sosh run configs/paper.toml --no-trajectories --out DIR` against
   `sosh.run(...)` with its three tables as DataFrames and `.write(DIR)` of the same folder
   (conversion included); also without the write.
2. A vectorised Python median rule on a 10^4-agent ring (degree 10, 200 steps), run by sosh,
   against a NumPy loop that simulates the same method alone (broadcasts, bias attack,
   median, update).

Prints medians of alternating runs and of the per-pair ratios; `--write-docs` puts the output into the
generated block of docs/python.md.

    python python/bench.py [--runs N] [--write-docs]
    python python/bench.py --rule-only [--runs N] [--steps K]   # one JSON line
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

# The installed package, not its sources beside this file (they lack the native module).
if sys.path and Path(sys.path[0]).resolve() == Path(__file__).resolve().parent:
    sys.path.pop(0)

import numpy as np  # noqa: E402

import sosh  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
PAPER = ROOT / "configs" / "paper.toml"


def sosh_bin() -> str:
    if "SOSH_BIN" in os.environ:
        return os.environ["SOSH_BIN"]
    target = Path(os.environ.get("CARGO_TARGET_DIR", ROOT / "target"))
    return str(target / "release" / "sosh")


def timed(fn) -> float:
    t0 = time.perf_counter()
    fn()
    return time.perf_counter() - t0


def pairs(a, b, runs: int):
    """`runs` alternating runs of `a` and `b` (after one warm-up pair): the median times and
    the median and range of the per-pair ratios b/a (alternating keeps a busy machine's load
    out of the ratio)."""
    a(), b()
    ta, tb = [], []
    for _ in range(runs):
        ta.append(timed(a))
        tb.append(timed(b))
    ratios = [y / x for x, y in zip(ta, tb)]
    return statistics.median(ta), statistics.median(tb), statistics.median(ratios), ratios


class SortedMedian(sosh.Rule):
    """The median filter, vectorised over all agents of a graph of equal degrees: one sort
    of every agent's (degree x dim) link errors per step."""

    name = "median"

    def control(self, step):
        c = step.context
        deg = int(c.degree[0])
        e = np.sort(step.link_errors().reshape(c.n, deg, c.dim), axis=1)
        med = 0.5 * (e[:, (deg - 1) // 2, :] + e[:, deg // 2, :])
        return deg * med


def ring(n: int, k: int, steps: int) -> sosh.Experiment:
    return sosh.Experiment.from_dict({
        "name": "ring", "seed": 1, "trials": 1, "steps": steps, "dt": 0.05,
        "graph": {"kind": "circulant", "n": n, "k": k},
        "formation": {"kind": "polygon", "radius": 1.0},
        "initial": {"low": -0.5, "high": 1.5},
        "attack": {"agents": [2], "kind": "bias", "vector": [3.0, 3.0]},
        "metrics": {"v_at": steps // 2, "steady_window": [steps - 50, steps - 1],
                    "auc_end": steps // 2},
        "method": [],
    }).with_rules(SortedMedian())


def numpy_loop(exp: sosh.Experiment, steps: int) -> None:
    """The same method simulated by NumPy alone: broadcasts, the bias on agent 2, the rule,
    the update (no metrics, no bookkeeping)."""
    d = exp.to_dict()
    n = d["graph"]["n"]
    _, edges = sosh.graph.edges(exp)
    agent = np.concatenate([edges[:, 0], edges[:, 1]])
    neighbor = np.concatenate([edges[:, 1], edges[:, 0]])
    order = np.lexsort((neighbor, agent))
    agent, neighbor = agent[order], neighbor[order]
    offsets = np.concatenate([[0], np.cumsum(np.bincount(agent, minlength=n))])
    angles = 2 * np.pi * np.arange(n) / n
    positions = np.stack([np.cos(angles), np.sin(angles)], axis=1)
    desired = positions[agent] - positions[neighbor]
    rule = SortedMedian()
    rule._sosh_start(n, 2, 0.05, 0, offsets.astype(np.int64), neighbor.astype(np.int64),
                     desired, positions)
    x = np.random.default_rng(1).uniform(-0.5, 1.5, (n, 2))
    bias = np.array([3.0, 3.0])
    for k in range(steps):
        y = x.copy()
        y[2] += bias
        u = rule._sosh_step(k, x.copy(), y[neighbor])
        x = x - 0.05 * u


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--runs", type=int, default=7, help="runs per measurement (median)")
    ap.add_argument("--write-docs", action="store_true",
                    help="write the output into docs/python.md's generated block")
    ap.add_argument("--rule-only", action="store_true",
                    help="only the rule measurement, printed as one JSON line "
                         "(what `cargo xtask bench` reads)")
    ap.add_argument("--steps", type=int, default=200,
                    help="steps of the rule measurement (with --rule-only)")
    args = ap.parse_args()
    if args.rule_only:
        n, k, steps = 10_000, 5, args.steps
        exp = ring(n, k, steps)
        t_sosh, t_numpy, ratio, ratios = pairs(
            lambda: sosh.run(exp, quiet=True), lambda: numpy_loop(exp, steps), args.runs)
        print(json.dumps({"n": n, "degree": 2 * k, "steps": steps, "runs": args.runs,
                          "sosh_s": t_sosh, "numpy_s": t_numpy, "ratio": ratio,
                          "ratio_min": min(ratios), "ratio_max": max(ratios)}))
        return
    lines = []

    def say(s: str = "") -> None:
        print(s, flush=True)
        lines.append(s)

    scratch = Path(tempfile.mkdtemp(prefix="sosh-bench-"))
    try:
        binary = sosh_bin()
        cli_out = scratch / "cli"

        def cli() -> None:
            subprocess.run([binary, "run", str(PAPER), "--no-trajectories", "--force",
                            "--out", str(cli_out)], check=True, capture_output=True)

        def py_tables() -> None:
            r = sosh.run(PAPER, quiet=True)
            r.curves, r.trials, r.summary

        def py_write() -> None:
            r = sosh.run(PAPER, quiet=True)
            r.curves, r.trials, r.summary
            r.write(scratch / "py", force=True)

        # The rule first: the process is then as a notebook's would be before any writing.
        n, k, steps = 10_000, 5, 200
        exp = ring(n, k, steps)
        t_sosh, t_numpy, rule_ratio, rule_ratios = pairs(
            lambda: sosh.run(exp, quiet=True), lambda: numpy_loop(exp, steps), args.runs)
        t_cli, t_write, run_ratio, run_ratios = pairs(cli, py_write, args.runs)
        _, t_tables, tables_ratio, _ = pairs(cli, py_tables, args.runs)

    finally:
        shutil.rmtree(scratch, ignore_errors=True)

    say(f"python/bench.py, {args.runs} runs each (medians), {platform.machine()}, "
        f"{os.cpu_count()} cores, Python {platform.python_version()}, "
        f"numpy {np.__version__}")
    say("")
    say("| measurement | median |")
    say("|---|---|")
    say(f"| `sosh run configs/paper.toml --no-trajectories` (process) | {t_cli:.3f} s |")
    say(f"| `sosh.run(paper)` + curves, trials, summary as DataFrames | {t_tables:.3f} s |")
    say(f"| the same + `.write(dir)` (the command line's folder) | {t_write:.3f} s |")
    say(f"| sosh, NumPy median rule, ring N = {n}, degree {2 * k}, {steps} steps | "
        f"{t_sosh:.3f} s |")
    say(f"| NumPy loop of the same method alone | {t_numpy:.3f} s |")
    say("")
    say(f"- run ratio (Python with write / command line, target <= 1.2): {run_ratio:.2f} "
        f"(pairs {min(run_ratios):.2f}..{max(run_ratios):.2f}; without the write: "
        f"{tables_ratio:.2f})")
    say(f"- rule ratio (NumPy loop / sosh with the same NumPy rule, target >= 1): "
        f"{rule_ratio:.2f} (pairs {min(rule_ratios):.2f}..{max(rule_ratios):.2f})")
    if args.write_docs:
        doc = ROOT / "docs" / "python.md"
        text = doc.read_text()
        begin, end = "<!-- begin generated: bench -->", "<!-- end generated: bench -->"
        a, b = text.index(begin) + len(begin), text.index(end)
        doc.write_text(text[:a] + "\n" + "\n".join(lines) + "\n" + text[b:])
        print(f"wrote {doc}")


if __name__ == "__main__":
    sys.exit(main())
