"""The ``topomap`` command: induce, compare, draw and evaluate maps, list n-grams, run experiments.

Commands (a fixed contract: scripts rely on them; README.md, section "The topomap command")::

    topomap induce --grams FILE --n N [--method sls|exact] [...] --out MAP
    topomap induce --history FILE --n N [--method sls|exact] [...] --out MAP
    topomap induce --fingerprints FILE --method pf --n N [--particles P] [...] --out MAP
    topomap isomorphic A.json B.json [--atol TOL]    (or .graphml maps)
    topomap grams --graph G.json --n N [--count] [--out FILE]   (or a .graphml map)
    topomap draw MAP --out PICTURE [--truth G.json [--true-places FILE]]
    topomap evaluate MAP --truth G.json [--true-places FILE] [--json]
    topomap environment --kind KIND --out FILE      (the Wean Hall database as a file)
    topomap experiment NAME [options] | topomap experiment --list

Exit codes: 0 done; 1 no consistent map found (SLS: none within the restarts;
exact: proven that none exists, or the time limit hit before any was found;
``isomorphic``: the maps differ); 2 bad input, reported as one line
``topomap: error: ...`` on stderr without a traceback, or a standard output that
cannot be written (a full disk). A closed pipe (``| head -1``) ends quietly with 0.

``--out -`` is standard output for the commands that write one file (induce, grams,
environment; their summary line then goes to stderr); ``draw`` and the experiments'
``--out-dir`` refuse it (exit 2).
"""

from __future__ import annotations

import argparse
import contextlib
import errno
import importlib
import json
import logging
import math
import os
import re
import sys
import tempfile
import time
import warnings
from collections.abc import Callable, Hashable, Iterator, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from topomap_ros import __version__
from topomap_ros._cli_util import (EXIT_INPUT, MAX_RESTARTS, count_arg, count_upto,
                                   discard_stdout, floor_size, integer_arg, map_size,
                                   non_negative_arg,
                                   one_line_parser, particles_arg, picture_arg, plural,
                                   positive_arg, probe_writable, seed_arg, sigma_arg, warn,
                                   weight_arg, whiten_arg)
from topomap_ros.core import mapio
from topomap_ros.core.bounds import MAX_WHITEN_ROUNDS
from topomap_ros.core.errors import InputError

__all__ = ['main', 'build_parser', 'track_history']

#: Longest grams: ``grams --count`` takes seconds per 100000 of n and prints a number of
#: as many digits; no induction needs grams of thousands of places.
MAX_N = 9999

_log = logging.getLogger('topomap')

SCHEMA = 'topomap_ros/map/1'

EXIT_OK, EXIT_FAILURE = 0, 1

#: Most distinct n-grams ``grams`` lists (bounded by the walks and by labels ** n):
#: listing holds them all at once, about 500 bytes each (2 million: ~1 GB, ~15 s);
#: beyond it ``--count`` is the way.
MAX_LISTED_GRAMS = 2_000_000

_INDUCE_EPILOG = """\
methods:
  sls    Algorithm 1 (merge n-grams) with --restarts restarts; keeps the smallest
         consistent map. Exit 1 if no restart produced a consistent map.
  exact  smallest n-consistent map by SAT, with a certificate. Optimal -> exit 0.
         Time limit hit with a consistent (not proven smallest) map -> the map is
         written with "optimal": false, a warning goes to stderr, exit 0.
         Time limit hit before any consistent map, or proven that none exists
         (e.g. grams no graph can produce) -> exit 1, nothing written.
  pf     particle filter over (map, place) (section 5) from a fingerprint history
         (--fingerprints; the default there) or from a label history (--history,
         labels as one-hot fingerprints); writes the best particle's map and its
         assignment. Not with --grams.

With --history the map carries "assignment": the map vertex of every history
step, found by tracking the history as a walk in the map (labels must match,
consecutive steps adjacent). If several walks fit, the one chosen ends at the
smallest vertex id and, walking back, always steps to the smallest-id vertex;
"assignment_unique" says whether the walk was the only one. If no walk fits
(possible: n-consistency constrains n-grams, not the whole history) the
assignment is omitted with a warning.

--seed defaults to a fresh random seed; the seed used is stored in the map.
An --out ending in .graphml writes GraphML instead of map JSON.

inputs:
  --history  a file named *.json is a JSON list of labels; any other file is a
             JSON list if its whole content is one, else one label per line
             (so a text history of labels like [A] stays text).
  --fingerprints  JSON {"fingerprints": [[...], ...]} or a .npy array (T, D);
             the row length D says what a row is, and it is checked as such:
               D = 1    a sonar free-disc radius in metres, in (0, 100]
                        (sonar_radius)
               D = 125  a 3-D RGB histogram, 5 bins per channel, bins >= 0
                        summing to 1 (rgb_hist_5x5x5)
               D = 126  both fused: the radius, then the 125 bins
                        (chromaticity histograms, rgb_chroma_5x5x5, have the same
                        lengths: say --kind rgb_chroma_5x5x5 or
                        sonar_radius+rgb_chroma_5x5x5)
               other D  plain vectors (max-abs distance, scale 1: --sigma-l is
                        in the vectors' own units, e.g. 20 for a within-place
                        spread of 20 mm in millimetres); --kind vector reads rows
                        of any D so (vector_D, as a map's "kind" names them)
"""


#: ArgumentParser whose usage errors are one line on stderr and exit code 2.
_Parser = one_line_parser('topomap')


# --------------------------------------------------------------------------- helpers

def _check_n(n: int) -> int:
    if not (1 <= n <= MAX_N and n % 2 == 1):
        raise InputError(f'--n must be odd and in 1..{MAX_N}, got {n}')
    return n


#: ``--out -``: standard output, as command-line tools take it.
STDOUT = '-'


def _check_out(path: str, inputs: dict[str, str | None] | None = None) -> Path | None:
    """Fail before any work if ``path`` cannot be written or is one of the ``inputs``.

    ``inputs`` maps an option name to the file it names (None: not given). ``-`` is
    standard output: None.
    """
    if path == STDOUT:
        return None
    if path.endswith(('/', os.sep)):      # Path() would drop the slash and write a file
        raise InputError(f'--out {path}: names a folder, expected a file name')
    p = Path(path)
    for option, name in (inputs or {}).items():
        if name is not None and _same_file(p, Path(name)):
            raise InputError(f'--out {path}: is the {option} file it reads; '
                             f'name another output')
    try:
        # refuses a FIFO, a device, a directory; a link is written through
        target = mapio.replace_target(p, name=f'--out {path}')
    except OSError as exc:
        raise InputError(f'--out {path}: cannot write ({exc.strerror or exc})') from None
    if target == Path(os.path.abspath(p)):
        parent = p.parent if str(p.parent) else Path('.')
    else:                         # a link: its target's folder is written
        parent = target.parent
    if not parent.is_dir():
        raise InputError(f'--out {path}: folder {parent} does not exist')
    try:                          # before any work
        probe_writable(parent)
    except OSError as exc:
        raise InputError(f'--out {path}: cannot write in {parent} '
                         f'({exc.strerror or exc})') from None
    return p


