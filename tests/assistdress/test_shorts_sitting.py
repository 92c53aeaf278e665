"""The seated shorts (sim tier, slow): the shipped `shorts-sitting` scenario on a coarse mesh
(asked for 300 triangles, 284; about 1.5 min here), played to its end, must put both legs
through their leg tubes and the waistband round the trunk at the waist, each foot having
gone in through the waistband (its Align) and down its tube before the person stands up.
The `full` regression suite runs the shipped resolution (592) against
`baselines/full/shorts-sitting.json`.

The leg-opening Aligns may time out (at 592 triangles both do, at 284 the left one): the
straightening of the knees that follows swings the feet out of the leg openings.
"""

from __future__ import annotations

import json

import pytest
from coarse_runs import (
    assert_both_legs_dressed_with_the_waistband_at_the_waist,
    run_shipped_coarse,
)

pytestmark = [pytest.mark.sim, pytest.mark.slow]

TRIANGLES = 300


@pytest.fixture(scope="module")
def seated_run(tmp_path_factory):
    folder = tmp_path_factory.mktemp("seated") / "run"
    return run_shipped_coarse("shorts-sitting", TRIANGLES, folder)


def _actions(run):
    return json.loads((run.folder / "actions.json").read_text())


def test_the_run_ends_with_little_cloth_inside_the_body(seated_run):
    m = seated_run.metrics
    assert m["status"] == "ok", m["reason"]
    assert m["final_penetration"]["fraction_over_5mm"] < 0.03


def test_both_legs_end_in_their_tubes_with_the_waistband_round_the_waist(seated_run):
    assert_both_legs_dressed_with_the_waistband_at_the_waist(seated_run.metrics)


def test_each_foot_goes_in_through_the_waistband_and_out_of_its_leg_opening(seated_run):
    """The legs are the queue's doing: no leg is in its tube before its foot's waistband
    Align, that Align succeeds, the foot is inside its tube while seated, and it ends out of
    the leg opening (beyond it, the leg dressed)."""
    m = seated_run.metrics
    hist, times = m["history"], m["history"]["times"]
    actions = _actions(seated_run)
    stand_up = [a for a in actions if a["type"] == "track"][-1]["start_time_s"]
    for limb, foot in (("left_leg", "l_foot"), ("right_leg", "r_foot")):
        waist = next(
            a
            for a in actions
            if a["type"] == "align"
            and f"effector={foot}" in a["description"]
            and "feature=waistband" in a["description"]
        )
        assert waist["status"] == "done", waist
        before = [f for f, t in zip(hist[limb], times, strict=True) if t <= waist["start_time_s"]]
        assert max(before) < 0.1, (limb, max(before))
        inside = hist[f"{limb}_effector_inside"]
        seated = [
            x for x, t in zip(inside, times, strict=True) if waist["end_time_s"] < t < stand_up
        ]
        assert any(seated), limb  # down its tube while seated
        assert not inside[-1], limb  # and out of it at the end
