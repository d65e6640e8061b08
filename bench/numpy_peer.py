#!/usr/bin/env python3
"""NumPy peer of sosh's simulator, for `cargo xtask bench`.

The same dynamics as sosh (paper, Simulation Setup): x_i[k+1] = x_i[k] - dt * u_i with
u_i = sum_j w_ij (x_i - y_j - d_ij), written the way a competent NumPy user writes it:
deviation coordinates z = x - p, every trial of a workload vectorised in one array
(trials, agents, dim), neighbour values gathered through the CSR index arrays and
reduced with np.add.reduceat, W-MSR by np.sort / np.argsort over a padded
(trials, agents, max_degree) block.

Usage: numpy_peer.py WORKLOAD --n N [--k K | --radius R] --steps S --trials T
                      --methods none,huber,wmsr_standard,... [--json]

Prints one JSON line per method: {"method", "seconds", "edge_updates", "v_final"}.
"""

import argparse
import json
import math
import time

import numpy as np


def circulant(n, k):
    """Ring lattice: i linked to i±1..i±k (mod n). CSR (offsets, targets), ascending."""
    rows = []
    for i in range(n):
        nb = sorted({(i + s) % n for s in range(-k, k + 1) if s != 0})
        rows.append(nb)
    return to_csr(rows)


def complete(n):
    return to_csr([[j for j in range(n) if j != i] for i in range(n)])


def random_geometric(n, radius, seed):
    rng = np.random.default_rng(seed)
    pts = rng.random((n, 2))
    cell = max(radius, 1e-9)
    grid = {}
    for i, (a, b) in enumerate(pts):
        grid.setdefault((int(a / cell), int(b / cell)), []).append(i)
    rows = [[] for _ in range(n)]
    for (cx, cy), members in grid.items():
        near = []
        for dx in (-1, 0, 1):
            for dy in (-1, 0, 1):
                near.extend(grid.get((cx + dx, cy + dy), []))
        near = np.array(near)
        for i in members:
            d = np.hypot(*(pts[near] - pts[i]).T)
            rows[i] = sorted(int(j) for j in near[(d <= radius) & (near != i)])
    return to_csr(rows)


def to_csr(rows):
    offsets = np.zeros(len(rows) + 1, dtype=np.int64)
    offsets[1:] = np.cumsum([len(r) for r in rows])
    targets = np.array([j for r in rows for j in r], dtype=np.int64)
    return offsets, targets


def polygon(n):
    a = 2 * np.pi * np.arange(n) / n
    return np.stack([np.cos(a), np.sin(a)], axis=1)