def _write_stdout(write: Callable[[Path], Any]) -> None:
    """What ``write(path)`` writes to a file, on standard output: the file writers' checks
    hold, and a failed write prints nothing."""
    with tempfile.TemporaryDirectory(prefix='topomap_') as tmp:
        path = Path(tmp) / 'out.json'
        write(path)
        text = path.read_text(encoding='utf-8')
    sys.stdout.write(text)


def _summary(out: Path | None, text: str) -> None:
    """``OUT: text`` on stdout; on stderr when the output itself went to stdout."""
    if out is None:
        print(f'standard output: {text}', file=sys.stderr)
    else:
        print(f'{out}: {text}')


def _same_file(a: Path, b: Path) -> bool:
    try:
        return os.path.samefile(a, b)
    except OSError:               # either is missing: the out file is not the input
        return False


_warn = warn


def _node_order(G: Any) -> dict[Hashable, int]:
    nodes = list(G.nodes)
    try:
        ordered = sorted(nodes)
    except TypeError:
        ordered = sorted(nodes, key=repr)
    return {v: i for i, v in enumerate(ordered)}


def track_history(G: Any, history: Sequence[Hashable]) -> tuple[list[Hashable] | None, bool]:
    """Find a walk in ``G`` whose labels are ``history``.

    Forward pass: the set of vertices that can be occupied at step ``t`` (label
    matches and a neighbour was possible at ``t - 1``), with walk counts capped
    at 2; backward pass: end at the smallest vertex id, step back to the
    smallest-id possible neighbour. O(T * |E|).

    Parameters
    ----------
    G : networkx.Graph
        Map with node attribute ``label`` (hashable labels).
    history : sequence
        Labels in order.

    Returns
    -------
    walk : list or None
        Map vertex per history step, or None if no walk has these labels.
    unique : bool
        Whether exactly one walk fits.
    """
    order = _node_order(G)
    by_label: dict[Hashable, list[Hashable]] = {}
    for v, lab in G.nodes(data='label'):
        by_label.setdefault(lab, []).append(v)
    counts: list[dict[Hashable, int]] = []
    prev: dict[Hashable, int] | None = None
    for lab in history:
        cur: dict[Hashable, int] = {}
        for v in by_label.get(lab, ()):
            if prev is None:
                cur[v] = 1
            else:
                c = sum(prev[u] for u in G.adj[v] if u in prev)
                if c:
                    cur[v] = min(c, 2)
        if not cur:
            return None, False
        counts.append(cur)
        prev = cur
    walk = [min(counts[-1], key=order.__getitem__)]
    for t in range(len(history) - 2, -1, -1):
        walk.append(min((u for u in G.adj[walk[-1]] if u in counts[t]), key=order.__getitem__))
    walk.reverse()
    return walk, sum(counts[-1].values()) == 1


def _failure_hint(gamma: set[tuple], source: str) -> str:
    """Why SLS may have failed: a gram whose reverse is missing rules out every map."""
    for g in sorted(gamma, key=lambda g: tuple(map(str, g))):
        if tuple(reversed(g)) not in gamma:
            return (f'none exists: {" ".join(map(str, g))} is an n-gram but its reverse is '
                    f'not, and every walk of a map can be walked backwards'
                    + ('; the history does not explore every n-gram' if source == 'history'
                       else ''))
    extra = ('; an incomplete history may have no consistent map at all (U-turns make '
             'maps produce grams like A B A), --method exact decides it'
             if source == 'history' else '; --method exact decides whether one exists')
    return 'try more --restarts or --max-trials' + extra


def _label_text(label: Any) -> str:
    """A discrete label as an n-gram file has it (a tuple: its compact JSON text)."""
    if isinstance(label, tuple):
        return mapio._tuple_text(label, f'label {label!r}')
    return str(label)


def _with_text_labels(G: Any) -> Any:
    """A copy of ``G`` whose discrete labels are their n-gram file text.

    Gram files are text, so a map induced from them has string labels: compared by
    text, 1 and '1' are one label and grams -> induce -> isomorphic holds. Fingerprint
    (array) labels stay as they are.
    """
    H = G.copy()
    for v, lab in list(H.nodes(data='label')):
        if lab is not None and not isinstance(lab, np.ndarray):
            H.nodes[v]['label'] = _label_text(lab)
    return H


def _read_map_meta(path: str) -> tuple[Any, dict[str, Any]]:
    """A map from map JSON or, for a ``.graphml`` name, GraphML (as ``induce`` writes), with
    the map JSON's top-level keys (GraphML: its graph keys); one of another ``schema`` is
    refused (maps without one, e.g. a ground truth or an environment file, are read)."""
    if Path(path).suffix.lower() != '.graphml':
        G, meta = mapio.read_map_json(path)
    else:
        G = mapio.read_graphml(path)         # as strict about labels as map JSON
        meta = dict(G.graph)
    schema = meta.get('schema', SCHEMA)
    if schema != SCHEMA:        # its keys may mean other things: read as ours, it would lie
        raise InputError(f'{path}: "schema" is {json.dumps(schema)}, not "{SCHEMA}": a '
                         f'file of another format or version, which this topomap '
                         f'({__version__}) does not read')
    return G, meta


def _read_history(path: str, option: str) -> list[str]:
    """A label history (:func:`mapio.read_history_file`); a file that is one JSON object is
    refused: read as text, a map JSON would be a history of its lines."""
    history = mapio.read_history_file(path)
    if Path(path).suffix.lower() == '.json' or not history[0].startswith('{'):
        return history          # a .json one the reader refuses unless it is a list
    try:
        data = json.loads(Path(path).read_text(encoding='utf-8-sig'))
    except (ValueError, RecursionError):      # text, as labels like {A} are
        return history
    if not isinstance(data, dict):
        return history
    what = ' (it looks like a map JSON)' if 'nodes' in data else ''
    raise InputError(f'{path}: a JSON object{what}, not a label history: {option} takes '
                     f'one label per line or a JSON list of labels')


def _read_map(path: str) -> Any:
    """:func:`_read_map_meta`'s map alone."""
    return _read_map_meta(path)[0]


def _fingerprint_space(path: str, fingerprints: np.ndarray, kind: str | None = None) -> Any:
    """The space the filter reads ``fingerprints`` in (``kind``, else by D), checked; errors
    name ``path``."""
    from topomap_ros.core.fingerprints import FingerprintSpace  # noqa: PLC0415
    from topomap_ros.core.particle_filter import VectorSpace, default_space  # noqa: PLC0415
    dim = fingerprints.shape[1]
    vector = _VECTOR_KIND.fullmatch(kind or '')
    if kind is None:
        space, how = default_space(dim), f'rows of length D = {dim} are read as'
    else:
        space, how = (VectorSpace(int(vector.group(1) or dim)) if vector else
                      FingerprintSpace.from_kind_label(kind)), 'rows read as --kind'
        if space.dim != dim:
            raise InputError(f'{path}: rows of length D = {dim}, but --kind {space.kind} '
                             f'rows have length {space.dim}')
    try:
        space.validate(fingerprints)
    except InputError as exc:
        hint = ('; --kind vector reads them as plain vectors'
                if kind is None and not isinstance(space, VectorSpace) else '')
        raise InputError(f'{path}: {how} {space.kind} (see topomap induce --help{hint}): '
                         f'{exc}') from None
    return space


