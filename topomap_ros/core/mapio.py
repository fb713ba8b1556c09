"""Reading and writing maps, n-gram files, label and fingerprint histories.

The file formats are fixed (scripts rely on them; README.md, "File formats"):

* **Map JSON** -- networkx node-link data with ``"edges"`` as the edge key
  (``networkx.node_link_data(G, edges="edges")``), undirected; every node has a
  ``"label"`` (a string for discrete labels, a list of floats for a fingerprint).
  A map written by an induction also carries ``"n"`` and, when it came from a
  history, ``"assignment"`` (the map vertex id of every history step, in
  order), plus any extra top-level keys (the mapper adds ``"schema"``,
  ``"current_place"``, ``"weight"``, ``"consistency"``). Edges are written in an order
  that gives every node its neighbours in the graph's order when read back. A tuple
  label (a discrete label such as ``('door', 'red')``) is stored as its compact JSON
  text, a string (``'["door","red"]'``), with the node key ``"label_encoding":
  "json-tuple"`` so it is read back as the tuple; a reader that does not know the key
  still sees a discrete label, and lists of floats stay fingerprints.
* **GraphML** -- the same graph for other tools; attributes that GraphML cannot
  hold (lists, arrays, tuples) are stored as JSON strings and their names are
  recorded in the graph attribute ``"json_attributes"`` so they are decoded on
  reading. Tuple labels are tagged as in map JSON. Edges are in an order that keeps
  the neighbour order, as in map JSON.
* **n-gram file** -- one n-gram per line, labels separated by white space;
  blank lines are ignored.
* **Label history** -- one label per line (text; surrounding white space is
  stripped and blank lines are ignored), or a JSON list of labels: always for a
  name ending in ``.json``, otherwise when the whole content is a JSON list.
* **Fingerprint history** -- JSON ``{"fingerprints": [[...], ...]}`` with
  rows of equal length, or a ``.npy`` array of shape (T, D).

Every reader raises :class:`~topomap_ros.core.errors.InputError` with the file
name and what is wrong; nothing here prints. Writers replace their file only once the
new content is complete (:func:`replacing`), so a failed write (a full disk, a value
JSON or GraphML cannot hold) leaves the old file as it was.
"""

from __future__ import annotations

import contextlib
import copy
import json
import math
import os
import re
import shutil
import stat
import sys
import tempfile
from collections.abc import Callable, Iterator, Mapping, Sequence
from pathlib import Path
from typing import Any
from xml.etree import ElementTree

import networkx as nx
import numpy as np

from topomap_ros.core._args import graph
from topomap_ros.core.errors import InputError
from topomap_ros.core.grams import check_n

__all__ = [
    'map_to_json', 'map_from_json', 'write_map_json', 'read_map_json',
    'write_graphml', 'read_graphml',
    'read_grams_file', 'read_history_file', 'read_fingerprints_file', 'rows_array', 'replacing',
    'replace_target', 'replacement_mode', 'replacing_all', 'write_replacing',
]


PathLike = str | os.PathLike[str]

# Top-level keys of node-link data that describe the graph itself.
_STRUCTURE_KEYS = ('directed', 'multigraph', 'graph', 'nodes', 'edges', 'links')


# A tuple label (hashable, so a discrete label) is stored as its JSON text: a string,
# which a reader of the fixed format takes for a discrete label, as it is; this node
# attribute tells read_map_json / read_graphml to make the tuple again.
_LABEL_ENCODING = 'label_encoding'
_JSON_TUPLE = 'json-tuple'


# Permission bits a new file gets (the process umask); read once, os.umask sets it too.
_UMASK = os.umask(0o022)
os.umask(_UMASK)


def _path(path: Any) -> Path:
    """``path`` as a Path; InputError for what is no path (None, a number), which
    ``pathlib`` would refuse with its own TypeError."""
    if isinstance(path, (str, os.PathLike)):
        return Path(path)
    raise InputError(f'a file path must be a string or os.PathLike, got {type(path).__name__}')


def replace_target(path: PathLike, *, name: str | None = None) -> Path:
    """The file a write to ``path`` replaces: ``path`` with its symbolic links followed.

    Parameters
    ----------
    path : str or path-like
        The file to write.
    name : str, optional
        How error messages name the file (default: ``path``).

    Returns
    -------
    Path
        The absolute path of the file itself (a symbolic link's final target); it may
        not exist yet.

    Raises
    ------
    InputError
        If that file exists and is not a regular file (a directory, a device, a FIFO,
        a socket): replacing it by a regular file would break whatever uses it.
    OSError
        If it cannot be examined (a loop of symbolic links, no permission).
    """
    path = _path(path)
    shown = str(path) if name is None else name
    # a link is written through: replacing the link itself would leave its target old
    target = Path(os.path.realpath(path))
    try:
        mode = target.stat().st_mode
    except (FileNotFoundError, NotADirectoryError):   # a new file (or no such folder)
        return target
    if not stat.S_ISREG(mode):
        kind = _FILE_KINDS.get(stat.S_IFMT(mode), 'not a regular file')
        via = '' if target == Path(os.path.abspath(path)) else f' (via a link to {target})'
        raise InputError(f'{shown}: is {kind}{via}, expected a regular file to write')
    return target


_FILE_KINDS = {stat.S_IFDIR: 'a directory', stat.S_IFCHR: 'a character device',
               stat.S_IFBLK: 'a block device', stat.S_IFIFO: 'a FIFO',
               stat.S_IFSOCK: 'a socket'}


def replacement_mode(target: PathLike) -> int:
    """Permission bits for new content of ``target``: its own, or a new file's.

    Parameters
    ----------
    target : str or path-like
        The file to be replaced (see :func:`replace_target`); it may not exist.

    Returns
    -------
    int
        The existing file's bits without set-id bits, else ``0o666`` less the umask
        (not the 0600 of a temporary file).
    """
    try:
        return os.stat(target).st_mode & 0o777
    except FileNotFoundError:
        return 0o666 & ~_UMASK


@contextlib.contextmanager
def replacing(path: PathLike) -> Iterator[Path]:
    """A temporary file next to ``path`` that replaces ``path`` when the block succeeds.

    Write the new content to the yielded path; if the block raises (a full disk, a bug),
    the temporary file is removed and an existing ``path`` is left as it was. A symbolic
    link at ``path`` is written through (its target is replaced, in the target's folder)
    and an existing file keeps its permission bits.

    Parameters
    ----------
    path : str or path-like
        The file to write; its folder must exist.

    Yields
    ------
    Path
        The temporary file (same folder as the file replaced, so the final rename is
        atomic).

    Raises
    ------
    InputError
        If ``path`` (or a link's target) exists and is not a regular file; nothing is
        written then.
    OSError
        If the folder does not exist or cannot be written, or from the block.
    """
    with replacing_all([path]) as (tmp,):
        yield tmp


@contextlib.contextmanager
def replacing_all(paths: Sequence[PathLike]) -> Iterator[list[Path]]:
    """:func:`replacing` for several files together: all are replaced, or none.

    Parameters
    ----------
    paths : sequence of str or path-like
        The files to write (links followed, as for :func:`replacing`).

    Yields
    ------
    list of Path
        One temporary file per path, next to the file it replaces.

    Raises
    ------
    InputError
        If a path (or a link's target) exists and is not a regular file; nothing is
        written then.
    OSError
        If a folder does not exist or cannot be written, or from the block, or if a
        file cannot be replaced; the files already replaced are then put back from
        hard links (or copies) of their old content.
    """
    targets = [replace_target(p) for p in paths]
    staged: list[Path] = []
    try:
        for target in targets:
            try:
                fd, tmp = tempfile.mkstemp(prefix=f'.{target.name}.', suffix='.tmp',
                                           dir=target.parent)
            except OSError as err:
                # its error names no file (or a random temporary one): name the folder
                raise type(err)(err.errno, err.strerror, str(target.parent)) from None
            os.close(fd)
            staged.append(Path(tmp))
            os.chmod(tmp, replacement_mode(target))
        yield list(staged)
        _replace_all(staged, targets)
    finally:
        for path in staged:                # those not moved onto their target
            with contextlib.suppress(OSError):
                path.unlink()


