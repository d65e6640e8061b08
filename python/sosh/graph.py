"""Graphs from Python: networkx graphs, edge lists and adjacency arrays as the config's
``graph = { kind = "edges", n = ..., edges = [[i, j], ...] }``, and any config graph back as
an edge array or a networkx graph (built by the simulator's own graph code).

Node ``i`` of the config is the ``i``-th node of ``G.nodes`` (networkx), the ``i``-th row of
an adjacency array, or node ``i`` of an edge list.
"""

from __future__ import annotations

from typing import Any, Dict, Iterable, Mapping, Optional, Sequence, Tuple, Union

import numpy as np

from . import _sosh

__all__ = ["from_networkx", "from_edges", "from_adjacency", "edges", "to_networkx"]


def from_edges(edges: Union[Iterable[Sequence[int]], np.ndarray],
               n: Optional[int] = None) -> Dict[str, Any]:
    """The ``graph`` table of an undirected edge list ``[(i, j), ...]`` (or an (E, 2) array)
    on nodes ``0..n-1`` (default: one more than the largest node)."""
    arr = np.asarray(list(edges) if not isinstance(edges, np.ndarray) else edges)
    if arr.size == 0:
        arr = arr.reshape(0, 2)
    if arr.ndim != 2 or arr.shape[1] != 2:
        raise ValueError(f"edges must be pairs [i, j], got an array of shape {arr.shape}")
    if not np.issubdtype(arr.dtype, np.integer):
        raise ValueError(f"edges must be integer node indices, got {arr.dtype}")
    if n is None:
        n = int(arr.max()) + 1 if arr.size else 0
    return {"kind": "edges", "n": int(n), "edges": arr.astype(np.int64).tolist()}


def from_adjacency(adjacency: Any) -> Dict[str, Any]:
    """The ``graph`` table of a symmetric adjacency array (N x N; any nonzero entry is an
    edge, the diagonal must be zero: links are unweighted and undirected)."""
    a = np.asarray(adjacency)
    if a.ndim != 2 or a.shape[0] != a.shape[1]:
        raise ValueError(f"an adjacency array is square, got shape {a.shape}")
    nz = a != 0
    if not np.array_equal(nz, nz.T):
        raise ValueError("the adjacency array is not symmetric: sosh's links are undirected")
    if nz.diagonal().any():
        raise ValueError("the adjacency array has self-loops (nonzero diagonal)")
    i, j = np.nonzero(np.triu(nz, k=1))
    return from_edges(np.stack([i, j], axis=1), n=a.shape[0])


def from_networkx(G: Any) -> Dict[str, Any]:
    """The ``graph`` table of an undirected networkx graph; node ``i`` is ``list(G.nodes)[i]``
    (edge weights and attributes are ignored; self-loops and directed graphs are refused)."""
    if G.is_directed():
        raise ValueError("sosh's links are undirected: pass G.to_undirected()")
    nodes = list(G.nodes)
    index = {v: i for i, v in enumerate(nodes)}
    pairs = []
    for u, v in G.edges():
        if u == v:
            raise ValueError(f"self-loop at node {u!r}")
        a, b = index[u], index[v]
        pairs.append((min(a, b), max(a, b)))
    return from_edges(sorted(set(pairs)), n=len(nodes))


def _spec(graph: Any) -> Mapping[str, Any]:
    from ._experiment import Experiment

    if isinstance(graph, Experiment):
        return graph.to_dict()["graph"]
    return graph


def edges(graph: Any) -> Tuple[int, np.ndarray]:
    """``(n, edges)`` of any config graph (a ``graph`` table such as
    ``{"kind": "circulant", "n": 100, "k": 5}``, or an :class:`sosh.Experiment`), as the
    simulator builds it: ``edges`` is an (E, 2) int64 array of ``[i, j]``, ``i < j``."""
    n, e = _sosh.graph_edges(dict(_spec(graph)))
    return int(n), e


def to_networkx(graph: Any) -> Any:
    """A networkx ``Graph`` on nodes ``0..n-1`` of any config graph (see :func:`edges`)."""
    import networkx as nx

    n, e = edges(graph)
    G = nx.Graph()
    G.add_nodes_from(range(n))
    G.add_edges_from(map(tuple, e.tolist()))
    return G