def _write_map(path: Path, G: Any, n: int, assignment: Sequence[Any] | None,
               extra: dict[str, Any]) -> None:
    extra = {'schema': SCHEMA, **extra}
    if path.suffix.lower() == '.graphml':
        H = G.copy()
        H.graph.update(mapio._jsonable({'n': n, **extra}))
        if assignment is not None:
            H.graph['assignment'] = list(map(mapio._jsonable, assignment))
        mapio.write_graphml(path, H)
    else:
        mapio.write_map_json(path, G, n=n, assignment=assignment, extra=extra)


def _json_grams_hint(path: str) -> str:
    """Why a --grams file that starts as JSON does not read as n-grams, or ''."""
    try:
        with open(path, 'rb') as f:
            start = f.read(4096).lstrip(b'\xef\xbb\xbf \t\r\n')
    except OSError:
        return ''
    head = start[:1]
    if head == b'{' and b'"fingerprints"' in start:
        return (' (it looks like a fingerprint history: that is --fingerprints; --grams '
                'takes a text file of one n-gram per line)')
    if head == b'{':
        return (' (it looks like a JSON map: topomap grams --graph lists its n-grams; '
                '--grams takes a text file of one n-gram per line)')
    if head == b'[':
        return (' (it looks like a JSON list: a label history is --history; --grams takes '
                'a text file of one n-gram per line)')
    return ''


# --------------------------------------------------------------------------- commands

def _cmd_induce(args: argparse.Namespace) -> int:
    n = _check_n(args.n)
    out = _check_out(args.out, {'--grams': args.grams, '--history': args.history,
                                '--fingerprints': args.fingerprints})
    source = 'grams' if args.grams else 'history' if args.history else 'fingerprints'
    method = args.method or ('pf' if source == 'fingerprints' else 'sls')
    if method == 'pf' and source == 'grams':
        raise InputError('--method pf needs a history (--fingerprints, or --history for '
                         'discrete labels), not --grams')
    if args.kind is not None and source != 'fingerprints':
        raise InputError('--kind names the kind of --fingerprints rows; a --grams or '
                         '--history has discrete labels')
    if method != 'pf' and source == 'fingerprints':
        raise InputError(f'--method {method} needs discrete labels (--grams or --history); '
                         f'use --method pf with --fingerprints')
    pf_only = ('particles', 'mode', 'psi', 'sigma_l', 'sigma_c', 'gram_weight',
               'no_deep_search', 'whiten_labels')
    ignored = {'sls': ('time_limit', 'no_unique_check') + pf_only,
               'exact': ('restarts', 'max_trials', 'seed') + pf_only,   # deterministic
               'pf': ('restarts', 'max_trials', 'time_limit', 'no_unique_check')}[method]
    # given: not None and a flag that is set (seed 0 counts, although 0 == False)
    ignored_given = [name for name in ignored
                     if getattr(args, name) is not None and getattr(args, name) is not False]
    seed = args.seed if args.seed is not None else int(
        np.random.SeedSequence().generate_state(1)[0])

    history: list[str] | None = None
    if source == 'grams':
        try:
            gamma, n_file = mapio.read_grams_file(args.grams)
            if n_file != n:
                raise InputError(f'{args.grams}: the n-grams have length {n_file}, but --n '
                                 f'is {n}')
        except InputError as exc:
            raise InputError(f'{exc}{_json_grams_hint(args.grams)}') from None
        _log.info('%s: %d distinct %d-grams', args.grams, len(gamma), n)
    elif source == 'history':
        history = _read_history(args.history, '--history')
        if len(history) < n:
            raise InputError(f'{args.history}: history has {len(history)} labels, '
                             f'shorter than n = {n}')
        from topomap_ros.core.grams import grams_of_history  # noqa: PLC0415
        gamma = grams_of_history(history, n)
        _log.info('%s: %d labels, %d distinct %d-grams', args.history, len(history),
                  len(gamma), n)
    else:
        fingerprints = mapio.read_fingerprints_file(args.fingerprints)
        if len(fingerprints) < n:
            raise InputError(f'{args.fingerprints}: history has {len(fingerprints)} '
                             f'fingerprints, shorter than n = {n}')
        space = _fingerprint_space(args.fingerprints, fingerprints, args.kind)
        _log.info('%s: %d fingerprints of kind %s', args.fingerprints, len(fingerprints),
                  space.kind)

    # warned once the inputs are read: a failing command prints its error line alone
    for name in ignored_given:
        _warn(f'--{name.replace("_", "-")} is ignored by --method {method}')
    if method == 'pf' and args.mode == 'online' and args.sigma_c is None:
        # Gamma only enters the weights through the consistency term; the reported
        # distance uses the whole history's grams either way
        _warn('--mode online gives the map of replay mode unless --sigma-c puts the '
              'consistency term in the weights')
    if method == 'pf' and args.sigma_c is not None:
        # the paper's objective runs without the refinement, which alone uses these
        for name, given in (('gram-weight', args.gram_weight is not None),
                            ('no-deep-search', args.no_deep_search),
                            ('whiten-labels', bool(args.whiten_labels))):
            if given:
                _warn(f'--{name} is ignored with --sigma-c (no refinement)')
    extra: dict[str, Any] = {'method': method, 'seed': seed}
    assignment = None
    _log.info('inducing with --method %s%s', method,
              '' if method == 'exact' else f' (seed {seed})')
    start = time.monotonic()
    if method == 'sls':
        from topomap_ros.core.sls import induce_sls  # noqa: PLC0415
        res = induce_sls(gamma, n, restarts=args.restarts or 10, max_trials=args.max_trials,
                         seed=seed)
        if not res.success or res.graph is None:
            print(f'topomap: no {n}-consistent map found in '
                  f'{plural(args.restarts or 10, "restart")} ({_failure_hint(gamma, source)})',
                  file=sys.stderr)
            return EXIT_FAILURE
        G = res.graph
        extra.update(restarts=args.restarts or 10, trials=res.trials,
                     first_success=res.first_success)
        _log.info('sls: %d of %d restarts gave a consistent map (the first: restart %d); '
                  '%d merge attempts', sum(s is not None for s in res.sizes), res.trials,
                  res.first_success, res.picks)
    elif method == 'exact':
        from topomap_ros.core.exact import solve_exact  # noqa: PLC0415
        res = solve_exact(gamma, n, time_limit=args.time_limit,
                          check_unique=not args.no_unique_check)
        if res.status == 'infeasible':
            why = f': {res.reason}' if getattr(res, 'reason', '') else ''
            hint = (' (the history must contain every n-gram of its walk in both '
                    'directions)' if source == 'history' else '')
            print(f'topomap: no {n}-consistent map exists for these n-grams (proven{why})'
                  f'{hint}', file=sys.stderr)
            return EXIT_FAILURE
        if res.graph is None:
            print(f'topomap: time limit reached before any {n}-consistent map was found '
                  f'(status {res.status}; try a larger --time-limit)', file=sys.stderr)
            return EXIT_FAILURE
        G = res.graph
        optimal = res.status == 'optimal'
        if not optimal:
            _warn(f'time limit reached: the map ({res.size} vertices) is {n}-consistent but '
                  f'not proven smallest (lower bound {res.lower_bound})')
        extra.pop('seed')
        extra.update(status=res.status, optimal=optimal, lower_bound=res.lower_bound,
                     unique=res.unique, seconds=round(float(res.seconds), 3))
    else:
        from topomap_ros.core import particle_filter  # noqa: PLC0415
        # unset: the kind's default (particle_filter.DEFAULTS)
        params = {k: getattr(args, k) for k in ('psi', 'sigma_l', 'sigma_c', 'gram_weight')
                  if getattr(args, k) is not None}
        if args.no_deep_search:
            params['deep_search'] = False
        if args.whiten_labels is not None:      # unset: the kind's default
            params['whiten_labels'] = args.whiten_labels
        # a map with too many walks of n vertices is still a map: it is written with
        # "consistency": null (with sigma_c the weights need the distance: an error)
        params['too_many_walks'] = 'nan'
        if source == 'history':     # discrete labels as one-hot fingerprints
            res = particle_filter.induce_pf_labels(history, n, mode=args.mode or 'replay',
                                                   particles=args.particles or 10, seed=seed,
                                                   **params)
            history = None          # the filter's own assignment is used
        else:
            res = particle_filter.induce_pf(fingerprints, n, mode=args.mode or 'replay',
                                            particles=args.particles or 10, seed=seed,
                                            space=space, **params)
        G, assignment = res.graph, [int(v) for v in res.assignment]
        # with --sigma-c there is no refinement: its gram weight was not used
        recorded = ('psi', 'sigma_l', 'sigma_c') + (() if args.sigma_c is not None
                                                    else ('gram_weight',))
        if math.isnan(res.consistency):
            _warn(f'the map has more walks of {n} vertices than the consistency check can '
                  f'list; written with "consistency": null')
        extra.update(mode=args.mode or 'replay', particles=args.particles or 10,
                     current_place=res.current_place, weight=float(res.weight),
                     consistency=None if math.isnan(res.consistency) else
                     float(res.consistency),
                     **{k: res.params[k] for k in recorded if res.params.get(k) is not None})
        whiten = (args.whiten_labels if args.whiten_labels is not None else
                  particle_filter.default_whiten_labels(space) if source == 'fingerprints'
                  else 0)
        if whiten and args.sigma_c is None:
            extra['whiten_labels'] = whiten
        if source == 'fingerprints':        # as the mapper's maps name theirs
            extra['kind'] = space.kind

    if history is not None:
        assignment, unique = track_history(G, history)
        if assignment is None:
            _warn('the history is not a walk in the induced map; "assignment" omitted')
        else:
            extra['assignment_unique'] = unique
            extra['current_place'] = assignment[-1]
    _log.info('%s: %d vertices in %.2f s', method, G.number_of_nodes(),
              time.monotonic() - start)
    if out is None:
        _write_stdout(lambda path: _write_map(path, G, n, assignment, extra))
    else:
        _write_map(out, G, n, assignment, extra)
    _summary(out, f'{_size(G)} ({method}, n={n})')
    return EXIT_OK


