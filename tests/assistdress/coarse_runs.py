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


def assert_both_legs_dressed_with_the_waistband_at_the_waist(metrics: dict) -> None:
    """A shorts run's end state: each leg dressed with at least 70% of what its tube
    covers worn as cut inside it, and the waistband round the trunk at the waist."""
    for limb in ("left_leg", "right_leg"):
        d = metrics["limbs"][limb]
        assert d["dressed"], (limb, d)
        assert d["cut_covered_fraction"] >= 0.7, (limb, d)
    assert metrics["all_limbs_dressed"]
    assert metrics["waistband"]["around_trunk"] and metrics["waistband"]["at_waist"], metrics[
        "waistband"
    ]