def _replace_all(staged: list[Path], targets: list[Path]) -> None:
    """Move each staged file onto its target; on a failure put the earlier ones back."""
    # the last replacement has nothing after it to fail: no second name needed
    backups = [_second_name(t) for t in targets[:-1]]
    try:
        done: list[tuple[Path, Path | None]] = []
        try:
            for tmp, target, old in zip(staged, targets, backups + [None]):
                os.replace(tmp, target)
                done.append((target, old))
        except OSError:
            for target, old in reversed(done):
                with contextlib.suppress(OSError):
                    if old is None:
                        target.unlink()            # it did not exist before
                    else:
                        os.replace(old, target)
            raise
    finally:
        for old in backups:
            if old is not None:
                with contextlib.suppress(OSError):
                    old.unlink()


def _second_name(target: Path) -> Path | None:
    """A second name (hard link, else a copy) for an existing ``target``, or None."""
    if not target.exists():
        return None
    fd, name = tempfile.mkstemp(prefix=f'.{target.name}.', suffix='.old', dir=target.parent)
    os.close(fd)
    os.unlink(name)
    try:
        os.link(target, name)
    except OSError:                    # no hard links here (some network file systems)
        shutil.copy2(target, name)
    return Path(name)


def write_replacing(path: PathLike, write: Callable[[Path], Any], *,
                    name: str | None = None) -> Path:
    """Write a file with ``write(tmp)``; ``path`` is replaced only when it returns.

    Parameters
    ----------
    path : str or path-like
        The file to write; its folder must exist.
    write : callable
        Called with the temporary file's path; writes the whole content there.
    name : str, optional
        How error messages name the file (default: ``path``).

    Returns
    -------
    Path
        ``path``.

    Raises
    ------
    InputError
        If the folder does not exist, ``path`` is not a regular file (see
        :func:`replace_target`) or the file cannot be written (``path`` is left as
        it was).
    """
    p = _path(path)
    shown = str(p) if name is None else name
    target = p
    try:
        target = replace_target(p, name=shown)
        with replacing(target) as tmp:
            write(tmp)
    except FileNotFoundError:
        # the folder as given, unless a link points elsewhere
        folder = p.parent if target == Path(os.path.abspath(p)) else target.parent
        raise InputError(f'{shown}: folder {folder} does not exist') from None
    except OSError as exc:
        raise InputError(f'{shown}: cannot write ({exc.strerror or exc})') from None
    return p


# --------------------------------------------------------------------------- helpers

class _NotJSON(Exception):
    """A value JSON cannot hold; ``path`` lists the keys/indices to it, innermost first."""

    def __init__(self, value: Any) -> None:
        super().__init__()
        self.value = value
        self.path: list[Any] = []


def _plain(value: Any) -> Any:
    """:func:`_jsonable` without the error message (raises :class:`_NotJSON`)."""
    if isinstance(value, np.ndarray):
        # numeric arrays at once (a fused label is 126 floats): tolist() already gives
        # Python numbers, so only non-finite values need the element-wise path
        if value.dtype.kind in 'biu' or (value.dtype.kind == 'f' and np.isfinite(value).all()):
            return value.tolist()
        return _plain(value.tolist())
    if isinstance(value, (np.bool_, bool)):
        return bool(value)
    if isinstance(value, np.integer):
        return int(value)
    if isinstance(value, (np.floating, float)):
        # JSON has no NaN/inf: they become null.
        return float(value) if math.isfinite(value) else None
    if value is None or isinstance(value, (str, int)):
        return value
    if isinstance(value, Mapping):
        out: dict[str, Any] = {}
        for k, v in value.items():
            try:
                out[k if isinstance(k, str) else str(k)] = _plain(v)
            except _NotJSON as exc:
                exc.path.append(k)
                raise
        return out
    if isinstance(value, (list, tuple, set, frozenset)):
        items = sorted(value, key=repr) if isinstance(value, (set, frozenset)) else value
        seq = []
        for i, v in enumerate(items):
            try:
                seq.append(_plain(v))
            except _NotJSON as exc:
                exc.path.append(i)
                raise
        return seq
    raise _NotJSON(value)


def _jsonable(value: Any, where: str = 'value') -> Any:
    """Turn numpy scalars/arrays, tuples and sets into plain JSON types (recursively).

    Raises InputError, naming ``where`` and the key path inside it, for a value JSON
    cannot hold (an object, bytes, a complex number, ...).
    """
    try:
        return _plain(value)
    except _NotJSON as exc:
        inside = ''.join(f'[{k!r}]' for k in reversed(exc.path))
        raise InputError(f'{where}{inside}: JSON cannot hold a value of type '
                         f'{type(exc.value).__name__} (use numbers, strings, lists or '
                         f'dicts)') from None


def _node_key(value: Any, where: str = 'map') -> Any:
    """Node ids read from JSON: lists (tuples written by JSON) become tuples again.

    Raises InputError for an id that cannot be a node (an object, null, NaN, an
    infinity).
    """
    if isinstance(value, list):
        return tuple(_node_key(v, where) for v in value)
    if value is None or isinstance(value, Mapping):
        raise InputError(f'{where}: node id {json.dumps(value)} is not a string, number or '
                         f'list')
    if isinstance(value, float) and not math.isfinite(value):
        raise InputError(f'{where}: node id {value} is not a finite number')
    return value


def _brief(value: Any) -> str:
    """``repr(value)``, shortened for an error message (an id may be 100 kB of text)."""
    text = repr(value)
    return text if len(text) <= 80 else f'{text[:60]}...{text[-15:]} ({len(text)} chars)'


def _check_finite_id(node: Any) -> None:
    """InputError if node id ``node`` holds NaN or an infinity (JSON would write null)."""
    stack = [node]
    while stack:
        x = stack.pop()
        if isinstance(x, tuple):
            stack.extend(x)
        elif isinstance(x, (float, np.floating)) and not math.isfinite(x):
            raise InputError(f'node id {node!r} is not finite (a map file holds no NaN or '
                             f'infinity)')


def _check_simple(G: nx.Graph) -> None:
    """InputError unless ``G`` can be written as a map (undirected, no parallel edges)."""
    if graph('the map', G).is_directed() or G.is_multigraph():
        raise InputError('a map must be a simple undirected graph')


def _all_finite_vectors(labels: list[Any]) -> bool:
    """Whether every label is a non-empty 1-D array of finite numbers (one numpy call)."""
    if not labels or not all(isinstance(x, np.ndarray) and x.ndim == 1 and x.size
                             for x in labels):
        return False
    try:
        return bool(np.isfinite(np.concatenate(labels)).all())
    except TypeError:
        return False


