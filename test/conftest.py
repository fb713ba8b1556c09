"""Test-wide settings: ROS traffic of this run stays on this host and its own domain."""

import os
import random

# A unique DDS domain per test run so parallel runs (and other ROS users) do not cross-talk.
# Domain ids 0..101 are safe with the default port mapping; 0 is the usual user default.
_BASE_DOMAIN = int(os.environ.setdefault('ROS_DOMAIN_ID',
                                         str(random.SystemRandom().randint(1, 101))))
# pytest-xdist workers inherit the run's domain; each takes the next one so that the tests
# running side by side cannot hear each other's nodes.
_WORKER = os.environ.get('PYTEST_XDIST_WORKER', '')
if _WORKER.startswith('gw'):
    os.environ['ROS_DOMAIN_ID'] = str(1 + (_BASE_DOMAIN - 1 + int(_WORKER[2:])) % 101)
os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
