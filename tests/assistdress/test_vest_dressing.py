"""The self-dressing vest on a coarse mesh (sim tier, slow): the shipped vest's queue, held
by the back of the collar (`tests/assistdress/scenarios/vest-576.toml`, 576 triangles),
played to its end, must dress both arms. The shipped 2k vest is checked by the `full`
regression suite (`baselines/full/vest.json`); its placement drops a 576-triangle vest.

What "dressed" means for a sleeveless garment is in :func:`assistdress.metrics.
through_fraction`: the share of the arm that has come out through its armhole, with the
armhole ending near the shoulder.
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from assistdress.runner import run_scenario
from assistdress.scenario import load_scenario

pytestmark = [pytest.mark.sim, pytest.mark.slow]

SCENARIO = Path(__file__).parent / "scenarios" / "vest-576.toml"


@pytest.fixture(scope="module")
def vest_run(tmp_path_factory):
    return run_scenario(
        load_scenario(SCENARIO),
        video=False,
        quiet=True,
        folder=tmp_path_factory.mktemp("vest") / "run",
    )


def test_every_action_succeeds_and_nothing_is_left_inside_the_body(vest_run):
    m = vest_run.metrics
    assert m["status"] == "ok", m["reason"]
    assert m["actions_failed"] == 0
    assert m["final_penetration"]["fraction_over_5mm"] < 0.01
    # the paper's queue: an Align of each hand with its armhole, the left, then the right
    actions = json.loads((vest_run.folder / "actions.json").read_text())
    aligns = [a for a in actions if a["type"] == "align"]
    assert ["effector=l_hand" in a["description"] for a in aligns] == [True, False]
    assert "effector=r_hand" in aligns[1]["description"] and aligns[1]["status"] == "done"


def test_both_arms_end_through_their_armholes_with_the_vest_on_the_back(vest_run):
    m = vest_run.metrics
    for limb in ("left_arm", "right_arm"):
        d = m["limbs"][limb]
        assert d["measure"] == "through the armhole"
        assert d["dressed"], (limb, d)
        assert d["opening_to_proximal_joint_m"] < 0.2, (limb, d)
    assert m["all_limbs_dressed"] and m["collar_behind_neck"]


def test_the_left_arm_goes_in_only_after_its_align(vest_run):
    # The left arm is not through its armhole when the vest is first held (the reach back
    # and the Align put it there), so the dressed state is the controller's doing.
    m = vest_run.metrics
    hist, times = m["history"]["left_arm"], m["history"]["times"]
    actions = json.loads((vest_run.folder / "actions.json").read_text())
    align = next(a for a in actions if a["type"] == "align")
    before = [f for f, t in zip(hist, times, strict=True) if t <= align["start_time_s"]]
    assert max(before) < 0.1 and m["limbs"]["left_arm"]["max_dressed_fraction"] > 0.9