def _check_label(node: Any, label: Any) -> None:
    """InputError if map JSON could not hold ``label`` as a node label (as the reader)."""
    where = f'node {node!r}'
    if label is None:
        raise InputError(f'{where} has no "label" (a map needs one per node)')
    if isinstance(label, np.ndarray):
        if not _all_finite_vectors([label]):
            raise InputError(f'{where}: a fingerprint label must be a non-empty flat '
                             f'array of finite numbers')
        return
    if isinstance(label, np.generic):
        label = label.item()
    # scalars as they are: the JSON form of a non-finite float is null
    _label_from_json(label if isinstance(label, (str, int, float)) else _jsonable(label), where)


def _label_from_json(label: Any, where: str) -> Any:
    """A JSON label: list of numbers -> float64 array; str/number kept."""
    if isinstance(label, list):
        try:
            arr = np.asarray(label, dtype=np.float64)
        except (TypeError, ValueError) as exc:
            raise InputError(f'{where}: a list label must be a list of numbers ({exc})') from None
        except OverflowError:       # an integer beyond the float range, e.g. 400 digits
            raise InputError(f'{where}: a fingerprint label holds an integer beyond the '
                             f'range of a float (about {sys.float_info.max:.3g})') from None
        if arr.ndim != 1 or arr.size == 0:
            raise InputError(f'{where}: a fingerprint label must be a non-empty flat list of numbers')
        if not np.isfinite(arr).all():
            raise InputError(f'{where}: a fingerprint label holds NaN or infinity')
        return arr
    if isinstance(label, (dict, bool)) or label is None:
        raise InputError(f'{where}: label must be a string or a list of floats, got {label!r}')
    if isinstance(label, float) and not math.isfinite(label):
        raise InputError(f'{where}: label {label} is not a finite number')   # NaN != NaN
    if label == '':
        raise InputError(f'{where}: label is the empty string (n-gram files could not '
                         f'hold it)')
    return label


def _tuple_text(label: tuple, where: str) -> str:
    """The compact JSON text of a tuple label (InputError if JSON cannot give it back)."""
    def plain(x: Any) -> Any:
        if isinstance(x, tuple):
            return [plain(y) for y in x]
        if isinstance(x, np.generic):
            x = x.item()
        if isinstance(x, float) and not math.isfinite(x):
            raise InputError(f'{where}: tuple label {label!r} holds {x} (NaN != NaN, so '
                             f'no vertex would match it)')
        if isinstance(x, (str, int, float)):
            return x
        raise InputError(f'{where}: tuple label {label!r} holds {x!r}; a tuple label may '
                         f'hold only strings, numbers and tuples')
    out = plain(label)
    if _nested_deeper(out, MAX_JSON_DEPTH):       # the readers would refuse it
        raise InputError(f'{where}: tuple label nested more than {MAX_JSON_DEPTH} levels deep')
    # no spaces: a label stays one word of an n-gram file
    return json.dumps(out, separators=(',', ':'), ensure_ascii=False)


def _tuple_from_text(text: Any, where: str) -> tuple:
    """The tuple label whose JSON text :func:`_tuple_text` wrote (lists -> tuples)."""
    def back(x: Any) -> Any:
        if isinstance(x, list):
            return tuple(back(y) for y in x)
        if (isinstance(x, (str, int)) or isinstance(x, float) and math.isfinite(x)):
            return x
        raise ValueError(x)
    try:
        out = _loads(text, where) if isinstance(text, str) else None
        if not isinstance(out, list):
            raise ValueError(out)
        return back(out)
    except InputError:                                # nested too deep
        raise
    except ValueError:                                # JSONDecodeError is a ValueError
        raise InputError(f'{where}: {_LABEL_ENCODING} is {_JSON_TUPLE!r}, but the label '
                         f'{text!r} is not the JSON text of a list of strings, numbers '
                         f'and lists') from None


def _tagged(node: Any, attrs: Mapping[str, Any]) -> Mapping[str, Any]:
    """``attrs`` as map files hold them: a tuple label becomes its JSON text, tagged.

    Returns ``attrs`` itself when there is no tuple label.
    """
    label, tag = attrs.get('label'), attrs.get(_LABEL_ENCODING)
    if isinstance(label, tuple):
        if tag is not None:
            raise InputError(f'node {node!r}: attribute {_LABEL_ENCODING!r} is taken; map '
                             f'files use it to mark the tuple label')
        return {**attrs, 'label': _tuple_text(label, f'node {node!r}'),
                _LABEL_ENCODING: _JSON_TUPLE}
    if tag == _JSON_TUPLE:
        # the reader would decode this label as a tuple's JSON text
        raise InputError(f'node {node!r}: attribute {_LABEL_ENCODING}={_JSON_TUPLE!r} '
                         f'marks tuple labels, but the label is {label!r}')
    return attrs


def _untagged(attrs: dict[str, Any], where: str) -> dict[str, Any]:
    """Undo :func:`_tagged` in place: a tagged label becomes the tuple again."""
    if attrs.get(_LABEL_ENCODING) == _JSON_TUPLE:
        del attrs[_LABEL_ENCODING]
        attrs['label'] = _tuple_from_text(attrs.get('label'), where)
    return attrs


def _read_text(path: PathLike) -> str:
    p = _path(path)
    try:
        return p.read_text(encoding='utf-8-sig')   # a byte-order mark is not content
    except FileNotFoundError:
        raise InputError(f'{p}: no such file') from None
    except IsADirectoryError:
        raise InputError(f'{p}: is a directory, expected a file') from None
    except UnicodeDecodeError as exc:
        raise InputError(f'{p}: not UTF-8 text ({exc.reason} at byte {exc.start})') from None
    except OSError as exc:
        raise InputError(f'{p}: cannot read ({exc.strerror or exc})') from None


#: Deepest nesting of lists and objects a JSON input may have. Maps, histories and
#: fingerprint files need a few levels; the readers and the checks after them recurse
#: per level, so a deeper file would end in a RecursionError instead of an InputError.
MAX_JSON_DEPTH = 100


def _nested_deeper(value: Any, limit: int) -> bool:
    """Whether lists/objects in ``value`` nest more than ``limit`` levels (no recursion)."""
    stack = [(value, 1)]
    while stack:
        v, depth = stack.pop()
        items = v.values() if isinstance(v, dict) else v
        if depth > limit:
            return True
        stack.extend((x, depth + 1) for x in items if isinstance(x, (dict, list)))
    return False


def _too_deep(where: PathLike) -> InputError:
    return InputError(f'{where}: JSON nested more than {MAX_JSON_DEPTH} levels deep (no map, '
                      f'history or fingerprint file needs that many)')


class _NotFinite(Exception):
    """A number a map cannot hold (NaN, an infinity, 1e400); ``token`` is its JSON text."""

    def __init__(self, token: str) -> None:
        super().__init__(token)
        self.token = token


def _no_constant(token: str) -> Any:
    raise _NotFinite(token)          # NaN, Infinity, -Infinity: not JSON, Python's extension


def _finite_float(text: str) -> float:
    x = float(text)
    if not math.isfinite(x):         # 1e400 parses as inf
        raise _NotFinite(text)
    return x


def _loads(text: str, where: PathLike, *, finite: bool = False) -> Any:
    """``json.loads(text)``, refused (InputError naming ``where``) if nested too deep.

    With ``finite``, NaN, infinities and numbers beyond the float range are refused as
    well (a map holds none: its writers store NaN as null). Text that is not JSON raises
    ValueError (a JSONDecodeError, or an integer of too many digits); the caller words it.
    """
    hooks: dict[str, Any] = ({'parse_constant': _no_constant, 'parse_float': _finite_float}
                             if finite else {})
    try:
        data = json.loads(text, **hooks)
    except RecursionError:          # the decoder's own limit, about 1000 levels
        raise _too_deep(where) from None
    except _NotFinite as exc:
        raise InputError(f'{where}: {exc.token} is not a finite number (a map holds none; '
                         f'JSON has no NaN or infinity)') from None
    if isinstance(data, (dict, list)) and _nested_deeper(data, MAX_JSON_DEPTH):
        raise _too_deep(where)
    return data


