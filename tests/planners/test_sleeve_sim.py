"""The controller on a real (coarse) cloth: a single sleeve held by the right hand.

Align brings the left hand through the sleeve's opening, which faces away from it, with
cube-map geodesic feedback; Drag pulls the sleeve up the arm. The same start with the
feedback off (moving straight at the opening's centroid) is run and recorded as the
paper's ablation; its outcome is written to ``ablation.json`` in the run folder's parent.
"""

import dataclasses
import json
from pathlib import Path

import pytest

from assistdress.runner import run_scenario
from assistdress.scenario import load_scenario

SCENARIO = Path(__file__).parent / "scenarios" / "sleeve-align.toml"


def _run(tmp_path, feedback: bool):
    sc = load_scenario(SCENARIO)
    actions = tuple(
        dataclasses.replace(
            a, params=tuple((k, feedback if k == "feedback" else v) for k, v in a.params)
        )
        for a in sc.actions
    )
    sc = dataclasses.replace(sc, actions=actions, name=f"sleeve-{'on' if feedback else 'off'}")
    res = run_scenario(sc, out_root=tmp_path, video=False, quiet=True)
    actions_log = json.loads((res.folder / "actions.json").read_text())
    return res, {a["type"]: a for a in actions_log}


@pytest.mark.sim
@pytest.mark.slow
def test_align_then_drag_dresses_the_arm_and_the_ablation_is_recorded(tmp_path):
    res, acts = _run(tmp_path, feedback=True)
    align = acts["align"]
    assert align["status"] == "done", align["reason"]
    assert align["details"]["feedback"] is True
    assert align["steps"], "Align records its per-step feedback"
    assert all(s["geodesic_distance_m"] is not None for s in align["steps"][:5])
    assert acts["drag"]["status"] == "done", acts["drag"]["reason"]
    arm = res.metrics["limbs"]["left_arm"]
    assert arm["dressed_fraction"] >= 0.6
    assert arm["opening_to_proximal_joint_m"] < 0.15  # the opening is up at the shoulder
    assert res.metrics["final_penetration"]["fraction_over_5mm"] < 0.01
    assert res.metrics["control_s"] < res.metrics["cloth_sim_s"]

    off, off_acts = _run(tmp_path, feedback=False)
    assert off_acts["align"]["details"]["feedback"] is False
    assert all(s["geodesic_distance_m"] is None for s in off_acts["align"]["steps"])
    record = {
        "feedback_on": {"align": align["status"], "dressed_fraction": arm["dressed_fraction"]},
        "feedback_off": {
            "align": off_acts["align"]["status"],
            "reason": off_acts["align"]["reason"],
            "dressed_fraction": off.metrics["limbs"]["left_arm"]["dressed_fraction"],
        },
    }
    (tmp_path / "ablation.json").write_text(json.dumps(record, indent=1))
    print(json.dumps(record))