def _size(G: Any) -> str:
    """``3 vertices, 1 edge``: the size of map ``G``."""
    return map_size(G.number_of_nodes(), G.number_of_edges())


def _log_read(path: str, G: Any, meta: dict[str, Any] | None = None,
              labels: str | None = None) -> None:
    """``-v``: the map read from ``path``, its size and sort of labels (``labels`` says it
    instead), and with ``meta`` the steps of its assignment."""
    if not _log.isEnabledFor(logging.INFO):
        return
    sort = _label_sort(G)
    labels = labels or (f'{sort} labels' if sort else 'no labels or mixed ones')
    assignment = (meta or {}).get('assignment')
    steps = (f', an assignment of {plural(len(assignment), "step")}'
             if isinstance(assignment, list) else '')
    _log.info('%s: %s, %s%s', path, _size(G), labels, steps)


def _log_truth(path: str, truth: Any) -> None:
    """``-v``: the ground truth read from ``path``, in places and corridors."""
    _log.info('%s: %s (ground truth)', path,
              floor_size(truth.number_of_nodes(), truth.number_of_edges()))


def _label_sort(G: Any) -> str | None:
    """'fingerprint' or 'discrete' if every label of ``G`` is one, else None (none, mixed)."""
    sorts = {isinstance(lab, np.ndarray) for _, lab in G.nodes(data='label')}
    return None if len(sorts) != 1 else 'fingerprint' if sorts == {True} else 'discrete'


def _cmd_isomorphic(args: argparse.Namespace) -> int:
    from topomap_ros.core.isomorphism import is_label_isomorphic  # noqa: PLC0415
    G1, G2 = (_with_text_labels(_read_map(path)) for path in (args.a, args.b))
    _log_read(args.a, G1)
    _log_read(args.b, G2)
    start = time.monotonic()
    same = is_label_isomorphic(G1, G2, atol=args.atol)
    sorts = [_label_sort(G1), _label_sort(G2)]
    _log.info('compared in %.2f s%s', time.monotonic() - start,
              '' if 'fingerprint' not in sorts else ', fingerprint labels exactly'
              if args.atol is None else f', fingerprint labels within --atol {args.atol:g}')
    if set(sorts) == {'fingerprint', 'discrete'}:    # e.g. a filter's map and the truth
        pf, discrete = (args.a, args.b) if sorts[0] == 'fingerprint' else (args.b, args.a)
        _warn(f'{pf} has fingerprint labels and {discrete} discrete ones, which are never '
              f'equal (topomap evaluate compares the structure alone)')
    elif args.atol is not None and set(sorts) == {'discrete'}:
        _warn(f'--atol {args.atol:g} is not used: both maps have discrete labels, compared '
              f'by their text')
    print('isomorphic' if same else 'not isomorphic')
    return EXIT_OK if same else EXIT_FAILURE


def _cmd_grams(args: argparse.Namespace) -> int:
    n = _check_n(args.n)
    out = _check_out(args.out, {'--graph': args.graph}) if args.out else None
    G = _read_map(args.graph)
    seen: dict[str, tuple[Any, Any]] = {}         # text -> (label, node) of its first use
    for v, lab in G.nodes(data='label'):
        if isinstance(lab, np.ndarray):
            raise InputError(f'{args.graph}: node {v!r} has a fingerprint label; '
                             f'n-grams are listed for discrete labels only')
        text = _label_text(lab)
        if any(ch.isspace() for ch in text):
            raise InputError(f'{args.graph}: label {lab!r} of node {v!r} contains white space '
                             f'and cannot be written in an n-gram file')
        first, u = seen.setdefault(text, (lab, v))
        if first != lab:        # else the listing would have the same line twice
            raise InputError(f'{args.graph}: labels {first!r} (node {u!r}) and {lab!r} '
                             f'(node {v!r}) differ but both are {text!r} in an n-gram file; '
                             f'rename one')
    G = _with_text_labels(G)
    _log_read(args.graph, G, labels=plural(len(seen), 'distinct label'))
    start = time.monotonic()
    if args.count:
        from topomap_ros.core.grams import count_grams  # noqa: PLC0415
        count = count_grams(G, n)
        limit = sys.get_int_max_str_digits()
        sys.set_int_max_str_digits(0)     # the count may have thousands of digits
        try:
            lines = [str(count)]
        finally:                          # process-wide: other readers keep the limit
            sys.set_int_max_str_digits(limit)
        _log.info('counted the %d-grams without listing them in %.2f s', n,
                  time.monotonic() - start)
    else:
        import networkx as nx  # noqa: PLC0415

        from topomap_ros.core.grams import count_walks, grams_of_graph  # noqa: PLC0415
        # distinct grams: at most one per walk, and at most labels ** n
        # weight=None: a walk counts once whatever an edge's "weight" attribute holds
        bound = count_walks(nx.to_numpy_array(G, weight=None), n)
        try:
            bound = min(bound, float(len(seen)) ** n)
        except OverflowError:   # labels ** n beyond a float: the walks bound it
            pass
        if bound > MAX_LISTED_GRAMS:
            raise InputError(f'{args.graph}: up to {bound:.3g} distinct {n}-grams, more than '
                             f'the {MAX_LISTED_GRAMS:,} that can be listed; --count prints '
                             f'their number without listing them')
        lines = sorted(' '.join(g) for g in grams_of_graph(G, n))
        _log.info('listed %s (at most %.3g by the walks and labels) in %.2f s',
                  plural(len(lines), f'distinct {n}-gram'), bound, time.monotonic() - start)
    text = '\n'.join(lines) + ('\n' if lines else '')
    if out is None:
        sys.stdout.write(text)
    else:
        mapio.write_replacing(out, lambda tmp: tmp.write_text(text, encoding='utf-8'),
                              name=f'--out {out}')
        _log.info('wrote %s', out)
    return EXIT_OK


