"""Shared set-up of the node benches: a DDS domain of their own and a client node."""

from __future__ import annotations

import os
import random
from typing import Any


def isolate_domain() -> None:
    """Localhost discovery on a random domain, unless the caller chose one.

    Call before rclpy is imported and before the nodes under test are started.
    """
    os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    os.environ.setdefault('ROS_DOMAIN_ID', str(random.SystemRandom().randint(1, 101)))


def client_node(name: str) -> tuple[Any, Any]:
    """A node on a single-threaded executor in a context of its own: ``(node, executor)``."""
    import rclpy
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node

    ctx = Context()
    rclpy.init(context=ctx)
    node = Node(name, context=ctx)
    ex = SingleThreadedExecutor(context=ctx)
    ex.add_node(node)
    return node, ex


def shutdown(node: Any, ex: Any) -> None:
    """Undo :func:`client_node`."""
    import rclpy

    ctx = node.context
    ex.shutdown()
    node.destroy_node()
    rclpy.try_shutdown(context=ctx)
