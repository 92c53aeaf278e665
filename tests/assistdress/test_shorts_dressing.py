"""The standing shorts (sim tier, slow): the shipped `shorts-standing` scenario on a
coarse mesh (asked for 300 triangles, 284; about 1.5 min here), played to its end, must put
both legs through their leg tubes and the waistband at the waist, each foot aligned first
with the waistband and then with its leg opening. The `full` regression suite runs the
shipped resolution (592) against `baselines/full/shorts-standing.json`.

What "dressed" means for a leg is in :func:`assistdress.metrics.limb_dressed`: the stretch
of leg the tube covers when worn as cut is inside the tube, with the leg opening no higher
than where it sits worn.
"""

from __future__ import annotations

import json

import pytest
from coarse_runs import (
    assert_both_legs_dressed_with_the_waistband_at_the_waist,
    run_shipped_coarse,
)

pytestmark = [pytest.mark.sim, pytest.mark.slow]

# The shipped queue dresses 284 triangles too (96% / 92% of each tube's worn stretch).
TRIANGLES = 300


@pytest.fixture(scope="module")
def shorts_run(tmp_path_factory):
    folder = tmp_path_factory.mktemp("shorts") / "run"
    return run_shipped_coarse("shorts-standing", TRIANGLES, folder)


def test_every_action_succeeds_and_little_cloth_is_left_inside_the_body(shorts_run):
    m = shorts_run.metrics
    assert m["status"] == "ok", m["reason"]
    assert m["actions_failed"] == 0
    assert m["final_penetration"]["fraction_over_5mm"] < 0.02


def test_both_legs_end_in_their_tubes_with_the_waistband_at_the_waist(shorts_run):
    assert_both_legs_dressed_with_the_waistband_at_the_waist(shorts_run.metrics)


def test_no_leg_is_in_before_its_foot_is_raised_over_the_waistband(shorts_run):
    # Held in front of the person, the shorts surround neither leg until the knee-up and
    # the step down through the shorts put each leg in, so the result is the queue's.
    m = shorts_run.metrics
    hist, times = m["history"], m["history"]["times"]
    actions = json.loads((shorts_run.folder / "actions.json").read_text())
    for limb, foot in (("left_leg", "l_foot"), ("right_leg", "r_foot")):
        start = _aligns(actions, foot)[0]["start_time_s"]  # with the waistband
        before = [f for f, t in zip(hist[limb], times, strict=True) if t <= start]
        assert max(before) < 0.1, (limb, max(before))


def test_each_foot_aligns_with_the_waistband_then_comes_out_of_its_leg_opening(shorts_run):
    # The paper's queue: each foot first with the waistband, then with its leg opening,
    # the second crossing counted only with the foot going out of the leg.
    actions = json.loads((shorts_run.folder / "actions.json").read_text())
    for side, foot in (("left", "l_foot"), ("right", "r_foot")):
        waist, opening = _aligns(actions, foot)
        assert "feature=waistband" in waist["description"]
        assert f"feature={side}_leg_opening" in opening["description"]
        assert "outward=True" in opening["description"]
        assert waist["status"] == opening["status"] == "done", (waist, opening)
        assert opening["details"]["control_steps"] > 1  # the feedback steered it out


def _aligns(actions, foot):
    return [a for a in actions if a["type"] == "align" and f"effector={foot}" in a["description"]]