def _true_steps(path: str, G: Any, meta: dict[str, Any], truth: Any, map_path: str
                ) -> tuple[list[Hashable], list[Hashable]]:
    """The true place (a node of ``truth``) and the map vertex of every assigned step, read
    from the true-places file ``path`` and the map's ``assignment``, checked (the places
    must be a walk of ``truth``)."""
    assignment = meta.get('assignment')
    if not isinstance(assignment, list) or not assignment:
        hint = (' (the mapper saves it in the JSON file, not in the GraphML one)'
                if Path(map_path).suffix.lower() == '.graphml' else '')
        raise InputError(f'{map_path}: no "assignment" (the map vertex of every step), '
                         f'which --true-places is matched with{hint}')
    places = _read_history(path, '--true-places')
    if len(places) != len(assignment):
        raise InputError(f'{path}: {len(places)} true places, but {map_path} assigns '
                         f'{len(assignment)} steps; they must be the same steps')
    by_text: dict[str, Hashable] = {}
    same_text: dict[str, Hashable] = {}     # text -> a second node of that text (1 and '1')
    for v in truth:
        text = _label_text(v)
        if text in by_text:
            same_text[text] = v
        else:
            by_text[text] = v
    unknown = next((t for t, p in enumerate(places) if p not in by_text), None)
    if unknown is not None:
        raise InputError(f'{path}: step {unknown} is at {places[unknown]!r}, which is not '
                         f'a node of the ground truth')
    # a true-places file has text: which of the two nodes a step is at cannot be told
    twice = next((t for t, p in enumerate(places) if p in same_text), None)
    if twice is not None:
        p = places[twice]
        raise InputError(f'{path}: step {twice} is at {p!r}, but the ground truth has two '
                         f'nodes of that text, {by_text[p]!r} and {same_text[p]!r}; '
                         f'rename one')
    missing = next((a for a in assignment if a not in G), None)
    if missing is not None:
        raise InputError(f'{map_path}: "assignment" names {missing!r}, not a vertex of '
                         f'the map')
    steps = [by_text[p] for p in places]
    t = _walk_break(steps, truth)
    if t is not None:       # no walk: its "visited part" would have corridors G lacks
        raise InputError(f'{path}: steps {t - 1} and {t} are at '
                         f'{_label_text(steps[t - 1])!r} and {_label_text(steps[t])!r}, '
                         f'which are not adjacent in the ground truth')
    return steps, assignment


def _true_matching(path: str, G: Any, meta: dict[str, Any], truth: Any, map_path: str
                   ) -> dict[Hashable, Hashable]:
    """The map vertex -> true place matching of a true-place history and the map's steps."""
    from topomap_ros.core.pf_oracle import vertex_matching  # noqa: PLC0415
    return vertex_matching(*_true_steps(path, G, meta, truth, map_path))


def _cmd_draw(args: argparse.Namespace) -> int:
    from topomap_ros.draw import draw_map, picture_format  # noqa: PLC0415
    if args.true_places and not args.truth:
        raise InputError('--true-places needs --truth, the graph the places are nodes of')
    out = _check_out(args.out, {'map': args.map, '--truth': args.truth,
                                '--true-places': args.true_places})
    kind = picture_format(out)
    G, meta = _read_map_meta(args.map)
    _log_read(args.map, G, meta)
    truth = _read_map(args.truth) if args.truth else None
    if truth is not None:
        _log_truth(args.truth, truth)
    matching = (_true_matching(args.true_places, G, meta, truth, args.map)
                if args.true_places else None)
    if matching is not None:
        _log.info('%s: %d of the map\'s vertices matched to their true places',
                  args.true_places, len(matching))
    current = meta.get('current_place')
    _log.info('current place: %s', _label_text(current) if current in G else 'none')
    start = time.monotonic()
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter('always')
        draw_map(G, out, current_place=current if current in G else None,
                 ground_truth=truth, matching=matching, title=args.title, seed=args.seed)
    _log.info('drew the %s (layout seed %d) in %.2f s', kind.upper(), args.seed,
              time.monotonic() - start)
    # matplotlib warns once per missing glyph and drawing pass, two lines each
    missing = set()
    for w in caught:
        glyph = _MISSING_GLYPH.match(str(w.message))
        if glyph:
            missing.add(chr(int(glyph.group(1))))
        else:
            warnings.showwarning(w.message, w.category, w.filename, w.lineno)
    if missing:
        chars = ', '.join(f'{c} (U+{ord(c):04X})' for c in sorted(missing))
        _warn(f'the font has no glyph for {plural(len(missing), "character")} of the labels '
              f'or title, drawn as boxes: {chars}')
    matched = f', {len(matching)} of its vertices matched to places' if matching else ''
    print(f'{out}: {_size(G)}{matched}')
    return EXIT_OK


#: matplotlib's warning for a character its font cannot draw ("... from font(s) DejaVu Sans.";
#: matplotlib 3.6, the Ubuntu 24.04 one: "... from current font.")
_MISSING_GLYPH = re.compile(r'Glyph (\d+) .*missing from (?:current )?font')


def _walk_break(places: Sequence[Hashable], truth: Any) -> int | None:
    """The first step that moves to a place not adjacent to the previous one, or None."""
    return next((t for t in range(1, len(places)) if places[t] != places[t - 1]
                 and not truth.has_edge(places[t - 1], places[t])), None)


