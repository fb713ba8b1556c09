"""Figure 7: the particle filter on simulated sonar traversals of Wean Hall.

200 random traversals of 100 places on the (reconstructed) Wean Hall graph from a random
start, one random sonar recording of the embedded database per visit (section 5.2.2), the
particle filter with 10 particles and n = 5 in replay mode. Outputs in ``--out-dir``:

* ``fig7.csv``: one row per traversal (columns: see
  :mod:`topomap_ros.experiments._pf_common`), including the oracle's partition accuracy
  (Viterbi with the true graph and noise model) and whether the filter's map scores at
  least as high as the ground truth under its own objective;
* ``fig7.png``: (a) histogram of the number of vertices, (b) of the Hausdorff distance;
* on stdout one summary line (isomorphic count, partition and oracle accuracy).
"""

from __future__ import annotations

import argparse

from topomap_ros.experiments import _pf_common, _runner

__all__ = ['DESCRIPTION', 'add_arguments', 'run']

DESCRIPTION = 'Fig. 7: particle filter on 200 simulated sonar traversals (vertices, Hausdorff)'


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of ``topomap experiment fig7``."""
    _runner.add_common_arguments(parser)
    _pf_common.add_pf_arguments(parser)
    _pf_common.add_environment_argument(parser)


def run(args: argparse.Namespace) -> int:
    """Run the experiment; returns the exit code."""
    return _pf_common.run_figure(args, name='fig7', kind='sonar_radius',
                                 title='Fig. 7, sonar', unit=' [m]')
