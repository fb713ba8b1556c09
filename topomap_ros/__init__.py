"""topomap_ros: topological map induction using neighbourhood information of places."""

__version__ = '0.1.0'