def _parse_json(text: str, path: PathLike, *, finite: bool = False) -> Any:
    """The JSON value of ``text`` (read from ``path``); InputError naming ``path``."""
    try:
        return _loads(text, path, finite=finite)
    except InputError:
        raise
    except json.JSONDecodeError as exc:
        raise InputError(f'{path}: malformed JSON at line {exc.lineno} column {exc.colno}: '
                         f'{exc.msg}') from None
    except ValueError as exc:       # e.g. an integer of more than 4300 digits
        raise InputError(f'{path}: malformed JSON ({exc})') from None


def _read_json(path: PathLike) -> Any:
    return _parse_json(_read_text(path), path)


def _check_odd(n: int, where: str) -> int:
    if n < 1 or n % 2 == 0:
        raise InputError(f'{where}: n-grams must have odd length n >= 1, got length {n}')
    return n


# --------------------------------------------------------------------------- map JSON

def map_to_json(G: nx.Graph, *, n: int | None = None, assignment: Sequence[Any] | None = None,
                extra: Mapping[str, Any] | None = None) -> dict[str, Any]:
    """Node-link data of a labelled map, ready for :func:`json.dumps`.

    Parameters
    ----------
    G : networkx.Graph
        Undirected labelled graph (node attribute ``label``: ``str``, number, tuple
        of strings/numbers/tuples, or 1-D array).
    n : int, optional
        Gram length the map is consistent with; stored as ``"n"``.
    assignment : sequence of node ids, optional
        Map vertex id of every history step; stored as ``"assignment"``.
    extra : mapping, optional
        Further top-level keys (``"schema"``, ``"current_place"``, ...). They may
        not replace the node-link structure keys; an ``"n"`` or ``"assignment"`` here
        is checked as the keyword is.

    Returns
    -------
    dict
        Plain JSON types only: numpy arrays become lists, numpy scalars Python
        numbers, tuples lists; tuple labels become tagged JSON text (see the module
        docstring).

    Raises
    ------
    InputError
        If ``G`` is not a networkx graph, is directed or a multigraph, a node has an
        attribute ``"id"`` or an
        edge one named ``"source"`` or ``"target"`` (the file's own keys), a node has no
        label or one that
        :func:`read_map_json` would refuse (NaN, the empty string, a tuple holding a
        list, ...), a node id holds NaN or an infinity, ``n`` is not an odd integer
        >= 1, an assignment entry is not a node of ``G``, ``extra`` shadows a
        structure key, or a node id, attribute,
        assignment entry or ``extra`` value is not JSON (an object, bytes, ...; the
        message says where).

    Examples
    --------
    >>> G = nx.Graph([(0, 1)]); nx.set_node_attributes(G, {0: 'A', 1: 'B'}, 'label')
    >>> d = map_to_json(G, n=3)
    >>> d['n'], [v['label'] for v in d['nodes']], len(d['edges'])
    (3, ['A', 'B'], 1)
    """
    _check_simple(G)
    extra = dict(extra or {})
    for key in extra:
        if key in _STRUCTURE_KEYS:
            raise InputError(f'extra key {key!r} would overwrite the node-link structure')
    # "n" and "assignment" in extra get the checks of the keywords (the reader's)
    if 'n' in extra:
        if n is not None:
            raise InputError("n is given twice (n= and extra['n'])")
        n = extra.pop('n')
    if 'assignment' in extra:
        if assignment is not None:
            raise InputError("assignment is given twice (assignment= and extra['assignment'])")
        assignment = extra.pop('assignment')
    if n is not None:
        n = check_n(n)
    for node in G:
        _check_finite_id(node)
    # the layout below would overwrite these attributes with the ids, losing their values
    for node, attrs in G.nodes(data=True):
        if 'id' in attrs:
            raise InputError(f"node {node!r}: attribute 'id' is taken; map JSON stores the "
                             f'node id under it')
    for u, v, attrs in G.edges(data=True):
        taken = sorted({'source', 'target'} & set(attrs))
        if taken:
            raise InputError(f'edge {u!r}-{v!r}: attribute {taken[0]!r} is taken; map JSON '
                             f'stores the edge ends under "source" and "target"')
    # networkx's node-link layout, built here: the keyword naming "edges" changed in
    # networkx 3.4 and a ROS install's networkx may be older (Ubuntu 24.04: 3.2)
    data: dict[str, Any] = {
        'directed': False, 'multigraph': False, 'graph': dict(G.graph),
        'nodes': [{**attrs, 'id': node} for node, attrs in G.nodes(data=True)],
        'edges': [{**attrs, 'source': u, 'target': v}
                  for u, v, attrs in _adjacency_ordered_edges(G)]}
    # tuple labels go as tagged text; what the reader would refuse is not written
    nodes = [_tagged(node['id'], node) for node in data['nodes']]
    if not _all_finite_vectors([node.get('label') for node in nodes]):
        for node in nodes:
            _check_label(node['id'], node.get('label'))
    data['graph'] = _attrs_json(data['graph'], 'graph')
    data['nodes'] = [{**_attrs_json(node, f'node {node["id"]!r}', skip='id'),
                      'id': _jsonable(node['id'], f'node id {node["id"]!r}')}
                     for node in nodes]
    data['edges'] = [_attrs_json(e, f'edge {e["source"]!r}-{e["target"]!r}')
                     for e in data['edges']]
    if n is not None:
        data['n'] = n
    if assignment is not None:
        data['assignment'] = _assignment_json(G, assignment)
    for key, value in extra.items():
        data[key] = _jsonable(value, f'extra {key!r}')
    for key, value in data.items():
        # read_map_json refuses a file nested deeper (the file is one level more)
        if isinstance(value, (dict, list)) and _nested_deeper(value, MAX_JSON_DEPTH - 1):
            raise InputError(f'map {key!r}: lists and objects nested more than '
                             f'{MAX_JSON_DEPTH} levels deep in the file (read_map_json '
                             f'would refuse it)')
    return data


def _adjacency_ordered_edges(G: nx.Graph) -> list[tuple[Any, Any, dict[str, Any]]]:
    """The edges of ``G`` in an order that adding them gives every node's neighbours in
    ``G``'s order.

    A reader adds edges in file order, and a node's neighbours are in the order its edges
    were added; ``G.edges()`` lists them node by node, which can differ (Wean Hall: the
    neighbours of place 3 are 5, 6, 2, but the edge 2-3 comes first). A random walk draws
    from the neighbour list, so the order is part of the map. Every graph built by adding
    and removing edges has such an order (that of the last additions); for one that has
    none (its adjacency changed by hand) all go in ``G.edges()`` order.
    """
    edges = list(G.edges(data=True))
    index = {frozenset((u, v)): i for i, (u, v, _) in enumerate(edges)}
    before: nx.DiGraph = nx.DiGraph()    # edge -> the edges that must follow it
    before.add_nodes_from(range(len(edges)))
    for u, nbrs in G.adj.items():
        chain = [index[frozenset((u, v))] for v in nbrs]
        before.add_edges_from(zip(chain, chain[1:]))
    try:                                             # the smallest first: deterministic
        order = list(nx.lexicographical_topological_sort(before))
    except nx.NetworkXUnfeasible:                    # a cycle of constraints (see above)
        order = list(range(len(edges)))
    return [edges[i] for i in order]


