"""Shared plumbing of the experiment runners: parallel map with progress, CSV output.

Parallelism goes through joblib so the same command runs on the local cores
(``loky``, ``threading``, ``sequential``) or on a cluster through joblib's
``dask`` or ``ray`` backends (optional extras; not installed by default).
"""

from __future__ import annotations

import argparse
import contextlib
import csv
import importlib
import logging
import os
import sys
import time
from collections.abc import Callable, Iterable, Iterator, Sequence
from pathlib import Path
from typing import Any

import joblib
from tqdm import tqdm

from topomap_ros._cli_util import int_arg, not_stdout, plural, seed_arg, writable_dir
from topomap_ros.core.errors import InputError
from topomap_ros.core.mapio import replace_target, write_replacing

__all__ = ['BACKENDS', 'add_common_arguments', 'prepare', 'check_backend', 'run_parallel',
           'write_csv', 'save_png']

_log = logging.getLogger(__name__)

BACKENDS = ('loky', 'threading', 'sequential', 'dask', 'ray')
#: Seconds between progress lines when stderr is not a terminal (a log file).
LOG_INTERVAL = 30.0

#: backend -> (module it imports, what to install for it)
_EXTRAS = {'dask': ('dask.distributed', 'dask[distributed]'), 'ray': ('ray.util.joblib', 'ray')}


def _out_dir_arg(text: str) -> str:
    # '' is the current folder to Path(): an unset shell variable (--out-dir "$OUT")
    # would write the outputs there
    if not text:
        raise argparse.ArgumentTypeError("expected a folder name, got '' (. is the "
                                         "current folder)")
    return _not_stdout(text)


_not_stdout = not_stdout('a folder', "a folder (./- for one named '-')")


def add_common_arguments(parser: argparse.ArgumentParser) -> None:
    """Flags every experiment takes: output folder, parallelism, seed, progress."""
    parser.add_argument('--out-dir', type=_out_dir_arg, default='out',
                        help='folder for the CSV and PNG (created)')
    # joblib: n_jobs >= 1 workers, or negative (-1 all cores, -2 all but one); 0 is an error
    parser.add_argument('--jobs', type=int_arg(lambda v: v != 0, 'an integer other than 0'),
                        default=-1, help='parallel workers (-1: all cores, -2: all but one; '
                                         'dask, ray: the cluster\'s); never more than tasks')
    parser.add_argument('--backend', choices=BACKENDS, default='loky',
                        help='joblib backend; dask and ray need their extras and a cluster')
    parser.add_argument('--seed', type=seed_arg,
                        default=0, help='master seed of the experiment')
    parser.add_argument('--no-progress', action='store_true', help='hide the progress bar')


def check_backend(name: str) -> None:
    """Raise :class:`InputError` if backend ``name`` is unknown or its extra is missing."""
    if name not in BACKENDS:
        raise InputError(f'unknown backend {name!r}; choose one of {", ".join(BACKENDS)}')
    if name in _EXTRAS:
        module, extra = _EXTRAS[name]
        try:
            importlib.import_module(module)
        except ImportError as exc:
            raise InputError(f'--backend {name} needs {module}, which cannot be imported '
                             f'({exc}); install it with: pip install "{extra}"') from None


def prepare(args: argparse.Namespace, outputs: Sequence[str] = ()) -> Path:
    """Checks of the common flags before any work; returns the (created) output folder.

    ``outputs`` names the files the experiment will write in it: each must be
    replaceable (not a folder, FIFO or device), so a long run is not lost at its end.

    Raises
    ------
    InputError
        The backend's extra is missing, ``--out-dir`` cannot be created or written, or
        one of ``outputs`` there cannot be replaced.
    """
    check_backend(args.backend)
    try:
        out = writable_dir(args.out_dir)
    except OSError as exc:
        raise InputError(f'--out-dir {args.out_dir}: cannot write there '
                         f'({exc.strerror or exc})') from None
    for name in outputs:
        try:
            replace_target(out / name, name=str(out / name))
        except OSError as exc:
            raise InputError(f'{out / name}: cannot write ({exc.strerror or exc})') from None
    return out


def print_written(out: Path, outputs: Sequence[str]) -> None:
    """Say where the experiment wrote its files (the ``outputs`` of :func:`prepare`)."""
    print('wrote ' + ', '.join(str(out / name) for name in outputs))  # noqa: T201


@contextlib.contextmanager
def _backend(name: str, n_jobs: int) -> Iterator[None]:
    if name == 'dask':
        # Needs dask.distributed; DASK_SCHEDULER_ADDRESS points at a running scheduler.
        from dask.distributed import Client  # noqa: PLC0415  (optional extra)
        address = os.environ.get('DASK_SCHEDULER_ADDRESS')
        with Client(address) if address else Client(), joblib.parallel_config(backend='dask'):
            yield
    elif name == 'ray':
        import ray  # noqa: PLC0415  (optional extra)
        from ray.util.joblib import register_ray  # noqa: PLC0415
        if not ray.is_initialized():
            # as joblib's ray backend does for n_jobs=-1 (RAY_ADDRESS names a cluster);
            # needed now so that the cluster's size caps the workers (run_parallel)
            ray.init()
        register_ray()
        with joblib.parallel_config(backend='ray'):
            yield
    else:
        with joblib.parallel_config(backend=name, n_jobs=n_jobs):
            yield


