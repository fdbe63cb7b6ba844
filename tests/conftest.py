"""Fixtures for the workspace-level tests: an isolated ROS domain per test."""

import itertools
import os

import pytest

from helpers.procs import Launcher

_domains = itertools.count()


def _domain_id():
    """Pick a ROS_DOMAIN_ID for this test alone; parallel runs are told apart by pid."""
    worker = os.getpid() % 50
    return 1 + (worker * 4 + next(_domains)) % 200


@pytest.fixture
def domain_id():
    return _domain_id()


@pytest.fixture
def launcher(domain_id, tmp_path):
    launch = Launcher(domain_id, tmp_path)
    yield launch
    launch.close()


@pytest.fixture
def probe(domain_id):
    from helpers.ros_probe import RosProbe

    node = RosProbe(domain_id)
    yield node
    node.close()