def _attrs_json(attrs: Mapping[Any, Any], where: str, skip: str = '') -> dict[str, Any]:
    """Plain JSON copies of the attributes of ``where`` (a node, an edge, the graph)."""
    return {k if isinstance(k, str) else str(k): _jsonable(v, f'{where} attribute {k!r}')
            for k, v in attrs.items() if k != skip}


def _assignment_json(G: nx.Graph, assignment: Any) -> list[Any]:
    """The JSON form of an assignment; InputError for an entry that is no node of ``G``."""
    try:
        steps = list(assignment)
    except TypeError:
        raise InputError(f'assignment must be a sequence of node ids, got '
                         f'{type(assignment).__name__}') from None
    out = []
    for t, v in enumerate(steps):
        if type(v) is int and v in G:          # the common case (an int-labelled map)
            out.append(v)
            continue
        jv = _jsonable(v, f'assignment entry {t}')
        try:
            ok = v in G
        except TypeError:                      # unhashable, e.g. [0, 1]
            ok = False
        if not ok:
            try:                               # [0, 1] names the node (0, 1), as on reading
                ok = _node_key(jv) in G
            except (InputError, TypeError):
                ok = False
        if not ok:
            raise InputError(f'assignment entry {t} ({v!r}) is not a node of the map')
        out.append(jv)
    return out


def map_from_json(data: Mapping[str, Any], *, source: str = 'map') -> nx.Graph:
    """Build the graph of map JSON (node-link data with ``"edges"``).

    Parameters
    ----------
    data : mapping
        Parsed JSON. ``"links"`` is accepted in place of ``"edges"`` (older
        networkx default). ``"directed"``/``"multigraph"`` must be false or absent.
    source : str
        Name used in error messages (e.g. the file name).

    Returns
    -------
    networkx.Graph
        Labels that are lists of numbers become ``float64`` arrays; tagged tuple
        labels become tuples again; node ids that are JSON lists become tuples.
        Graph attributes come from ``"graph"``.

    Raises
    ------
    InputError
        Not node-link data, a node without ``"label"`` or with one that is not a
        map label (see :func:`map_to_json`), an edge to an unknown node, an edge
        listed twice (either way round), a directed or multi graph.
    """
    if not isinstance(data, Mapping):
        raise InputError(f'{source}: expected a JSON object with "nodes" and "edges", '
                         f'got {type(data).__name__}')
    if 'nodes' not in data:
        raise InputError(f'{source}: not node-link data (no "nodes" key)')
    edges_key = 'edges' if 'edges' in data else 'links' if 'links' in data else None
    if edges_key is None:
        raise InputError(f'{source}: not node-link data (no "edges" key)')
    if data.get('directed') or data.get('multigraph'):
        raise InputError(f'{source}: a map must be undirected and simple '
                         f'(directed/multigraph must be false)')
    nodes, edges = data['nodes'], data[edges_key]
    if not isinstance(nodes, list) or not isinstance(edges, list):
        raise InputError(f'{source}: "nodes" and "{edges_key}" must be lists')
    G: nx.Graph = nx.Graph()
    graph_attrs = data.get('graph') or {}
    if not isinstance(graph_attrs, Mapping):
        raise InputError(f'{source}: "graph" must be an object')
    # copies: the graph must not share lists or dicts with the caller's data
    G.graph.update(copy.deepcopy(dict(graph_attrs)))
    for i, node in enumerate(nodes):
        if not isinstance(node, Mapping) or 'id' not in node:
            raise InputError(f'{source}: node #{i} is not an object with an "id"')
        nid = _node_key(node['id'], source)
        if nid in G:
            raise InputError(f'{source}: duplicate node id {node["id"]!r}')
        if 'label' not in node:
            raise InputError(f'{source}: node {node["id"]!r} has no "label"')
        where = f'{source}: node {node["id"]!r}'
        attrs = {k: copy.deepcopy(v) for k, v in node.items() if k not in ('id', 'label')}
        attrs['label'] = _label_from_json(node['label'], where)
        G.add_node(nid, **_untagged(attrs, where))
    first_edge: dict[frozenset, int] = {}
    for i, edge in enumerate(edges):
        if not isinstance(edge, Mapping) or 'source' not in edge or 'target' not in edge:
            raise InputError(f'{source}: edge #{i} is not an object with "source" and "target"')
        u, v = _node_key(edge['source'], source), _node_key(edge['target'], source)
        for end in (u, v):
            if end not in G:
                raise InputError(f'{source}: edge #{i} refers to unknown node {end!r}')
        # a second entry would silently merge into the first (its attributes overwriting)
        j = first_edge.setdefault(frozenset((u, v)), i)
        if j != i:
            raise InputError(f'{source}: edge {_brief(edge["source"])}-'
                             f'{_brief(edge["target"])} is listed twice (edges #{j} and '
                             f'#{i}); a map is a simple graph')
        G.add_edge(u, v, **{k: copy.deepcopy(w) for k, w in edge.items()
                            if k not in ('source', 'target')})
    return G


def write_map_json(path: PathLike, G: nx.Graph, **kw: Any) -> Path:
    """Write :func:`map_to_json` ``(G, **kw)`` to ``path`` (UTF-8, indented).

    Parameters
    ----------
    path : str or os.PathLike
        Output file; its folder must exist.
    G : networkx.Graph
        The map.
    **kw
        ``n``, ``assignment``, ``extra`` as in :func:`map_to_json`.

    Returns
    -------
    pathlib.Path
        ``path`` as a ``Path``.

    Raises
    ------
    InputError
        If :func:`map_to_json` rejects its arguments, the folder does not exist or
        the file cannot be written. Nothing is written then.
    """
    text = json.dumps(map_to_json(G, **kw), indent=1, allow_nan=False)
    return write_replacing(path, lambda tmp: tmp.write_text(text + '\n', encoding='utf-8'))


def read_map_json(path: PathLike) -> tuple[nx.Graph, dict[str, Any]]:
    """Read a map JSON file.

    Parameters
    ----------
    path : str or os.PathLike
        The map JSON file.

    Returns
    -------
    G : networkx.Graph
        As :func:`map_from_json`.
    meta : dict
        Every top-level key that is not node-link structure (``"n"``,
        ``"assignment"``, ``"schema"``, ``"current_place"``, ...). Entries of
        ``"assignment"`` are node ids of ``G`` (lists become tuples, as in ``G``); a
        ``"current_place"`` list becomes a tuple too.

    Raises
    ------
    InputError
        Missing file, malformed JSON, not a map, an ``"n"`` that is not an odd
        integer >= 1, an ``"assignment"`` that is not a list of node ids of the map.
    """
    data = _parse_json(_read_text(path), path, finite=True)
    G = map_from_json(data, source=str(path))
    meta = {k: v for k, v in data.items() if k not in _STRUCTURE_KEYS}
    if 'n' in meta:
        n = meta['n']
        if not isinstance(n, int) or isinstance(n, bool):
            raise InputError(f'{path}: "n" must be an integer, got {n!r}')
        if n < 1 or n % 2 == 0:                # map_to_json writes no other
            raise InputError(f'{path}: "n" must be an odd gram length >= 1, got {n}')
    if 'assignment' in meta:
        meta['assignment'] = _assignment_from_json(meta['assignment'], G, str(path))
    if isinstance(meta.get('current_place'), list):
        # a tuple id, written as a list: restored as assignment entries are (it may
        # name a vertex merged away, so it need not be a node)
        with contextlib.suppress(InputError):      # [null] can be no node id: as it is
            meta['current_place'] = _node_key(meta['current_place'], str(path))
    return G, meta


