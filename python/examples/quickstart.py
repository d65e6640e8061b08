"""The paper's Table I from Python, and a figure of the formation paths of trial 0.

    python python/examples/quickstart.py [FIGURE.png]    # default: a temporary folder
"""

import os
import sys
import tempfile

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import polars as pl  # noqa: E402

import sosh  # noqa: E402

# Table I: the paper's experiment (7 methods x 30 trials) beside the paper's values.
result = sosh.reproduce(quiet=True)
print(result.table())
print(result.summary.filter(pl.col("metric") == "Vinf").select("method", "value", "paper"))

# The paths of trial 0, one panel per method: every agent's true state at every step.
out = sys.argv[1] if len(sys.argv) > 1 else os.path.join(tempfile.mkdtemp(), "paths.png")
agents = result.trajectories.filter(pl.col("neighbor").is_null() & (pl.col("trial") == 0))
methods = result.methods
fig, axes = plt.subplots(1, len(methods), figsize=(2.6 * len(methods), 2.8), sharex=True,
                         sharey=True)
for ax, method in zip(axes, methods):
    rows = agents.filter(pl.col("method") == method)
    for agent in range(5):
        path = rows.filter(pl.col("agent") == agent).sort("k")
        colour = "tab:red" if path["attacked"][0] else "tab:blue"
        ax.plot(path["x"], path["y"], lw=1, color=colour)
        ax.plot(path["x"][-1], path["y"][-1], "o", ms=3, color=colour)
    ax.set_title(method, fontsize=8)
    ax.set_aspect("equal")
fig.suptitle("Trial 0: agent paths (attacked agent in red)", fontsize=9)
fig.tight_layout()
fig.savefig(out, dpi=120)
print(f"wrote {out}")
