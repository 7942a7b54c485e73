"""Sensing graphs (paper Sec. III-A): topologies and their matrices.

Vertices are indices 0..n-1; robot ids map onto them in config order. An undirected graph
stores its edges as sorted pairs (i < j); the incidence matrix orients each edge from i (+1)
to j (-1). A directed graph stores each edge (i, j) as given: i senses j (A[i, j] = 1, j is
one of i's neighbours N_i; j need not sense i), as in cyclic pursuit.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np

TOPOLOGIES = ("complete", "ring", "path", "star", "cycle")


@dataclass(frozen=True)
class Graph:
    """A fixed graph on n vertices: undirected, or directed (edge (i, j): i senses j)."""

    n: int
    edges: tuple[tuple[int, int], ...]
    directed: bool = False

    def __post_init__(self) -> None:
        if self.n < 1:
            raise ValueError("a graph needs at least one vertex")
        seen = set()
        for i, j in self.edges:
            if not (0 <= i < self.n and 0 <= j < self.n):
                raise ValueError(f"edge ({i}, {j}) names a vertex outside 0..{self.n - 1}")
            if i == j:
                raise ValueError(f"edge ({i}, {j}) is a self loop")
            key = (i, j) if self.directed else (min(i, j), max(i, j))
            if key in seen:
                raise ValueError(f"edge ({i}, {j}) is listed twice")
            seen.add(key)
        object.__setattr__(self, "edges", tuple(sorted(seen)))
        object.__setattr__(self, "_out", None)

    @cached_property
    def edge_array(self) -> np.ndarray:
        """The edges as an (m, 2) int array, built once (a complete graph of 50 has 1 225)."""
        return np.array(self.edges, int).reshape(-1, 2)

    def adjacency(self) -> np.ndarray:
        """0/1 adjacency matrix A with zero diagonal, A[i, j] = 1 when i senses j (symmetric
        for an undirected graph)."""
        a = np.zeros((self.n, self.n))
        for i, j in self.edges:
            a[i, j] = 1.0
            if not self.directed:
                a[j, i] = 1.0
        return a

    def degree(self) -> np.ndarray:
        """Valence matrix D (diagonal; out-degrees for a directed graph)."""
        return np.diag(self.adjacency().sum(axis=1))

    def laplacian(self) -> np.ndarray:
        """L = D - A."""
        return self.degree() - self.adjacency()

    def incidence(self) -> np.ndarray:
        """n x e incidence matrix B with L = B B^T (undirected graphs)."""
        b = np.zeros((self.n, len(self.edges)))
        for k, (i, j) in enumerate(self.edges):
            b[i, k] = 1.0
            b[j, k] = -1.0
        return b

    def mean_degree(self) -> float:
        """The neighbours a robot senses on average."""
        return (1 if self.directed else 2) * len(self.edges) / self.n

    def neighbours(self, i: int) -> tuple[int, ...]:
        """Sorted neighbour indices N_i: the robots i senses."""
        if self._out is None:  # built once: every robot's agent config and ACL asks
            out = [set() for _ in range(self.n)]
            for a, b in self.edges:
                out[a].add(b)
                if not self.directed:
                    out[b].add(a)
            object.__setattr__(self, "_out", tuple(tuple(sorted(s)) for s in out))
        return self._out[i]

    def is_connected(self) -> bool:
        """True if every vertex is reachable from vertex 0 (breadth-first search), along edges
        of either direction for a directed graph (weakly connected)."""
        adj = self.adjacency()
        if self.directed:
            adj = adj + adj.T
        seen = {0}
        frontier = [0]
        while frontier:
            k = frontier.pop()
            for j in np.flatnonzero(adj[k]):
                if int(j) not in seen:
                    seen.add(int(j))
                    frontier.append(int(j))
        return len(seen) == self.n


def make_graph(kind: str, n: int, edges=None, directed: bool = False) -> Graph:
    """Build a named topology ('complete', 'ring', 'path', 'star') or an explicit edge list.

    ring: i ~ i+1 mod n (needs n >= 3); path: i ~ i+1; star: 0 ~ every other vertex; cycle
    (directed, the cyclic-pursuit graph): i senses i+1 mod n (needs n >= 2). ``directed``: an
    explicit edge list whose edge (i, j) says i senses j.
    """
    if kind == "edges":
        return Graph(n, tuple((int(i), int(j)) for i, j in (edges or ())), directed)
    if kind == "cycle":
        if n < 2:
            raise ValueError("a cycle needs at least 2 robots")
        return Graph(n, tuple((i, (i + 1) % n) for i in range(n)), True)
    if kind == "complete":
        e = [(i, j) for i in range(n) for j in range(i + 1, n)]
    elif kind == "ring":
        if n < 3:
            raise ValueError("a ring needs at least 3 robots")
        e = [(i, (i + 1) % n) for i in range(n)]
    elif kind == "path":
        e = [(i, i + 1) for i in range(n - 1)]
    elif kind == "star":
        e = [(0, j) for j in range(1, n)]
    else:
        raise ValueError(f"unknown topology {kind!r}; expected one of {TOPOLOGIES} or an edge list")
    return Graph(n, tuple(e))
