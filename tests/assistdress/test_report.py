"""The text reports: the run summary's timeline of limbs and actions."""

from __future__ import annotations

import pytest

from assistdress.report import timeline

METRICS = {
    "limbs": {"left_arm": {}, "right_leg": {}},
    "history": {
        "times": [0.0, 0.5, 1.0, 1.5, 2.0, 2.3],
        "left_arm": [0.0, 0.25, 0.5, 0.75, 1.0, 0.9],
        "left_arm_effector_inside": [False, True, True, True, False, False],
        "left_arm_effector_along": [-0.1, 0.2, 0.4, 0.6, 1.1, 1.2],
        "left_arm_effector_off_axis_m": [0.3, 0.02, 0.01, 0.01, 0.05, 0.06],
        "right_leg": [0.0] * 6,
    },
}
ACTIONS = [
    {
        "index": 0,
        "start_time_s": 0.0,
        "end_time_s": 1.2,
        "status": "done",
        "description": "align(l_hand)",
        "reason": "",
    },
    {
        "index": 1,
        "start_time_s": 1.2,
        "end_time_s": 2.3,
        "status": "failed",
        "description": "stretch(l_hand)",
        "reason": "time limit",
    },
]


def test_the_timeline_samples_every_so_often_and_keeps_the_last_row():
    text = timeline(METRICS, ACTIONS, every_s=1.0)
    rows = [r.split() for r in text.splitlines() if r.strip()[:1].isdigit() and "|" in r]
    assert [r[0] for r in rows] == ["0.00", "1.00", "2.00", "2.30"]
    # left arm at 1.0 s: 50% in, hand in, 0.40 along, 1.0 cm off; the leg has no hand data
    assert rows[1][1:6] == ["50", "in", "0.40", "1.0", "|"]
    assert rows[1][6:] == ["0", "-", "-", "-"]
    header = text.splitlines()[0]
    assert "left_arm" in header and "hand" in header and "foot" in header


def test_the_timeline_lists_the_actions_with_why_they_failed():
    text = timeline(METRICS, ACTIONS, every_s=0.5)
    assert sum("|" in r for r in text.splitlines()) == 1 + 6  # header + every sample
    last = text.splitlines()[-1]
    assert "failed" in last and "stretch(l_hand): time limit" in last
    assert "1.20-" in last


def test_the_timeline_refuses_a_step_that_is_not_positive():
    with pytest.raises(ValueError, match="every_s"):
        timeline(METRICS, ACTIONS, every_s=0)
