"""Ranges of the particle filter's parameters, shared by the core, the CLI and the mapper.

A module of its own (no imports), so that the command-line parsers can check values
without loading the filter.
"""

__all__ = ['MIN_SIGMA', 'MAX_SIGMA', 'MAX_WEIGHT', 'MAX_PARTICLES', 'MAX_WHITEN_ROUNDS']

#: Smallest sigma_l and sigma_c: below, 1 / sigma^2 and (d / sigma)^2 overflow or lose
#: every weight to underflow (a sigma of 1e-6 typical spreads is already a step function).
MIN_SIGMA = 1e-6
#: Largest sigma and term weight (walk, edge, unseen-gram): beyond, the squares overflow
#: and a term swamps every other by hundreds of orders of magnitude.
MAX_SIGMA = MAX_WEIGHT = 1e6
#: Most particles the tools accept (the CLI and the mapper): beyond, the filter's arrays
#: alone need gigabytes.
MAX_PARTICLES = 10_000
#: Most rounds of the hard-EM label metric (``whiten_labels`` of the filter's
#: ``induce_pf``); on tuning traversals a second round changed almost nothing.
MAX_WHITEN_ROUNDS = 10
