"""Console-script entry points of the nodes (``ros2 run topomap_ros <node>``).

Importing a node (rclpy, numpy, networkx, OpenCV) takes up to a second, and rclpy's
signal handlers exist only once the node's ``main`` has called ``rclpy.init``. A node
stopped in that time (a launch cancelled at once) would print a KeyboardInterrupt
traceback on SIGINT, or die by SIGTERM with exit code 143. Here both end the start-up
with exit code 0, as a signal does at any later time. ``demo_client`` is a client, not a
node: interrupted, it has no map to report, so it exits 130 then as at any later time.

This module imports nothing heavy, so that its handler is in place early.
"""

from __future__ import annotations

import importlib
from typing import Any

from topomap_ros._signals import deferred_signals, sigterm_interrupts

__all__ = ['mapper', 'place_detector', 'traversal', 'demo_client', 'run_entry']


def run_entry(module: str, function: str = 'main', interrupted: int = 0) -> Any:
    """Import ``module`` and call its ``function``; a signal during the import exits 0.

    SIGINT and SIGTERM that come during the import take effect at its end, so that an
    import is never cut in half.

    Parameters
    ----------
    module : str
        The node's module, e.g. ``'topomap_ros.nodes.mapper'``.
    function : str
        Its console-script function, called without arguments.
    interrupted : int
        The exit code after a signal during the import (what the function returns
        after one later).

    Returns
    -------
    object
        What the function returns (the exit code), or ``interrupted`` after a signal
        during the import.
    """
    try:
        # only around the import: rclpy.init installs its own, ours must not raise
        # inside the node later. The signal waits for the import's end: raised inside
        # rclpy's extension it would come out as an ImportError traceback.
        with sigterm_interrupts(), deferred_signals():
            main = getattr(importlib.import_module(module), function)
    except KeyboardInterrupt:                # SIGINT (Python's handler) or SIGTERM (ours)
        return interrupted
    return main()


def mapper() -> Any:
    """``mapper``: :func:`topomap_ros.nodes.mapper.main`."""
    return run_entry('topomap_ros.nodes.mapper')


def place_detector() -> Any:
    """``place_detector``: :func:`topomap_ros.nodes.place_detector.main`."""
    return run_entry('topomap_ros.nodes.place_detector')


def traversal() -> Any:
    """``traversal``: :func:`topomap_ros.nodes.traversal.main`."""
    return run_entry('topomap_ros.nodes.traversal')


def demo_client() -> Any:
    """``demo_client``: :func:`topomap_ros.demo.client_main`."""
    return run_entry('topomap_ros.demo', 'client_main', interrupted=130)