class Sim:
    def __init__(self, offsets, targets, trials, dt, attacker, bias, seed):
        self.offsets, self.targets = offsets, targets
        self.n = len(offsets) - 1
        self.deg = np.diff(offsets)
        self.rows = np.repeat(np.arange(self.n), self.deg)
        self.p = polygon(self.n)
        self.dt = dt
        self.trials = trials
        self.attacker = attacker
        self.bias = np.asarray(bias, dtype=float)
        # Links that carry the attacker's broadcast.
        self.spoofed = np.nonzero(targets == attacker)[0]
        rng = np.random.default_rng(seed)
        self.x0 = rng.uniform(-0.5, 1.5, size=(trials, self.n, 2))
        # Padded (agents, max_degree) layout for the sorting rules.
        self.maxdeg = int(self.deg.max())
        self.slot = np.arange(len(targets)) - np.repeat(offsets[:-1], self.deg)
        self.valid = np.zeros((self.n, self.maxdeg), dtype=bool)
        self.valid[self.rows, self.slot] = True
        # d_ij = p_i - p_j per link, for the distance variant.
        self.d = self.p[self.rows] - self.p[targets]

    def formation_error(self, z):
        w = z - z.mean(axis=1, keepdims=True)
        return 0.5 * self.n * np.einsum("tnd,tnd->t", w, w)

    def gathered(self, z, oracle=None):
        g = z[:, self.targets, :]
        if oracle is None:
            g[:, self.spoofed, :] += self.bias
        else:
            gamma, m = oracle
            xa = z[:, self.attacker, :] + self.p[self.attacker]
            r = np.linalg.norm(xa, axis=1, keepdims=True)
            g[:, self.spoofed, :] = ((gamma + 0.5 * m * r) * xa - self.p[self.attacker])[:, None, :]
        return g

    def reduce(self, e):
        return np.add.reduceat(e, self.offsets[:-1], axis=1)

    def pad(self, a, fill):
        out = np.full((self.trials, self.n, self.maxdeg) + a.shape[2:], fill)
        out[:, self.rows, self.slot] = a
        return out

    def control(self, method, z):
        zi = z[:, self.rows, :]
        if method == "none":
            return self.reduce(zi - self.gathered(z))
        if method == "sosh_oracle":
            return self.reduce(zi - self.gathered(z, oracle=(0.3, 0.5)))
        if method == "huber":
            e = zi - self.gathered(z)
            norm = np.linalg.norm(e, axis=2, keepdims=True)
            w = np.minimum(1.0, 1.0 / np.maximum(norm, 1e-300))
            return self.reduce(w * e)
        if method.startswith("wmsr_"):
            return self.wmsr(method[5:], z, zi, self.gathered(z))
        raise ValueError(method)

    def wmsr(self, variant, z, zi, g, f=1):
        deg = self.deg[None, :, None]
        r = np.arange(self.maxdeg)[None, None, :]
        if variant in ("standard", "trimmed"):
            u = np.zeros_like(z)
            for c in range(2):
                v = np.sort(self.pad(g[:, :, c], np.inf), axis=2)
                own = z[:, :, c][:, :, None]
                valid = r < deg
                if variant == "standard":
                    below = np.minimum((valid & (v < own)).sum(axis=2, keepdims=True), f)
                    above = np.minimum((valid & (v > own)).sum(axis=2, keepdims=True), f)
                    drop = (r < below) | (r >= deg - above)
                else:
                    drop = (r < f) | (r >= deg - f) | (deg <= 2 * f)
                keep = valid & ~drop
                u[:, :, c] = np.where(keep, own - v, 0.0).sum(axis=2)
            return u
        e = zi - g
        key = np.linalg.norm(e + self.d if variant == "distance" else e, axis=2)
        order = np.argsort(self.pad(key, np.inf), axis=2, kind="stable")
        pe = self.pad(e, 0.0)
        sorted_e = np.take_along_axis(pe, order[..., None], axis=2)
        keep = (r < deg) & (r >= f) & (r < deg - f) & (deg > 2 * f)
        return (sorted_e * keep[..., None]).sum(axis=2)

    def run(self, method, steps):
        z = self.x0 - self.p
        v = self.formation_error(z)
        for _ in range(steps):
            z = z - self.dt * self.control(method, z)
            v = self.formation_error(z)
        return v


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("workload")
    ap.add_argument("--graph", default="circulant")
    ap.add_argument("--n", type=int, required=True)
    ap.add_argument("--k", type=int, default=5)
    ap.add_argument("--radius", type=float, default=0.0)
    ap.add_argument("--steps", type=int, required=True)
    ap.add_argument("--trials", type=int, required=True)
    ap.add_argument("--dt", type=float, default=0.05)
    ap.add_argument("--methods", required=True)
    args = ap.parse_args()
    if args.graph == "circulant":
        offsets, targets = circulant(args.n, args.k)
    elif args.graph == "complete":
        offsets, targets = complete(args.n)
    else:
        offsets, targets = random_geometric(args.n, args.radius, 7)
    attacker = 2 % args.n
    for method in args.methods.split(","):
        sim = Sim(offsets, targets, args.trials, args.dt, attacker, [3.0, 3.0], 1)
        t0 = time.perf_counter()
        v = sim.run(method, args.steps)
        seconds = time.perf_counter() - t0
        print(json.dumps({
            "workload": args.workload,
            "method": method,
            "seconds": seconds,
            "edge_updates": int(args.trials * args.steps * len(targets)),
            "v_final": float(np.mean(v)),
        }), flush=True)


if __name__ == "__main__":
    main()
