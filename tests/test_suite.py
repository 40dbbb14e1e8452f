"""How the suite runs: make test runs the browser tests alone, after the rest on both cores, so every test
that drives chromium must say so."""

from __future__ import annotations

import helpers
import pytest


def test_a_test_not_marked_browser_may_not_launch_chromium():
    assert helpers.RUNNING_BROWSER_TEST is False
    with pytest.raises(AssertionError, match="must be marked browser"):
        helpers.launch_chromium(None, [])


@pytest.mark.browser
def test_a_browser_test_is_known_as_one():
    assert helpers.RUNNING_BROWSER_TEST is True
