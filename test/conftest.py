"""Test-wide settings: ROS traffic of this run stays on this host and its own domain."""

import os
import random

# A unique DDS domain per test run so parallel runs (and other ROS users) do not cross-talk.
# Domain ids 0..101 are safe with the default port mapping; 0 is the usual user default.
os.environ.setdefault('ROS_DOMAIN_ID', str(random.SystemRandom().randint(1, 101)))
os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
