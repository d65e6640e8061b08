"""A graph from networkx, a sweep over the attack's size, and a figure: the steady-state
formation error V_inf of each method against the bias of the spoofed broadcast.

    python python/examples/networkx_sweep.py [OUT_DIR]    # default: a temporary folder
"""

import os
import sys
import tempfile

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import networkx as nx  # noqa: E402
import polars as pl  # noqa: E402

import sosh  # noqa: E402

out = sys.argv[1] if len(sys.argv) > 1 else tempfile.mkdtemp(prefix="sosh-nx-")

# Twelve agents on a ring lattice with a few chords, from networkx.
G = nx.circulant_graph(12, [1, 2])
G.add_edges_from([(0, 6), (3, 9)])
base = sosh.Experiment.paper().replace(
    name="networkx_ring",
    trials=8,
    graph=sosh.graph.from_networkx(G),
    trajectories=None,
    method=[{"kind": "none"},
            {"kind": "wmsr", "f": 1, "variant": "standard"},
            {"kind": "huber", "c": 1.0}],
)

# The sweep: the bias [b, b] on agent 2's broadcast, b from 0.1 to 10.
biases = [0.1, 0.3, 1.0, 3.0, 10.0]
swept = sosh.sweep(
    {"axis": [{"paths": ["attack.vector.0", "attack.vector.1"], "values": biases}]},
    base=base, out=os.path.join(out, "sweep"), force=True, quiet=True,
)
summary = swept.summary
print(swept.markdown("summary"))

# V_inf against the bias, one line per method.
vinf = summary.filter(pl.col("metric") == "Vinf")
x_col = next(c for c in vinf.columns if c.startswith("attack.vector"))
fig, ax = plt.subplots(figsize=(5, 3.5))
for (method,), rows in vinf.group_by("method", maintain_order=True):
    rows = rows.sort(x_col)
    ax.plot(rows[x_col], rows["value"], "o-", label=method)
ax.set_xscale("log")
ax.set_yscale("log")
ax.set_xlabel("bias b of the spoofed broadcast [b, b]")
ax.set_ylabel("V_inf (trial mean)")
ax.set_title(f"{G.number_of_nodes()} agents, {G.number_of_edges()} links (networkx)")
ax.legend(fontsize=8)
fig.tight_layout()
figure = os.path.join(out, "vinf_vs_bias.png")
fig.savefig(figure, dpi=120)
print(f"wrote {figure}")
