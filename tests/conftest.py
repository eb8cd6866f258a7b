"""Shared test set-up. Every ROS process a test starts keeps DDS on loopback, in its own domain."""

from __future__ import annotations

import os
import random

import pytest

os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
os.environ.setdefault("ROS_DOMAIN_ID", str(random.Random(os.getpid()).randint(1, 100)))


@pytest.fixture(scope="session")
def config():
    """The plant config of config/biobiped1.yaml."""
    from biobiped_model.config import load_plant_config

    return load_plant_config()


@pytest.fixture(scope="session")
def plant_factory():
    """Builds a fresh plant for a config (tests change plants, so none is shared)."""
    from biobiped_sim.plant import Plant

    def make(config):
        return Plant(config)

    return make


@pytest.fixture
def ros():
    """A private rclpy context and executor for in-process node tests (see rosutil.py)."""
    from rosutil import RosHarness

    harness = RosHarness()
    yield harness
    harness.close()
