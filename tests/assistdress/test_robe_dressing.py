"""The assisted robe on a coarse mesh (sim tier, slow): the shipped action queue, played to
its end at 500 triangles, dresses both arms and keeps the helper clear of the head."""

from __future__ import annotations

import dataclasses

import pytest

from assistdress.metrics import DRESSED_THRESHOLD
from assistdress.runner import run_scenario
from assistdress.scenario import load_scenario

pytestmark = [pytest.mark.sim, pytest.mark.slow]

TRIANGLES = 500


def _coarse():
    sc = load_scenario("robe-assisted")
    return dataclasses.replace(sc, garment=dataclasses.replace(sc.garment, triangles=TRIANGLES))


@pytest.fixture(scope="module")
def dressed(tmp_path_factory):
    return run_scenario(
        _coarse(), video=False, quiet=True, folder=tmp_path_factory.mktemp("robe") / "run"
    )


def test_both_arms_end_in_their_sleeves(dressed):
    m = dressed.metrics
    assert m["status"] == "ok", m["reason"]
    for limb in ("left_arm", "right_arm"):
        arm = m["limbs"][limb]
        assert arm["dressed_fraction"] >= DRESSED_THRESHOLD, (limb, arm)
        assert arm["opening_to_proximal_joint_m"] < 0.15, (limb, arm)  # armhole at the shoulder
        assert arm["dressed"], (limb, arm)
    assert m["all_limbs_dressed"] and m["collar_behind_neck"]
    assert m["final_penetration"]["fraction_over_5mm"] < 0.01


def test_the_helper_stays_clear_of_the_head(dressed):
    assert dressed.metrics["assistant"]["closest_to_head_m"] > 0.05