def _assignment_from_json(value: Any, G: nx.Graph, source: str) -> list[Any]:
    """An assignment read from JSON: entries restored as node ids, each a node of ``G``."""
    if not isinstance(value, list):
        raise InputError(f'{source}: "assignment" must be a list of node ids, got '
                         f'{type(value).__name__}')
    out = []
    for t, v in enumerate(value):
        try:
            key = _node_key(v, source)         # lists -> tuples, as node ids
            ok = key in G
        except InputError:                     # null or an object: never a node
            ok = False
        if not ok:
            raise InputError(f'{source}: assignment entry {t} ({json.dumps(v)}) is not a '
                             f'node of the map')
        out.append(key)
    return out


# --------------------------------------------------------------------------- GraphML

def write_graphml(path: PathLike, G: nx.Graph) -> Path:
    """Write a labelled map as GraphML.

    An attribute that holds a list, tuple, array, dict or set anywhere (fingerprint
    labels, ``pos``), or a string XML cannot hold as text (a control character, a lone
    surrogate, ``'\\r'``), is stored as JSON for every node (edge) that has it; such
    names are listed, comma separated, in the graph attribute ``json_attributes`` so
    :func:`read_graphml` restores them. Node ids keep their type: the graph attribute
    ``node_ids`` says whether they are all ``int``, all ``str``, or JSON strings (any
    other mix, e.g. ``1`` next to ``'1'``, or strings XML cannot hold). ``None``
    attributes are dropped. Labels follow the rules of map JSON (every node has one;
    see :func:`map_to_json`); tuple labels are stored as there (tagged JSON text), so
    they come back as tuples.

    Parameters
    ----------
    path : str or os.PathLike
        Output file; its folder must exist.
    G : networkx.Graph
        The map (undirected, simple).

    Returns
    -------
    pathlib.Path
        ``path`` as a ``Path``.

    Raises
    ------
    InputError
        Not a networkx graph, a directed or multi graph, a label :func:`read_graphml`
        would refuse, a node
        id that holds NaN or an infinity, a value neither GraphML nor JSON can hold
        (the message says where), a folder that does not exist, or a file that
        cannot be written. Nothing is written then.
    """
    _check_simple(G)
    nodes = list(G.nodes)
    for node in nodes:
        _check_finite_id(node)
    if all(isinstance(v, int) and not isinstance(v, bool) for v in nodes):
        id_mode = 'int'
    elif all(isinstance(v, str) and _XML_BAD.search(v) is None for v in nodes):
        id_mode = 'str'
    else:                         # JSON text is ASCII: it escapes what XML cannot hold
        id_mode = 'json'

    def gid(v: Any) -> Any:
        return json.dumps(_jsonable(v, f'node id {v!r}')) if id_mode == 'json' else v

    def as_json(kind: str, items: Iterator[Mapping[str, Any]]) -> set[str]:
        """Names of the attributes stored as JSON, checked: GraphML keeps the names."""
        names: set[str] = set()
        out: set[str] = set()
        for attrs in items:
            for k, v in attrs.items():
                names.add(k)
                if _is_structured(v) or isinstance(v, str) and _XML_TEXT_BAD.search(v):
                    out.add(k)    # an XML text would lose the string (or be malformed)
        for k in names:
            if isinstance(k, str) and _XML_BAD.search(k):
                raise InputError(f'{kind} attribute {k!r}: GraphML cannot hold this name '
                                 f'(a character XML 1.0 does not allow)')
        for k in out:
            if ',' in str(k):
                raise InputError(f'{kind} attribute {k!r}: the name of an attribute stored '
                                 f'as JSON cannot hold a comma (json_attributes lists them)')
        return out

    # tuple labels go as tagged JSON text, as in map JSON
    node_attrs = {node: _tagged(node, attrs) for node, attrs in G.nodes(data=True)}
    node_json = as_json('node', iter(node_attrs.values()))
    edge_json = as_json('edge', (a for _, _, a in G.edges(data=True)))
    graph_json = as_json('graph', iter([{k: v for k, v in G.graph.items()
                                         if k not in ('json_attributes', 'node_ids')}]))
    if not _all_finite_vectors([attrs.get('label') for attrs in node_attrs.values()]):
        # the labels map JSON takes, as read_graphml checks them (one numpy call if all
        # are fingerprints)
        for node, attrs in node_attrs.items():
            _check_label(node, attrs.get('label'))

    def clean(attrs: Mapping[str, Any], as_json: set[str], where: str) -> dict[str, Any]:
        out: dict[str, Any] = {}
        for k, v in attrs.items():
            if v is None:
                continue
            if k in as_json:
                plain = _jsonable(v, f'{where} attribute {k!r}')
                if isinstance(plain, (dict, list)) and _nested_deeper(plain, MAX_JSON_DEPTH):
                    raise InputError(f'{where} attribute {k!r}: nested more than '
                                     f'{MAX_JSON_DEPTH} levels deep (read_graphml would '
                                     f'refuse it)')
                out[k] = json.dumps(plain)
                continue
            v = v.item() if isinstance(v, np.generic) else v
            if not isinstance(v, (str, int, float)):   # bool is an int
                raise InputError(f'{where} attribute {k!r}: GraphML cannot hold a value of '
                                 f'type {type(v).__name__} (use numbers, strings, lists or '
                                 f'dicts)')
            out[k] = v
        return out

    H: nx.Graph = nx.Graph()
    H.graph.update(clean({k: v for k, v in G.graph.items()
                          if k not in ('json_attributes', 'node_ids')}, graph_json, 'graph'))
    H.graph['node_ids'] = id_mode
    for node, attrs in node_attrs.items():
        H.add_node(gid(node), **clean(attrs, node_json, f'node {node!r}'))
    edges = [(gid(u), gid(v), clean(attrs, edge_json, f'edge {u!r}-{v!r}'))
             for u, v, attrs in _adjacency_ordered_edges(G)]
    H.add_edges_from(edges)
    encoded = ({f'graph:{k}' for k in graph_json} | {f'node:{k}' for k in node_json}
               | {f'edge:{k}' for k in edge_json})
    if encoded:
        H.graph['json_attributes'] = ','.join(sorted(encoded))

    def write(tmp: Path) -> None:
        writer = _EdgeOrderWriter(edges, encoding='utf-8', prettyprint=True)
        writer.add_graph_element(H)
        with open(tmp, 'wb') as f:
            writer.dump(f)

    return write_replacing(path, write)


class _EdgeOrderWriter(nx.readwrite.graphml.GraphMLWriter):
    """networkx's GraphML writer, with the edges in a given order.

    Its own writes ``G.edges()``, node by node; a reader adds edges in file order, so
    that would change the neighbour order (see :func:`_adjacency_ordered_edges`). The
    plain writer, not the lxml one ``nx.write_graphml`` picks when lxml is installed:
    the same file wherever it is written.
    """

    def __init__(self, edges: list[tuple[Any, Any, dict[str, Any]]], **kwargs: Any) -> None:
        super().__init__(**kwargs)
        self._ordered = edges

    def add_edges(self, G: nx.Graph, graph_element: Any) -> None:
        default = G.graph.get('edge_default', {})
        for u, v, data in self._ordered:
            element = self.myElement('edge', source=str(u), target=str(v))
            self.add_attributes('edge', element, data, default)
            graph_element.append(element)


