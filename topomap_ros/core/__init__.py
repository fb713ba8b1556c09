"""The topomap core: a pure library (numpy + networkx), no ROS imports."""
