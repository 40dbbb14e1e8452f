"""Shared fixtures."""

from __future__ import annotations

import pytest

from armcli.kinematics import ArmSpec, default_arm


@pytest.fixture
def arm() -> ArmSpec:
    return default_arm()
