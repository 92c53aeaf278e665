"""Helpers shared by the sim-tier dressing tests."""

from __future__ import annotations

import dataclasses
from pathlib import Path

from assistdress.runner import RunResult, run_scenario
from assistdress.scenario import load_scenario


def run_shipped_coarse(name: str, triangles: int, folder: Path) -> RunResult:
    """The shipped scenario ``name`` played to its end on a garment of ``triangles``
    (no video, quiet), its run folder at ``folder``."""
    sc = load_scenario(name)  # the shipped file, by name
    sc = dataclasses.replace(sc, garment=dataclasses.replace(sc.garment, triangles=triangles))
    return run_scenario(sc, video=False, quiet=True, folder=folder)
