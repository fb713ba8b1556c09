"""Tests of topomap_ros.core.environments."""

from collections import Counter

import networkx as nx
import numpy as np
import pytest

from topomap_ros.core.environments import (
    assign_labels, grid_edges, grid_environment, history_of, random_hamiltonian_path,
    random_spanning_tree, random_traversal)
from topomap_ros.core.errors import InputError


def same_graph(G1, G2):
    return (list(G1.nodes(data=True)) == list(G2.nodes(data=True))
            and sorted(G1.edges) == sorted(G2.edges))


@pytest.mark.parametrize('nv', [25, 36, 49, 100])
@pytest.mark.parametrize('density', ['full', 'half', 'minimal'])
@pytest.mark.parametrize('ratio', [0.5, 0.75, 1.0])
def test_grid_environment_shape(nv, density, ratio):
    G = grid_environment(nv, density, ratio, seed=nv + int(ratio * 100))
    side = int(round(nv ** 0.5))
    assert G.number_of_nodes() == nv and nx.is_connected(G)
    full = set(grid_edges(side))
    assert all(tuple(sorted(e)) in full for e in G.edges)
    for v, data in G.nodes(data=True):
        assert data['pos'] == divmod(v, side)
    degs = [d for _, d in G.degree]
    if density == 'full':
        assert G.number_of_edges() == 2 * side * (side - 1)
    elif density == 'half':
        assert G.number_of_edges() == max(round(len(full) / 2), nv - 1) == nv - 1
    else:
        assert G.number_of_edges() == nv - 1 and max(degs) <= 2
    labels = Counter(d['label'] for _, d in G.nodes(data=True))
    k = int(np.floor(ratio * nv + 0.5))
    assert set(labels) == {f'L{i}' for i in range(k)}


def test_the_smallest_grid_is_2_by_2_and_a_grid_needs_a_square_number():
    G = grid_environment(4, 'full', 1.0, seed=0)
    assert sorted(G.edges) == [(0, 1), (0, 2), (1, 3), (2, 3)]         # a 4-cycle
    for bad in (1, 5, 8):
        with pytest.raises(InputError, match=f'n_vertices must be a square number >= 4 '
                                             fr'\(side x side grid\), got {bad}'):
            grid_environment(bad, 'full', 1.0, seed=0)


def test_half_n_edges_override():
    G = grid_environment(25, 'half', 1.0, seed=3, n_edges=32)
    assert G.number_of_edges() == 32 and nx.is_connected(G)
    T = grid_environment(25, 'half', 1.0, seed=3, n_edges=24)    # the fewest: a tree
    assert T.number_of_edges() == 24 and nx.is_tree(T)
    with pytest.raises(InputError, match=r'n_edges must be an integer in \[24, 40\], got 23'):
        grid_environment(25, 'half', 1.0, seed=3, n_edges=23)
    with pytest.raises(InputError, match="n_edges applies only to density 'half'"):
        grid_environment(25, 'full', 1.0, seed=3, n_edges=30)


def test_seeded_reproducible_and_varied():
    for density in ('full', 'half', 'minimal'):
        a = grid_environment(36, density, 0.5, seed=11)
        b = grid_environment(36, density, 0.5, seed=11)
        c = grid_environment(36, density, 0.5, seed=12)
        assert same_graph(a, b)
        assert not same_graph(a, c)
    g = np.random.default_rng(5)
    assert grid_environment(25, 'half', 1.0, seed=g).number_of_nodes() == 25


@pytest.mark.parametrize('args', [(24, 'full', 1.0), (1, 'full', 1.0), (25, 'dense', 1.0),
                                  (25, 'full', 0.0), (25, 'full', 1.5), (25.0, 'full', 1.0)])
def test_bad_arguments(args):
    with pytest.raises(InputError):
        grid_environment(*args, seed=0)


def test_hamiltonian_path_is_valid_and_random():
    paths = set()
    for s in range(5):
        p = random_hamiltonian_path(6, seed=s)
        assert sorted(p) == list(range(36))
        for a, b in zip(p, p[1:]):
            (r1, c1), (r2, c2) = divmod(a, 6), divmod(b, 6)
            assert abs(r1 - r2) + abs(c1 - c2) == 1
        paths.add(tuple(p))
    assert len(paths) == 5


def test_spanning_tree():
    G = nx.grid_2d_graph(5, 5)
    T = nx.Graph(random_spanning_tree(G, seed=2))
    assert T.number_of_edges() == 24 and nx.is_tree(T) and set(T) == set(G)
    with pytest.raises(InputError):
        random_spanning_tree(nx.empty_graph(3), seed=0)


def test_spanning_tree_refuses_a_directed_graph():
    with pytest.raises(InputError, match='undirected'):   # was NetworkXNotImplemented
        random_spanning_tree(nx.DiGraph([(0, 1)]), seed=0)