def run_parallel(func: Callable[..., Any], tasks: Sequence[Any] | Iterable[Any], *,
                 n_jobs: int = -1, backend: str = 'loky', desc: str | None = None,
                 progress: bool = True, total: int | None = None) -> list[Any]:
    """Apply ``func`` to every task (a tuple of arguments or one argument), in order.

    Results come back in task order whatever the backend; a tqdm bar counts
    finished tasks. ``n_jobs`` as joblib's (negative: counted from the cores); dask and
    ray use every worker of the cluster. Either way there are never more workers than
    tasks: each loky worker is a process to start (``--jobs 1000`` for 3 tasks took
    minutes), each ray worker an actor.
    """
    check_backend(backend)
    tasks = list(tasks)
    calls = (joblib.delayed(func)(*t) if isinstance(t, tuple) else joblib.delayed(func)(t)
             for t in tasks)
    with _backend(backend, n_jobs):
        # the active backend resolves -1 (local cores, or the cluster's workers)
        wanted = joblib.effective_n_jobs(-1 if backend in ('dask', 'ray') else n_jobs)
        workers = max(1, min(wanted, len(tasks)))
        out = joblib.Parallel(return_as='generator', n_jobs=workers)(calls)
        _log.info('%s: %s on %s', desc or func.__name__, plural(len(tasks), 'task'),
                  plural(workers, f'{backend} worker'))
        start = time.monotonic()
        # a log file (stderr not a terminal) gets a line at the start, then one as a task
        # finishes LOG_INTERVAL seconds or more after the last, and the final count, not
        # ten carriage-return updates a second
        if _stderr_is_tty():
            # cleared when done: the summary line that follows says what it counted
            bar = tqdm(out, total=total or len(tasks), desc=desc, disable=not progress,
                       leave=False)
        else:
            # miniters=1: tqdm's dynamic miniters let its monitor thread redraw a stale
            # count between the lines ("60/140 [00:50" when 100 were done)
            bar = _LogLines(out, total=total or len(tasks), desc=desc, disable=not progress,
                            leave=False, mininterval=LOG_INTERVAL, miniters=1)
        results = list(bar)
        _log.info('%s: %s done in %.1f s', desc or func.__name__, plural(len(tasks), 'task'),
                  time.monotonic() - start)
        return results


class _LogLines(tqdm):
    """A tqdm bar for a log file: every update is a line of its own, the last one the final
    count, each ended by a newline (tqdm redraws one line with carriage returns; its docs
    suggest overloading ``display`` for another front end)."""

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        self._logged: int | None = None     # the count of the last line written
        super().__init__(*args, **kwargs)

    def display(self, msg: str | None = None, pos: int | None = None) -> bool:
        # msg '' is close() clearing the bar (leave=False): a log shows the final count;
        # a count written already (by the last task's update) is not written again
        if not msg and self._logged == self.n:
            return False
        self.fp.write(f'{self}\n' if not msg else f'{msg}\n')
        self.fp.flush()
        self._logged = self.n
        return False            # nothing to clear: close() writes no carriage return


def _stderr_is_tty() -> bool:
    try:
        return sys.stderr.isatty()
    except (AttributeError, ValueError):    # replaced by an object without it, or closed
        return False


def write_csv(path: str | os.PathLike[str], rows: Sequence[dict[str, Any]]) -> Path:
    """Write dict rows as CSV with the union of their keys as header, in first-seen order.

    The file is replaced only when complete (:func:`~topomap_ros.core.mapio.replacing`);
    a failed write is an :class:`InputError` and leaves an earlier file as it was.
    """
    fields: list[str] = []
    for row in rows:
        fields.extend(k for k in row if k not in fields)

    def write(tmp: Path) -> None:
        with tmp.open('w', newline='') as fh:
            writer = csv.DictWriter(fh, fieldnames=fields)
            writer.writeheader()
            writer.writerows(rows)
    return write_replacing(path, write)


def save_png(fig: Any, path: str | os.PathLike[str], dpi: int = 120) -> Path:
    """``fig.savefig`` as PNG, replacing ``path`` only when complete (as :func:`write_csv`),
    then close ``fig`` (pyplot holds every figure it made until it is closed)."""
    import matplotlib.pyplot as plt  # noqa: PLC0415
    saved = write_replacing(path, lambda tmp: fig.savefig(tmp, dpi=dpi, format='png'))
    plt.close(fig)
    return saved
