"""Fixtures for the hw tests, and a guard so that no test can hang the suite."""

from __future__ import annotations

import faulthandler
import sys

import pytest

from robots import get_robot

TEST_TIME_LIMIT_S = 60.0


@pytest.fixture(autouse=True)
def hang_guard():
    """End the run with a traceback if one test takes over a minute (no pytest-timeout here).

    ``faulthandler`` fires from a C thread, so it works even while ur_rtde holds the GIL.
    """
    faulthandler.dump_traceback_later(TEST_TIME_LIMIT_S, exit=True, file=sys.__stderr__)
    try:
        yield
    finally:
        faulthandler.cancel_dump_traceback_later()


@pytest.fixture
def omx():
    return get_robot("open-manipulator-x")


@pytest.fixture
def ur5e():
    return get_robot("ur5e")
