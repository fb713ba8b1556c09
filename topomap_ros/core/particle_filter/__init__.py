"""Particle filter over (map, place) for noisy fingerprint histories (paper section 5)."""

from topomap_ros.core.particle_filter.filter import *  # noqa: F401,F403
from topomap_ros.core.particle_filter.filter import (  # noqa: F401
    __all__, _cumulative, _GramTerm, _link_groups, _log_deg, _Partition,
    _walk_gram_distances)
