"""Imported by pytest before any test module: importing ``assistdress`` first pins the
BLAS kernels (see ``assistdress/__init__.py``) before numpy loads, so that simulation
tests give the same numbers on every x86-64 machine."""

import time
from pathlib import Path

import pytest

import assistdress  # noqa: F401


@pytest.fixture
def wait_for_log():
    """``wait(proc, folder, pattern, text, timeout_s=120)``: while ``proc`` runs, wait for a
    file under ``folder`` matching ``pattern`` (a glob, such as ``*/run.log``) that contains
    ``text``; returns the files found (empty if none did in time)."""

    def wait(proc, folder, pattern: str, text: str, timeout_s: float = 120.0) -> list[Path]:
        deadline = time.monotonic() + timeout_s
        logs: list[Path] = []
        while time.monotonic() < deadline and proc.poll() is None:
            logs = list(Path(folder).glob(pattern))
            if logs and text in logs[0].read_text():
                break
            time.sleep(0.2)
        return logs

    return wait


def pytest_collection_modifyitems(config, items):
    """Under pytest-xdist (``-n auto --dist loadgroup``, pyproject.toml) each test module
    runs whole on one worker, so that a module's coarse run (a module-scoped fixture, up to
    4 minutes) is simulated once, not once per worker; and every test marked ``serial``
    (fixed ur_rtde ports) runs on one worker, one after another."""
    for item in items:
        group = "serial" if item.get_closest_marker("serial") else item.nodeid.split("::")[0]
        item.add_marker(pytest.mark.xdist_group(group))