def test_assign_labels():
    labs = assign_labels(25, 0.5, seed=0)  # 12.5 rounds up to 13 labels
    assert set(labs) == {f'L{i}' for i in range(13)}
    assert sorted(assign_labels(9, 1.0, seed=0)) == sorted(f'L{i}' for i in range(9))
    # random: which vertex gets which label changes with the seed (not L0, L1, ... first)
    firsts = {assign_labels(9, 1.0, seed=s)[0] for s in range(20)}
    assert len(firsts) >= 5


def test_random_traversal():
    G = grid_environment(25, 'full', 1.0, seed=0)
    w = random_traversal(G, 200, seed=4)
    assert len(w) == 200 and w == random_traversal(G, 200, seed=4)
    assert all(G.has_edge(a, b) for a, b in zip(w, w[1:]))
    assert random_traversal(G, 5, start=7, seed=1)[0] == 7
    assert random_traversal(G, 1, start=3, seed=1) == [3]
    # U-turns happen (about a quarter of the steps on a grid)
    assert any(a == c for a, c in zip(w, w[2:]))
    # exhaustive exploration: a long walk visits every vertex
    assert set(random_traversal(G, 2000, seed=1)) == set(G)
    hist = history_of(G, w)
    assert hist == [G.nodes[v]['label'] for v in w]


def test_random_traversal_uniform_next():
    G = nx.star_graph(3)  # centre 0 with leaves 1, 2, 3
    w = random_traversal(G, 3001, start=0, seed=9)
    leaves = Counter(w[1::2])
    assert set(leaves) == {1, 2, 3}
    assert all(abs(c / 1500 - 1 / 3) < 0.05 for c in leaves.values())


def test_random_traversal_bad():
    G = nx.Graph()
    G.add_node(0, label='A')
    with pytest.raises(InputError):
        random_traversal(G, 3, seed=0)
    with pytest.raises(InputError):
        random_traversal(G, 0, seed=0)
    with pytest.raises(InputError):
        random_traversal(G, 1, start=5, seed=0)
    with pytest.raises(InputError):
        history_of(G, [0, 1])


@pytest.mark.parametrize('call, words', [
    (lambda: assign_labels(0, 0.5), 'n_vertices must be an integer >= 1'),  # numpy error
    (lambda: random_hamiltonian_path(-2), 'side must be an integer >= 1'),   # IndexError
    (lambda: random_hamiltonian_path(0), 'side must be an integer >= 1'),    # []
    (lambda: random_hamiltonian_path(3, moves=-1), 'moves must be an integer >= 0'),
    (lambda: grid_edges(2.5), 'side must be an integer >= 1'),
])
def test_sizes_are_whole_numbers_in_range(call, words):
    with pytest.raises(InputError, match=words):
        call()


def is_hamiltonian_path(p, side):
    adjacent = all(abs(a // side - b // side) + abs(a % side - b % side) == 1
                   for a, b in zip(p, p[1:]))
    return adjacent and sorted(p) == list(range(side * side))


def test_hamiltonian_path_starts_as_a_snake_and_every_move_keeps_it_valid():
    assert random_hamiltonian_path(4, moves=0, seed=0) == [
        0, 1, 2, 3, 7, 6, 5, 4, 8, 9, 10, 11, 15, 14, 13, 12]
    for moves in (1, 2, 5, 20):
        for s in range(4):
            assert is_hamiltonian_path(random_hamiltonian_path(4, moves=moves, seed=s), 4)


def test_hamiltonian_path_moves_both_ends():
    # backbite moves act on a randomly chosen end: neither end stays where the snake
    # put it (0 and 30 on a 6 x 6 grid)
    paths = [random_hamiltonian_path(6, seed=s) for s in range(10)]
    assert len({p[0] for p in paths}) > 1 and len({p[-1] for p in paths}) > 1
    assert len({frozenset((p[0], p[-1])) for p in paths}) > 1
    assert not all({p[0], p[-1]} & {0, 30} for p in paths)


@pytest.mark.parametrize('side', [1, 2])
def test_hamiltonian_paths_of_tiny_grids(side):
    for s in range(3):
        assert is_hamiltonian_path(random_hamiltonian_path(side, seed=s), side)
    assert random_hamiltonian_path(1, seed=0) == [0]


def test_a_tiny_label_ratio_still_gives_one_label():
    # 0.01 * 25 = 0.25 rounds to 0 labels; at least one is used
    assert assign_labels(25, 0.01, seed=0) == ['L0'] * 25
    G = grid_environment(25, 'full', 0.01, seed=0)
    assert {lab for _, lab in G.nodes(data='label')} == {'L0'}


def test_half_n_edges_may_be_every_grid_edge():
    G = grid_environment(25, 'half', 1.0, seed=3, n_edges=40)
    assert sorted(G.edges) == sorted(grid_edges(5))
    with pytest.raises(InputError, match='n_edges'):
        grid_environment(25, 'half', 1.0, seed=3, n_edges=41)
