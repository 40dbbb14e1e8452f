"""Shared fixtures."""

from __future__ import annotations

import helpers
import pytest

from armcli.kinematics import ArmSpec, default_arm


@pytest.fixture
def arm() -> ArmSpec:
    return default_arm()


def pytest_runtest_setup(item) -> None:
    helpers.RUNNING_BROWSER_TEST = item.get_closest_marker("browser") is not None


def pytest_collection_modifyitems(items) -> None:
    # The tests marked slow first, in their own order and then the rest in theirs: make test spreads the suite
    # over both cores, and a long test that starts last leaves one core idle while it runs.
    items.sort(key=lambda item: item.get_closest_marker("slow") is None)
