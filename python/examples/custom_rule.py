"""A method written in NumPy: the median filter of crates/cli/examples/custom_method.rs, run
beside no mitigation and W-MSR on the paper's setup, and written to parquet, a Markdown
table and figures exactly like a built-in method.

    python python/examples/custom_rule.py [OUT_DIR]    # default: a temporary folder
"""

import sys
import tempfile

import numpy as np
import polars as pl

import sosh


class Median(sosh.Rule):
    """Per coordinate, every agent moves against the median of its link errors
    e_ij = x_i - y_j - d_ij, scaled by its degree: u_i = deg_i * median_j e_ij. One spoofed
    neighbour among four moves the median by at most one order statistic."""

    name = "median"

    def control(self, step):
        c = step.context
        e = step.link_errors()                    # (links, dim), agent-major (CSR)
        lo = c.offsets[:-1] + (c.degree - 1) // 2  # the middle order statistics per agent
        hi = c.offsets[:-1] + c.degree // 2
        u = np.empty((c.n, c.dim))
        for d in range(c.dim):
            s = e[np.lexsort((e[:, d], c.agent)), d]   # sorted within each agent's links
            u[:, d] = c.degree * (0.5 * (s[lo] + s[hi]))
        return u


exp = sosh.Experiment.paper().replace(
    name="custom_method",
    trajectories=None,
    method=[{"kind": "none"}, {"kind": "wmsr", "f": 1, "variant": "standard"}],
).with_rules(Median())

result = sosh.run(exp, quiet=True)
print(result.table())
vinf = result.trials.group_by("method", maintain_order=True).agg(pl.col("Vinf").mean())
print(vinf)
out = sys.argv[1] if len(sys.argv) > 1 else tempfile.mkdtemp(prefix="sosh-custom-")
files = result.write(out, force=True)
print(f"wrote {len(files)} files to {out}")