def _evaluation(args: argparse.Namespace) -> dict[str, Any]:
    """What ``evaluate`` reports, as its ``--json`` object (ids as the files have them)."""
    from topomap_ros.core.isomorphism import structure_isomorphic  # noqa: PLC0415
    from topomap_ros.core.pf_oracle import (partition_accuracy,  # noqa: PLC0415
                                            vertex_matching, visited_subgraph)
    G, meta = _read_map_meta(args.map)
    _log_read(args.map, G, meta)
    truth = _read_map(args.truth)
    _log_truth(args.truth, truth)
    start = time.monotonic()
    report: dict[str, Any] = {
        'map': {'file': args.map, 'vertices': G.number_of_nodes(),
                'edges': G.number_of_edges()},
        'truth': {'file': args.truth, 'places': truth.number_of_nodes(),
                  'corridors': truth.number_of_edges()},
        'compared_with': 'whole', 'visited': None, 'isomorphic': None, 'steps': None,
        'partition_accuracy': None, 'vertices': None}
    compared = truth
    if args.true_places:
        places, assignment = _true_steps(args.true_places, G, meta, truth, args.map)
        compared = visited_subgraph(truth, places)
        matching = vertex_matching(places, assignment)
        visits = {v: 0 for v in G}
        for v in assignment:
            visits[v] += 1
        order = _node_order(G)
        report.update(
            compared_with='visited',
            visited={'places': compared.number_of_nodes(),
                     'corridors': compared.number_of_edges()},
            steps=len(places),
            partition_accuracy=partition_accuracy(places, assignment, matching=matching),
            vertices=[{'vertex': v, 'place': matching.get(v), 'visits': visits[v]}
                      for v in sorted(G, key=order.__getitem__)])
    report['isomorphic'] = structure_isomorphic(G, compared)
    _log.info('compared with the %s ground truth%s in %.2f s', report['compared_with'],
              f' ({args.true_places}: {plural(len(places), "true place")})'
              if args.true_places else '', time.monotonic() - start)
    return report


def _evaluation_text(r: dict[str, Any]) -> str:
    m, t = r['map'], r['truth']
    lines = [f'map {m["file"]}: {map_size(m["vertices"], m["edges"])}',
             f'ground truth {t["file"]}: {floor_size(t["places"], t["corridors"])}']
    if r['visited'] is None:
        lines.append('no --true-places: the map is compared with the whole ground truth, '
                     'and there is no partition accuracy')
        lines.append(f'isomorphic to the whole ground truth: '
                     f'{"yes" if r["isomorphic"] else "no"}')
        return '\n'.join(lines)
    v = r['visited']
    lines.append(f'visited part of the ground truth (the places and corridors of the true '
                 f'walk): {floor_size(v["places"], v["corridors"])}')
    lines.append(f'isomorphic to the visited part of the ground truth: '
                 f'{"yes" if r["isomorphic"] else "no"}')
    right = round(r['partition_accuracy'] * r['steps'])
    lines.append(f'partition accuracy: {r["partition_accuracy"]:.3f} '
                 f'({right} of {plural(r["steps"], "step")})')
    for row in r['vertices']:       # the place each vertex is matched to, '-' for none
        place = '-' if row['place'] is None else _label_text(row['place'])
        lines.append(f'  vertex {_label_text(row["vertex"]):>3}: place {place:>3}   '
                     f'visits {row["visits"]:>3}')
    return '\n'.join(lines)


def _cmd_evaluate(args: argparse.Namespace) -> int:
    report = _evaluation(args)
    if args.json:
        print(json.dumps(mapio._jsonable(report, 'the evaluation')))
    else:
        print(_evaluation_text(report))
    return EXIT_OK


def _cmd_environment(args: argparse.Namespace) -> int:
    from topomap_ros.bag import resolve_kind  # noqa: PLC0415
    from topomap_ros.core import wean_hall  # noqa: PLC0415
    from topomap_ros.core.fingerprints import FingerprintSpace  # noqa: PLC0415
    from topomap_ros.core.recorded import write_environment  # noqa: PLC0415
    try:        # the aliases as bag synth, the traversal and the demo take them
        kind = FingerprintSpace(resolve_kind(args.kind)).kind
    except InputError as exc:
        aliases = ('; or an alias: sonar, colour, both'
                   if str(exc).startswith('unknown fingerprint kind') else '')
        raise InputError(f'--kind: {exc}{aliases}') from None
    out = _check_out(args.out)          # before the histograms of 45 panoramas
    start = time.monotonic()
    env = wean_hall.environment(kind)
    _log.info('made the %s recordings of %s in %.2f s', kind, env.name,
              time.monotonic() - start)
    if out is None:
        _write_stdout(lambda path: write_environment(env, path))
    else:
        write_environment(env, out)
    G = env.graph
    counts = [sum(len(rows) for rows in part.values()) for part in env.parts]
    recordings = ' and '.join(f'{count} {name}' for count, name in zip(counts, env.space.parts))
    _summary(out, f'{env.name}, {floor_size(G.number_of_nodes(), G.number_of_edges())}, '
                  f'{recordings} '
                  f'{"recording" if counts == [1] else "recordings"}')
    return EXIT_OK


def _experiment_names() -> dict[str, str]:
    from topomap_ros.experiments import EXPERIMENTS  # noqa: PLC0415
    return EXPERIMENTS


def _cmd_experiment(args: argparse.Namespace) -> int:
    experiments = _experiment_names()
    if args.list or not args.name:
        if not args.list:
            raise InputError('name an experiment (topomap experiment --list shows them)')
        for name, module in experiments.items():
            try:
                desc = importlib.import_module(module).DESCRIPTION
            except ImportError as exc:
                desc = f'(unavailable: {exc})'
            print(f'{name:14s} {desc}')
        return EXIT_OK
    if args.name not in experiments:
        raise InputError(f'unknown experiment {args.name!r}; choose one of '
                         f'{", ".join(experiments)}')
    try:
        module = importlib.import_module(experiments[args.name])
    except ImportError as exc:
        raise InputError(f'experiment {args.name!r} is not available ({exc})') from None
    parser = _Parser(prog=f'topomap experiment {args.name}', description=module.DESCRIPTION)
    module.add_arguments(parser)
    sub_args = parser.parse_args(args.rest)
    return int(module.run(sub_args) or 0)


# --------------------------------------------------------------------------- parser

#: --kind of plain vectors: of any length D, or of the D a map's "kind" names (vector_D)
_VECTOR_KIND = re.compile(r'vector(?:_([1-9][0-9]{0,8}))?')


def _kind_arg(text: str) -> str:
    """A fingerprint kind name (argparse type): its one spelling, or a one-line error."""
    from topomap_ros.core.fingerprints import FingerprintSpace  # noqa: PLC0415
    if _VECTOR_KIND.fullmatch(text):
        return text
    try:
        return FingerprintSpace.from_kind_label(text).kind
    except InputError as exc:
        text = str(exc)
        if text.startswith('unknown fingerprint kind'):
            text += ", or 'vector' (plain vectors)"
        raise argparse.ArgumentTypeError(text) from None


_TRUE_PLACES_HELP = ("true place of each of the map's assigned steps (one node id per line, "
                     'or a JSON list; consecutive places adjacent in --truth)')


