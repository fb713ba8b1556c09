"""Every stochastic core function takes the same seeds and refuses others clearly."""

import networkx as nx
import numpy as np
import pytest

from topomap_ros.core import environments, gvg, layout, particle_filter, sls, wean_hall
from topomap_ros.core._args import make_rng
from topomap_ros.core.errors import InputError
from topomap_ros.core.fingerprints import FingerprintSpace
from topomap_ros.core.grams import grams_of_history

GAMMA = grams_of_history(list('ABAB'), 3)
CALLS = {
    'sls_trial': lambda seed: sls.sls_trial(GAMMA, 3, seed=seed),
    'random_traversal': lambda seed: environments.random_traversal(
        nx.path_graph(3), 5, seed=seed),
    'assign_labels': lambda seed: environments.assign_labels(4, 0.5, seed=seed),
    'incremental_layout': lambda seed: layout.incremental_layout(nx.path_graph(3), seed=seed),
    'junction_directions': lambda seed: gvg.junction_directions(3, seed=seed),
    'sample_fingerprints': lambda seed: wean_hall.sample_fingerprints(
        [0, 1], 'sonar_radius', seed=seed),
    'ParticleFilter': lambda seed: _filtered(seed),
}


def _filtered(seed):
    pf = particle_filter.ParticleFilter(FingerprintSpace('sonar_radius'), n=3, particles=3,
                                        seed=seed)
    for x in wean_hall.sample_fingerprints([0, 1, 2, 1, 0, 1, 2, 4], 'sonar_radius', seed=0):
        pf.update(x)
    return pf.best(refine=False).assignment


def _comparable(result):
    if isinstance(result, nx.Graph):
        return sorted(map(repr, result.nodes(data=True))), sorted(map(repr, result.edges))
    if isinstance(result, dict):
        return sorted((repr(k), np.asarray(v).tolist()) for k, v in result.items())
    return np.asarray(result).tolist()


@pytest.mark.parametrize('name', sorted(CALLS))
@pytest.mark.parametrize('seed', [1.5, -1, 'x', True])   # were numpy TypeErrors/ValueErrors
def test_a_bad_seed_is_an_input_error(name, seed):
    with pytest.raises(InputError, match='seed must be None, an integer >= 0'):
        CALLS[name](seed)


@pytest.mark.parametrize('name', sorted(CALLS))
def test_the_documented_seeds_are_taken_and_repeat_their_results(name):
    for seed in (None, 0, np.int64(7), np.random.default_rng(3)):
        CALLS[name](seed)
    same = [_comparable(CALLS[name](seed)) for seed in (7, np.int64(7), 7)]
    assert same[0] == same[1] == same[2]
    assert _comparable(CALLS[name](np.random.default_rng(7))) == same[0]


def test_different_seeds_give_different_results():
    differs = {name: _comparable(call(7)) != _comparable(call(8))
               for name, call in CALLS.items()}
    # each of these is random enough that seeds 7 and 8 part at once
    assert all(differs[name] for name in ('random_traversal', 'assign_labels',
                                          'incremental_layout', 'junction_directions',
                                          'sample_fingerprints')), differs


def test_make_rng_is_default_rng_for_what_it_takes():
    assert make_rng(5).random() == np.random.default_rng(5).random()
    assert make_rng([1, 2]).random() == np.random.default_rng([1, 2]).random()
    g = np.random.default_rng(0)
    assert make_rng(g) is g
    with pytest.raises(InputError):
        make_rng([1, -2])
