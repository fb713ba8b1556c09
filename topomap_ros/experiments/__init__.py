"""One runner per paper figure; each writes a CSV and a PNG.

Every module listed in :data:`EXPERIMENTS` defines ``DESCRIPTION`` (one line),
``add_arguments(parser)`` and ``run(args) -> int``; ``topomap experiment NAME``
dispatches to it.
"""

EXPERIMENTS = {
    'fig3': 'topomap_ros.experiments.fig3',          # isomorphic rate vs exact ceiling
    'fig4': 'topomap_ros.experiments.fig4',          # first isomorphic trial histogram
    'fig5': 'topomap_ros.experiments.fig5',          # mean |Grams(G, n)|
    'fig7': 'topomap_ros.experiments.fig7',          # sonar particle filter
    'fig9': 'topomap_ros.experiments.fig9',          # colour distance matrices
    'fig10': 'topomap_ros.experiments.fig10',        # colour particle filter
    'pf-ablations': 'topomap_ros.experiments.pf_ablations',  # n=1,3, fused, discrete
    'pf-tradeoff': 'topomap_ros.experiments.pf_tradeoff',    # true vs merged/split scores
}
