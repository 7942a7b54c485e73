import numpy as np
import pytest

from fleet.control.graph import Graph, make_graph


@pytest.mark.parametrize("kind,n,m", [("complete", 5, 10), ("ring", 5, 5), ("path", 5, 4), ("star", 5, 4)])
def test_topologies_edge_counts_and_connected(kind, n, m):
    g = make_graph(kind, n)
    assert len(g.edges) == m
    assert g.is_connected()


def test_laplacian_is_incidence_product_and_has_ones_kernel():
    for kind in ("complete", "ring", "path", "star"):
        g = make_graph(kind, 6)
        b = g.incidence()
        assert np.allclose(g.laplacian(), b @ b.T)
        assert np.allclose(g.laplacian() @ np.ones(6), 0)
        eig = np.linalg.eigvalsh(g.laplacian())
        assert np.sum(np.abs(eig) < 1e-9) == 1  # one component


def test_ring_neighbours_wrap():
    g = make_graph("ring", 5)
    assert g.neighbours(0) == (1, 4)
    assert g.neighbours(2) == (1, 3)


def test_disconnected_graph_detected():
    g = Graph(4, ((0, 1), (2, 3)))
    assert not g.is_connected()


@pytest.mark.parametrize("edges,match", [(((0, 0),), "self loop"), (((0, 1), (1, 0)), "twice"), (((0, 9),), "outside")])
def test_bad_edges_refused(edges, match):
    with pytest.raises(ValueError, match=match):
        Graph(3, edges)


def test_ring_needs_three():
    with pytest.raises(ValueError, match="at least 3"):
        make_graph("ring", 2)
