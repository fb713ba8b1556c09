"""Every stochastic core function takes the same seeds and refuses others clearly."""

import networkx as nx
import numpy as np
import pytest

from topomap_ros.core import environments, gvg, layout, particle_filter, sls, wean_hall
from topomap_ros.core._rng import make_rng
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
    'ParticleFilter': lambda seed: particle_filter.ParticleFilter(
        FingerprintSpace('sonar_radius'), n=3, seed=seed),
}


@pytest.mark.parametrize('name', sorted(CALLS))
@pytest.mark.parametrize('seed', [1.5, -1, 'x', True])   # were numpy TypeErrors/ValueErrors
def test_a_bad_seed_is_an_input_error(name, seed):
    with pytest.raises(InputError, match='seed must be None, an integer >= 0'):
        CALLS[name](seed)


@pytest.mark.parametrize('name', sorted(CALLS))
def test_the_documented_seeds_are_taken(name):
    for seed in (None, 0, np.int64(7), np.random.default_rng(3)):
        CALLS[name](seed)


def test_make_rng_is_default_rng_for_what_it_takes():
    assert make_rng(5).random() == np.random.default_rng(5).random()
    assert make_rng([1, 2]).random() == np.random.default_rng([1, 2]).random()
    g = np.random.default_rng(0)
    assert make_rng(g) is g
    with pytest.raises(InputError):
        make_rng([1, -2])