def _canonical_int(text: Any) -> bool:
    """Whether ``text`` is a string that ``str(int(text))`` gives back (ASCII digits)."""
    if not isinstance(text, str) or not text.isascii():
        return False
    try:
        return str(int(text)) == text
    except ValueError:            # not an integer, or more digits than int() takes
        return False


def _graphml_json(text: str, where: str) -> Any:
    """A JSON piece of a GraphML file, as strict as map JSON (depth, finite numbers)."""
    try:
        return _loads(text, where, finite=True)
    except InputError:
        raise
    except ValueError:              # JSONDecodeError, or an integer of too many digits
        raise InputError(f'{where} is not valid JSON') from None


#: A character XML 1.0 cannot hold at all (not even as a character reference), and, for
#: element text, also '\r', which XML parsers read as '\n' (attributes escape it).
_XML_BAD = re.compile('[^\t\n\r\x20-\ud7ff\ue000-\ufffd\U00010000-\U0010ffff]')
_XML_TEXT_BAD = re.compile('[^\t\n\x20-\ud7ff\ue000-\ufffd\U00010000-\U0010ffff]')


def _is_structured(value: Any) -> bool:
    """Whether GraphML cannot hold ``value`` as it is (it is stored as JSON)."""
    return isinstance(value, (np.ndarray, list, tuple, dict, set, frozenset))


def _graphml_edge_positions(path: Path) -> dict[frozenset[str | None], int]:
    """Where each edge (its two ends, as text) first comes in a GraphML file."""
    position: dict[frozenset[str | None], int] = {}
    for _, element in ElementTree.iterparse(path):
        if element.tag.rsplit('}', 1)[-1] == 'edge':    # with the namespace or without
            position.setdefault(frozenset((element.get('source'), element.get('target'))),
                                len(position))
    return position


def read_graphml(path: PathLike) -> nx.Graph:
    """Read a GraphML map written by :func:`write_graphml`.

    Attributes named in ``json_attributes`` are decoded; list labels become
    ``float64`` arrays, tagged tuple labels tuples. Node ids get the type the graph
    attribute ``node_ids`` names (``int``, ``str``, or ``json``: tuples become tuples
    again). In a file without it (another program's), ids become ``int`` when every
    one is an integer as ``str(int)`` writes it (``'7'``, ``'-3'``; not ``'07'``,
    ``'+7'`` or ``'²'``), and stay strings otherwise.

    Parameters
    ----------
    path : str or os.PathLike
        The GraphML file.

    Returns
    -------
    networkx.Graph

    Raises
    ------
    InputError
        Missing file, not GraphML, a directed or multi graph, an encoded
        attribute or node id that is not valid JSON (or nested deeper than
        ``MAX_JSON_DEPTH``, or holding NaN or an infinity), two ids that are one node
        (``'1'`` and ``'1.0'`` as JSON), a node without a label or with one map JSON
        refuses (NaN, an infinity, a bool, the empty string, a list label that is not
        a non-empty flat list of numbers), or a tagged tuple label that is not the
        JSON text of a list.
    """
    p = _path(path)
    if not p.is_file():
        raise InputError(f'{p}: no such file')
    try:
        H = nx.read_graphml(p)
    except (nx.NetworkXError, SyntaxError, ValueError, KeyError) as exc:
        # ElementTree's ParseError is a SyntaxError subclass.
        raise InputError(f'{p}: not valid GraphML ({exc})') from None
    if H.is_directed() or H.is_multigraph():
        raise InputError(f'{p}: a map must be undirected and simple')
    encoded = set(filter(None, str(H.graph.pop('json_attributes', '')).split(',')))
    for key in ('node_default', 'edge_default'):
        if H.graph.get(key) == {}:
            del H.graph[key]

    def decode(kind: str, key: str, value: Any, where: str) -> Any:
        if f'{kind}:{key}' not in encoded or not isinstance(value, str):
            return value
        out = _graphml_json(value, f'{p}: {where} attribute {key!r}')
        return tuple(out) if isinstance(out, list) and key == 'pos' else out

    ids = list(H.nodes)
    id_mode = H.graph.pop('node_ids', None)
    if id_mode is None:           # a file of an earlier version, or of another program
        # only ids that str(int) gives back: '01' next to '1' would merge into one node
        id_mode = 'int' if ids and all(map(_canonical_int, ids)) else 'old'
    elif id_mode not in ('int', 'str', 'json'):
        raise InputError(f'{p}: node_ids must be int, str or json, got {id_mode!r}')

    def node_id(i: str) -> Any:
        if id_mode == 'int':
            if not _canonical_int(i):
                raise InputError(f'{p}: node id {_brief(i)} is not an integer as '
                                 f'write_graphml writes them (node_ids is int)')
            return int(i)
        if id_mode == 'json':
            return _node_key(_graphml_json(i, f'{p}: node id {_brief(i)}'), str(p))
        if id_mode == 'old' and 'node:@id' in encoded and i[:1] == '[':
            try:
                return _node_key(_loads(i, f'{p}: node id {_brief(i)}', finite=True), str(p))
            except InputError:      # JSON, but too deep or no node id
                raise
            except ValueError:      # not JSON: an id such as '[A]'
                return i
        return i

    relabel = {i: node_id(i) for i in ids}
    first: dict[Any, str] = {}
    for i, v in relabel.items():   # e.g. JSON ids '1' and '1.0': one networkx node
        j = first.setdefault(v, i)
        if j != i:
            raise InputError(f'{p}: node ids {_brief(j)} and {_brief(i)} are both the node '
                             f'{_brief(v)}')
    G: nx.Graph = nx.Graph()
    G.graph.update({k: decode('graph', k, v, 'graph') for k, v in H.graph.items()})
    for node, attrs in H.nodes(data=True):
        where = f'node {_brief(node)}'
        out = {k: decode('node', k, v, where) for k, v in attrs.items()}
        if 'label' not in out:
            raise InputError(f'{p}: {where} has no "label" (a map needs one per node)')
        # the rules of map JSON, whether the label was stored as JSON or as GraphML text
        out['label'] = _label_from_json(out['label'], f'{p}: {where}')
        G.add_node(relabel[node], **_untagged(out, f'{p}: {where}'))
    # networkx's reader lists each node's neighbours node by node; the file's order is
    # the writer's (write_graphml), which gives the neighbour order of the map written
    position = _graphml_edge_positions(p)
    edges = sorted(H.edges(data=True),
                   key=lambda e: position.get(frozenset(e[:2]), len(position)))
    for u, v, attrs in edges:
        where = f'edge {_brief(u)}-{_brief(v)}'
        G.add_edge(relabel[u], relabel[v], **{k: decode('edge', k, w, where)
                                              for k, w in attrs.items()})
    return G


# --------------------------------------------------------------------------- inputs

def read_grams_file(path: PathLike) -> tuple[set[tuple[str, ...]], int]:
    """Read an n-gram file: one n-gram per line, labels separated by white space.

    Parameters
    ----------
    path : str or os.PathLike
        The n-gram file.

    Returns
    -------
    grams : set of tuple of str
        The distinct n-grams.
    n : int
        The common gram length (odd).

    Raises
    ------
    InputError
        Missing/unreadable file, no grams, grams of different lengths (naming
        the first offending line), even gram length.

    Examples
    --------
    A file with the lines ``A B A`` and ``B A B`` gives
    ``({('A', 'B', 'A'), ('B', 'A', 'B')}, 3)``.
    """
    text = _read_text(path)
    grams: set[tuple[str, ...]] = set()
    n: int | None = None
    first_line = 0
    for lineno, line in enumerate(text.splitlines(), start=1):
        labels = tuple(line.split())
        if not labels:
            continue
        if n is None:
            n, first_line = len(labels), lineno
        elif len(labels) != n:
            raise InputError(f'{path}: line {lineno} has {len(labels)} labels, but line '
                             f'{first_line} has {n}; all n-grams must have the same length')
        grams.add(labels)
    if n is None:
        raise InputError(f'{path}: no n-grams (file is empty or blank)')
    _check_odd(n, f'{path}')
    return grams, n


