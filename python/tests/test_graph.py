"""Graphs from Python: networkx graphs, edge lists and adjacency arrays round-trip through the
config's `graph = { kind = "edges" }` and the simulator's own graph code."""

from __future__ import annotations

import networkx as nx
import numpy as np
import pytest

import sosh


def edge_set(G):
    return {tuple(sorted(e)) for e in G.edges()}


def test_networkx_round_trip():
    G = nx.random_geometric_graph(30, 0.35, seed=4)
    spec = sosh.graph.from_networkx(G)
    assert spec["kind"] == "edges" and spec["n"] == 30
    back = sosh.graph.to_networkx(spec)
    assert sorted(back.nodes) == list(range(30))
    assert edge_set(back) == edge_set(G)
    # Through an experiment run on it.
    exp = sosh.Experiment.paper().replace(graph=spec, trials=2,
                                          method=[{"kind": "none"}])
    assert edge_set(sosh.graph.to_networkx(exp)) == edge_set(G)
    result = sosh.run(exp, trajectories=True, quiet=True)
    links = result.trajectories.filter(result.trajectories["neighbor"].is_not_null()
                                       & (result.trajectories["k"] == 0))
    assert links.height == 2 * G.number_of_edges()


def test_networkx_labels_map_to_node_order():
    G = nx.Graph([("a", "b"), ("b", "c"), ("c", "a"), ("c", "d")])
    spec = sosh.graph.from_networkx(G)
    order = list(G.nodes)
    want = {tuple(sorted((order.index(u), order.index(v)))) for u, v in G.edges()}
    assert {tuple(e) for e in spec["edges"]} == want


def test_adjacency_and_edge_lists():
    A = nx.to_numpy_array(nx.petersen_graph())
    spec = sosh.graph.from_adjacency(A)
    n, e = sosh.graph.edges(spec)
    assert n == 10 and e.shape == (15, 2) and e.dtype == np.int64
    assert (e[:, 0] < e[:, 1]).all()
    assert sosh.graph.from_edges(e) == spec
    with pytest.raises(ValueError, match="symmetric"):
        sosh.graph.from_adjacency(np.triu(A))
    with pytest.raises(ValueError, match="self-loops"):
        sosh.graph.from_adjacency(A + np.eye(10))


def test_families_come_from_the_simulator():
    n, e = sosh.graph.edges({"kind": "circulant", "n": 12, "k": 2})
    assert n == 12 and len(e) == 24
    G = sosh.graph.to_networkx({"kind": "grid", "rows": 3, "cols": 4})
    assert nx.is_isomorphic(G, nx.grid_2d_graph(3, 4))
    with pytest.raises(sosh.ConfigError) as err:
        sosh.graph.edges({"kind": "circulant", "n": 5, "k": 9})
    assert err.value.key == "graph.k"
    with pytest.raises(sosh.ConfigError) as err:
        sosh.graph.edges({"kind": "edges", "n": 3, "edges": [[0, 5]]})
    assert err.value.key.startswith("graph")