def build_parser() -> argparse.ArgumentParser:
    """The ``topomap`` argument parser (subcommands induce, isomorphic, grams, draw, evaluate,
    environment, experiment)."""
    parser = _Parser(prog='topomap', description='Topological map induction from n-grams '
                     'of place labels (neighbourhood information of places).')
    parser.add_argument('--version', action='version', version=f'topomap {__version__}')
    parser.add_argument('-v', '--verbose', action='count', default=0,
                        help='log to stderr what the command does: the files read and '
                             'their sizes, what it computed, the time it took; -vv also '
                             "this package's debug lines (its libraries log warnings "
                             'alone)')
    sub = parser.add_subparsers(dest='command', metavar='COMMAND', required=True)

    p = sub.add_parser('induce', help='induce a map from n-grams, labels or fingerprints',
                       description='Induce a topological map and write it as map JSON '
                                   '(GraphML for an --out ending in .graphml).',
                       epilog=_INDUCE_EPILOG, formatter_class=argparse.RawDescriptionHelpFormatter)
    src = p.add_mutually_exclusive_group(required=True)
    src.add_argument('--grams', metavar='FILE', help='n-gram file (one n-gram per line)')
    src.add_argument('--history', metavar='FILE',
                     help='label history: one label per line, or a JSON list (always for a '
                          '.json name); see "inputs" below')
    src.add_argument('--fingerprints', metavar='FILE',
                     help='fingerprint history (JSON {"fingerprints": [...]} or .npy (T, D)); '
                          'the length D says the kind unless --kind, see "inputs" below')
    p.add_argument('--kind', type=_kind_arg, metavar='KIND',
                   help='kind of the --fingerprints rows, when their length does not say it '
                        '(rgb_chroma_5x5x5: 125 values, as rgb_hist_5x5x5); any fingerprint '
                        'kind, e.g. sonar_radius+rgb_chroma_5x5x5, or vector: plain vectors')
    p.add_argument('--n', type=integer_arg, required=True, help='gram length (odd, >= 1)')
    p.add_argument('--method', choices=('sls', 'exact', 'pf'),
                   help='sls (default for --grams/--history), exact, or pf (default and '
                        'only choice for --fingerprints; also takes --history); see below')
    p.add_argument('--restarts', type=count_upto(MAX_RESTARTS),
                   help=f'SLS restarts (10, at most {MAX_RESTARTS})')
    p.add_argument('--max-trials', type=count_arg,
                   help='SLS: merge trials per restart before giving up (default: automatic)')
    p.add_argument('--time-limit', type=positive_arg, metavar='SECONDS',
                   help='exact: time limit (default: none)')
    p.add_argument('--no-unique-check', action='store_true',
                   help='exact: skip the proof that the smallest map is unique')
    p.add_argument('--particles', type=particles_arg, help='pf: particles (10)')
    p.add_argument('--mode', choices=('replay', 'online'),
                   help='pf: replay (Γ from the whole history) or online (default replay); '
                        'only the consistency term (--sigma-c) uses Γ')
    p.add_argument('--psi', type=positive_arg, help='pf: new-vertex prior (per kind)')
    p.add_argument('--sigma-l', type=sigma_arg,
                   help='pf: label sigma, in typical within-place spreads (per kind)')
    p.add_argument('--sigma-c', type=sigma_arg,
                   help="pf: consistency sigma: the paper's Hausdorff term (Eq. 10) in the "
                        'weights, without the refinement; in the units of the gram '
                        'distance (metres, histogram distance, vector units), not '
                        'spreads (default: off, see results/README.md)')
    p.add_argument('--gram-weight', type=weight_arg,
                   help='pf: weight of the unseen-gram term of the refinement, nats '
                        '(per kind; 0 = off)')
    p.add_argument('--no-deep-search', action='store_true',
                   help='pf: refine without the look-ahead splits and merges')
    p.add_argument('--whiten-labels', type=whiten_arg, metavar='ROUNDS',
                   help="pf: rounds of the hard-EM label metric after the refinement (the "
                        "labels whitened by the map's within-vertex covariance; "
                        f'0-{MAX_WHITEN_ROUNDS}, 0 = off; default per kind: 1 for the '
                        'colour and fused kinds, else 0; see results/README.md)')
    p.add_argument('--seed', type=seed_arg,
                   help='random seed, >= 0 (default: fresh, stored in the map)')
    p.add_argument('--out', required=True, metavar='MAP',
                   help='output map (.json or .graphml; - : map JSON on standard output)')
    p.set_defaults(func=_cmd_induce)

    p = sub.add_parser('isomorphic', help='exit 0 if two maps are label-isomorphic, else 1',
                       description='Compare two maps (map JSON, or GraphML for a .graphml '
                                   'name) up to a label-preserving isomorphism. Exit 0 if '
                                   'isomorphic, 1 if not. Discrete labels are compared by '
                                   'their text, as an n-gram file has them (1 and "1" are '
                                   'the same label), so a map induced from `topomap grams` '
                                   'output compares with the original; fingerprint labels '
                                   'by value (--atol).')
    p.add_argument('a', metavar='A.json')
    p.add_argument('b', metavar='B.json')
    p.add_argument('--atol', type=non_negative_arg, default=None,
                   help='tolerance for fingerprint labels, >= 0 (default: exact equality)')
    p.set_defaults(func=_cmd_isomorphic)

    p = sub.add_parser('grams', help="print a graph's n-grams (sorted) or their number",
                       description='Print Grams(G, n), one n-gram per line, sorted, each '
                                   'label as its text (a tuple label: its JSON text). A map '
                                   'whose different labels have the same text (1 and "1") '
                                   'is refused.')
    p.add_argument('--graph', required=True, metavar='G.json',
                   help='map JSON, or GraphML for a .graphml name (as isomorphic reads)')
    p.add_argument('--n', type=integer_arg, required=True, help='gram length (odd, >= 1)')
    p.add_argument('--count', action='store_true',
                   help='print only |Grams(G, n)| (counted without listing every walk)')
    p.add_argument('--out', metavar='FILE', help='write to FILE instead of stdout (- : stdout)')
    p.set_defaults(func=_cmd_grams)

    p = sub.add_parser('draw', help='write a picture of a map (PNG, SVG or PDF)',
                       description='Draw a map (map JSON, or GraphML for a .graphml name, '
                                   'e.g. what the mapper saves) as a PNG, SVG or PDF picture '
                                   '(by the suffix of --out), its current place ringed. '
                                   'With --truth the ground-truth graph is drawn '
                                   'next to it; with --true-places as well (the true place '
                                   'of every step the map assigns, a label history file of '
                                   'node ids) each map vertex is drawn at the place it is '
                                   'matched to, in that place\'s colour, and the corridors '
                                   'only one of the two graphs has are dashed.')
    p.add_argument('map', metavar='MAP')
    p.add_argument('--out', required=True, metavar='PICTURE',
                   type=picture_arg,
                   help='output picture: .png, .svg or .pdf (by its suffix)')
    p.add_argument('--truth', metavar='G.json',
                   help='ground-truth graph (map JSON or GraphML) drawn next to the map')
    p.add_argument('--true-places', metavar='FILE', help=_TRUE_PLACES_HELP)
    p.add_argument('--title', help='title of the map panel')
    p.add_argument('--seed', type=seed_arg, default=0, help='layout seed (0)')
    p.set_defaults(func=_cmd_draw)

    p = sub.add_parser('evaluate', help='compare a map with the ground truth: structure, '
                                        'partition accuracy',
                       description='Evaluate a map (map JSON, or GraphML for a .graphml '
                                   'name) against the ground-truth graph, as the demo '
                                   'reports: with --true-places (the true place of every '
                                   "step of the map's assignment, a label history file of "
                                   'node ids; consecutive places must be adjacent in the '
                                   'truth) whether its structure is isomorphic to the '
                                   'visited part of the truth (the places and corridors the '
                                   'true walk used), the partition accuracy and the place '
                                   'each map vertex is matched to; without, whether it is '
                                   'isomorphic to the whole truth. Exit 0 whatever the '
                                   'verdict (topomap isomorphic is the exit-status test).')
    p.add_argument('map', metavar='MAP')
    p.add_argument('--truth', required=True, metavar='G.json',
                   help='ground-truth graph (map JSON or GraphML)')
    p.add_argument('--true-places', metavar='FILE', help=_TRUE_PLACES_HELP)
    p.add_argument('--json', action='store_true',
                   help='print the result as one JSON object')
    p.set_defaults(func=_cmd_evaluate)

    p = sub.add_parser('environment', help='write the embedded Wean Hall database as an '
                                           'environment file',
                       description='Write the embedded Wean Hall database (ground-truth '
                                   'graph, discrete labels, recordings) of one fingerprint '
                                   'kind as an environment file (README, "File formats"), '
                                   'the file an experiment reads with --environment: it '
                                   'runs there as on the embedded database, row for row. '
                                   'An example to start a building of one\'s own from.')
    p.add_argument('--kind', required=True,
                   help="fingerprint kind: sonar_radius, rgb_hist_NxNxN, rgb_channels_3xN, "
                        "rgb_chroma_NxNxN, or parts joined by '+' (e.g. "
                        'sonar_radius+rgb_hist_5x5x5); or sonar, colour, both for '
                        'sonar_radius, rgb_hist_5x5x5 and the two fused')
    p.add_argument('--out', required=True, metavar='FILE',
                   help='output environment file (map JSON; replaced if it exists; - : '
                        'standard output)')
    p.set_defaults(func=_cmd_environment)

    p = sub.add_parser('experiment', help='run a paper experiment (CSV + PNG)',
                       description='Run one experiment: topomap experiment NAME [options]; '
                                   'topomap experiment NAME --help shows its options.',
                       add_help=True)
    p.add_argument('--list', action='store_true', help='list the experiments and exit')
    p.add_argument('name', nargs='?', metavar='NAME', help='experiment name (see --list)')
    p.add_argument('rest', nargs=argparse.REMAINDER, help=argparse.SUPPRESS)
    p.set_defaults(func=_cmd_experiment)
    return parser