def read_history_file(path: PathLike) -> list[str]:
    """Read a label history: one label per line, or a JSON list of labels.

    A file whose name ends in ``.json`` is a JSON list (anything else there is an
    error). Any other file is a JSON list when its whole content is one (it starts
    with ``[`` and parses), and otherwise one label per line: a text history whose
    labels look like ``[A]`` stays text. JSON numbers are turned into strings
    (``[1, 2]`` -> ``['1', '2']``). In the text form every line is stripped and
    blank lines are skipped.

    Parameters
    ----------
    path : str or os.PathLike
        The history file.

    Returns
    -------
    list of str
        The labels in order.

    Raises
    ------
    InputError
        Missing file, a ``.json`` file that is not a JSON list of strings/numbers
        (the message says to rename a one-label-per-line history), a non-finite
        number or empty label, an empty history.
    """
    text = _read_text(path)
    data = None
    if str(path).lower().endswith('.json'):
        try:
            data = _parse_json(text, path)
            if not isinstance(data, list):
                raise InputError(f'{path}: a JSON history must be a list of labels, '
                                 f'got {type(data).__name__}')
        except InputError as exc:
            raise InputError(f'{exc} (a .json file is read as JSON; a history of one label '
                             f'per line needs another name, e.g. .txt)') from None
    elif text.lstrip().startswith('['):
        with contextlib.suppress(InputError):     # not JSON: labels such as [A]
            data = _parse_json(text, path)
        if not isinstance(data, list):
            data = None
    if data is not None:
        history = []
        for i, label in enumerate(data):
            if isinstance(label, bool) or not isinstance(label, (str, int, float)):
                raise InputError(f'{path}: history entry {i} must be a string or number, '
                                 f'got {label!r}')
            if isinstance(label, float) and not math.isfinite(label):
                raise InputError(f'{path}: history entry {i} is not finite')
            s = str(label)
            if not s.strip():
                raise InputError(f'{path}: history entry {i} is an empty label')
            history.append(s)
    else:
        history = [s for s in (line.strip() for line in text.splitlines()) if s]
    if not history:
        raise InputError(f'{path}: the history is empty')
    return history


def _fits_float(x: int | float) -> bool:
    """Whether a JSON number converts to a float (an integer of 309 digits does not)."""
    try:
        float(x)
    except OverflowError:
        return False
    return True


def rows_array(rows: list[Any], where: str, item: str = 'fingerprint') -> np.ndarray:
    """Rows of numbers parsed from JSON as a float64 array (T, D), checked row by row.

    The JSON reading of :func:`read_fingerprints_file`, shared with the recordings of an
    environment file (:func:`topomap_ros.core.recorded.read_environment`). Finiteness
    and the shape are left to the caller.

    Parameters
    ----------
    rows : list
        Parsed JSON: a list of lists of numbers.
    where : str
        Prefix of error messages (the file name, possibly with a place).
    item : str
        What one row is called in error messages.

    Returns
    -------
    numpy.ndarray
        float64 array (len(rows), D).

    Raises
    ------
    InputError
        A row that is not a list, rows of different lengths, a non-number (booleans
        included), an integer beyond the float range.
    """
    width = None
    for t, row in enumerate(rows):
        if not isinstance(row, list):
            raise InputError(f'{where}: {item} {t} is not a list of numbers')
        if width is None:
            width = len(row)
        elif len(row) != width:
            raise InputError(f'{where}: {item} {t} has {len(row)} values, {item} 0 '
                             f'has {width}; all rows must have the same length')
        for x in row:
            if isinstance(x, bool) or not isinstance(x, (int, float)):
                raise InputError(f'{where}: {item} {t} contains a non-number {x!r}')
    try:
        arr = np.asarray(rows, dtype=np.float64)
    except OverflowError:       # an integer beyond the float range, e.g. 400 digits
        t, d = next((t, d) for t, row in enumerate(rows) for d, x in enumerate(row)
                    if not _fits_float(x))
        raise InputError(f'{where}: {item} {t} has an integer at position {d} beyond '
                         f'the range of a float (about {sys.float_info.max:.3g})') from None
    if arr.size == 0 and width is not None:
        arr = arr.reshape(len(rows), width)
    return arr


def read_fingerprints_file(path: PathLike) -> np.ndarray:
    """Read a fingerprint history: JSON ``{"fingerprints": [[...], ...]}`` or ``.npy`` (T, D).

    Parameters
    ----------
    path : str or os.PathLike
        The history file; ``.npy`` by suffix, JSON otherwise.

    Returns
    -------
    numpy.ndarray
        float64 array of shape (T, D), T >= 1, D >= 1, all finite.

    Raises
    ------
    InputError
        Missing file, malformed JSON or ``.npy``, missing ``"fingerprints"``,
        ragged rows, non-numbers, NaN or infinity, an empty history, wrong shape.
    """
    p = _path(path)
    if p.suffix.lower() == '.npz':
        raise InputError(f'{p}: an .npz archive; save the (T, D) array alone as .npy '
                         f'(numpy.save) or as JSON')
    if p.suffix.lower() == '.npy':
        if p.is_dir():
            raise InputError(f'{p}: is a directory, expected a file')
        if not p.is_file():
            raise InputError(f'{p}: no such file')
        try:
            with p.open('rb') as f:
                magic = f.read(6)
            raw = np.load(p, allow_pickle=False) if magic == b'\x93NUMPY' else None
        except (ValueError, OSError, EOFError) as exc:
            raise InputError(f'{p}: not a readable .npy array ({exc})') from None
        if raw is None:     # without the header np.load reads a pickle, and says so
            raise InputError(f'{p}: not a .npy file (no NumPy header, as numpy.save writes; '
                             f'a JSON history needs a name not ending in .npy)')
        if not isinstance(raw, np.ndarray) or raw.dtype.kind not in 'iuf':
            raise InputError(f'{p}: expected a numeric array, got dtype {getattr(raw, "dtype", "?")}')
        arr = raw.astype(np.float64)
    else:
        data = _read_json(p)
        if not isinstance(data, Mapping) or 'fingerprints' not in data:
            raise InputError(f'{p}: expected a JSON object {{"fingerprints": [[...], ...]}}')
        rows = data['fingerprints']
        if not isinstance(rows, list):
            raise InputError(f'{p}: "fingerprints" must be a list of rows')
        if not rows:
            raise InputError(f'{p}: the fingerprint history is empty')
        arr = rows_array(rows, str(p))
    if arr.ndim != 2:
        raise InputError(f'{p}: expected shape (T, D), got an array of shape {arr.shape}')
    if arr.shape[0] == 0:
        raise InputError(f'{p}: the fingerprint history is empty')
    if arr.shape[1] == 0:
        raise InputError(f'{p}: fingerprints have zero length')
    bad = ~np.isfinite(arr)
    if bad.any():
        t, d = np.argwhere(bad)[0]
        raise InputError(f'{p}: fingerprint {t} has a non-finite value ({arr[t, d]}) '
                         f'at position {d}')
    return np.ascontiguousarray(arr)
