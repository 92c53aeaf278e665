"""The assisted robe on a coarse mesh (sim tier, slow): the shipped action queue, played to
its end at 500 triangles.

The queue and its settings (the armhole generator, terry friction, slip grips) are tuned
for the shipped 2k robe, which they dress (both arms in: the `full` regression suite's
baseline, `baselines/full/robe-assisted.json`). On a 500-triangle robe the left hand
does not get into its sleeve through the armhole within the Align's 4 s (its crossings
of the armhole's plane are beside the sleeve, which `inside` refuses; before session 36
the Align counted one and the run went on as if it had), and the right arm ends dressed.
So this test checks what the coarse run must reach: every other action succeeds, each
hand gets into its sleeve during the run, the right arm ends dressed, the collar ends
behind the neck, no cloth is left inside the body and the helper stays clear of the head.
"""

from __future__ import annotations

import json

import numpy as np
import pytest
from coarse_runs import run_shipped_coarse

pytestmark = [pytest.mark.sim, pytest.mark.slow]

TRIANGLES = 500


@pytest.fixture(scope="module")
def coarse_run(tmp_path_factory):
    folder = tmp_path_factory.mktemp("robe") / "run"
    return run_shipped_coarse("robe-assisted", TRIANGLES, folder)


def test_every_action_but_the_left_align_succeeds_and_the_right_arm_ends_dressed(coarse_run):
    m = coarse_run.metrics
    assert m["status"] == "ok", m["reason"]
    assert m["actions"] == 14 and m["actions_failed"] == 1
    records = json.loads((coarse_run.folder / "actions.json").read_text())
    failed = [r for r in records if r["status"] != "done"]
    assert [(r["index"], r["type"]) for r in failed] == [(3, "align")]
    assert "time limit" in failed[0]["reason"]
    assert failed[0]["details"]["crossings_outside"] > 0  # it refused crossings beside the sleeve
    assert m["limbs"]["right_arm"]["dressed"], m["limbs"]["right_arm"]


def test_each_hand_gets_into_its_sleeve_and_the_collar_ends_behind_the_neck(coarse_run):
    m = coarse_run.metrics
    for limb in ("left_arm", "right_arm"):
        assert m["limbs"][limb]["max_dressed_fraction"] >= 0.4, (limb, m["limbs"][limb])
        # ... with the hand itself inside the sleeve at some point, not only the wrist
        inside = m["history"][f"{limb}_effector_inside"]
        assert len(inside) == len(m["history"]["times"]) and any(inside), limb
        assert m["limbs"][limb]["effector_inside_share"] == pytest.approx(
            sum(inside) / len(inside), abs=1e-3
        )
        # where the hand is in its sleeve it lies between the armhole and the cuff, near the
        # sleeve's axis (the sleeve is about 0.1 m across the arm)
        along = np.array(m["history"][f"{limb}_effector_along"])
        off = np.array(m["history"][f"{limb}_effector_off_axis_m"])
        assert len(along) == len(off) == len(inside)
        assert np.all((along[inside] > -0.25) & (along[inside] < 1.25)), along[inside]
        assert np.all(off[inside] < 0.2), off[inside]
    assert m["collar_behind_neck"]
    assert m["final_penetration"]["fraction_over_5mm"] < 0.01


def test_the_helper_stays_clear_of_the_head(coarse_run):
    a = coarse_run.metrics["assistant"]
    assert a["closest_to_head_m"] > 0.04
    # Its whole collision surface, not only the grip point: the hands keep hold on the
    # shoulder as the person moves and draw back once they let go (planners.follow); held
    # still where they let go, they were 11.3 cm inside the neck at this resolution.
    assert a["head_clearance_m"] > 0.02