class _StdoutFailed(Exception):
    """Writing to standard output failed (a full disk, a closed pipe): ``error`` says how."""

    def __init__(self, error: OSError) -> None:
        super().__init__(error)
        self.error = error


@contextlib.contextmanager
def _stdout_errors() -> Iterator[None]:
    try:
        yield
    except OSError as exc:
        raise _StdoutFailed(exc) from exc


class _GuardedStdout:
    """``sys.stdout`` whose failures are told apart from OSErrors of the command itself.

    A closed stdout (``topomap ... >&-``: ``sys.stdout`` is None) fails on the first write.
    """

    def __init__(self, stream: Any) -> None:
        self._stream = stream

    def write(self, text: str) -> int:
        with _stdout_errors():
            if self._stream is None:
                raise OSError(errno.EBADF, 'standard output is closed')
            return self._stream.write(text)

    def flush(self) -> None:
        with _stdout_errors():
            if self._stream is not None:
                self._stream.flush()

    def __getattr__(self, name: str) -> Any:
        return getattr(self._stream, name)


def _options_before_experiment_name(argv: Sequence[str]) -> str | None:
    """The command as it should be when options come before an experiment's name, else None.

    ``topomap experiment --traversals 5 fig7`` would otherwise be told only that
    --traversals is unrecognized, as the name is what brings in the experiment's options.
    """
    command = next((i for i, tok in enumerate(argv) if not tok.startswith('-')), None)
    if command is None or argv[command] != 'experiment':
        return None
    rest = argv[command + 1:]
    names = _experiment_names()
    at = next((i for i, tok in enumerate(rest) if tok in names), None)
    if at is None or all(tok in ('-h', '--help', '--list') for tok in rest[:at]):
        return None
    return ' '.join(['topomap experiment', rest[at], *rest[:at], *rest[at + 1:]])


def _run(argv: Sequence[str] | None) -> int:
    parser = build_parser()
    argv = list(sys.argv[1:] if argv is None else argv)
    fixed = _options_before_experiment_name(argv)
    if fixed is not None:
        print(f"topomap: error: an experiment's options go after its name: {fixed}",
              file=sys.stderr)
        return EXIT_INPUT
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.WARNING, format='%(levelname)s %(name)s: %(message)s',
                        stream=sys.stderr)
    with _verbosity(args.verbose):
        try:
            return args.func(args)
        except InputError as exc:
            print(f'topomap: error: {exc}', file=sys.stderr)
            return EXIT_INPUT
        except KeyboardInterrupt:
            print('topomap: interrupted', file=sys.stderr)
            return 130


@contextlib.contextmanager
def _verbosity(verbose: int) -> Iterator[None]:
    """``-v`` (info) and ``-vv`` (debug) for this package's loggers alone: the libraries'
    stay at warnings (matplotlib logs hundreds of font-matching lines at debug); the
    levels are restored after, for a caller of :func:`main` in the same process."""
    loggers = [logging.getLogger(name) for name in ('topomap', 'topomap_ros')]
    before = [logger.level for logger in loggers]
    if verbose:
        for logger in loggers:
            logger.setLevel(logging.INFO if verbose == 1 else logging.DEBUG)
    try:
        yield
    finally:
        for logger, level in zip(loggers, before):
            logger.setLevel(level)


def _null_stderr() -> Any:
    """A standard error on the null device, also for the worker processes (fd 2)."""
    try:
        os.fstat(2)
    except OSError:               # fd 2 is closed: the null device takes its place
        null = os.open(os.devnull, os.O_WRONLY)
        if null != 2:
            os.dup2(null, 2)
            os.close(null)
        os.set_inheritable(2, True)
        return open(2, 'w', closefd=False)  # noqa: SIM115  (as long as the process)
    return open(os.devnull, 'w')  # noqa: SIM115  (fd 2 is some other file)


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``topomap``; returns the exit code."""
    if sys.stderr is None:
        # started with standard error closed: progress bars and worker processes write
        # there, and would end the run with nothing saved
        sys.stderr = _null_stderr()
    stdout = sys.stdout
    sys.stdout = _GuardedStdout(stdout)
    try:
        try:
            code = _run(argv)
        except SystemExit:      # --help, --version, usage errors: flushed here as well
            sys.stdout.flush()
            raise
        sys.stdout.flush()      # a full disk shows now, not at exit after the exit code
        return code
    except _StdoutFailed as exc:
        discard_stdout(stdout)
        if isinstance(exc.error, BrokenPipeError):
            # the reader (`| head -1`) has all it wanted: quiet, and exit 0 as when Python
            # does not notice (a large write into a closed pipe can end without an error)
            return EXIT_OK
        print(f'topomap: error: cannot write to standard output '
              f'({exc.error.strerror or exc.error})', file=sys.stderr)
        return EXIT_INPUT
    finally:
        sys.stdout = stdout


if __name__ == '__main__':
    sys.exit(main())
