"""An Align of both hands at once on a real (coarse) robe: the UR5e valet's queue with its
two Aligns (left, then right) made one, at 396 triangles, run until just after it.

Both hands are steered together, each by its own cube-map feedback, and each goes through
its own armhole; the action ends when both have.
"""

from __future__ import annotations

import json
import re

import pytest

from assistdress.runner import run_scenario
from assistdress.scenario import SHIPPED, load_scenario

pytestmark = pytest.mark.sim

ONE_AFTER_THE_OTHER = """[[actions]]
type = "align"
effector = "l_hand"
feature = "left_armhole"
side = "torso"
time_limit_s = 4.0

[[actions]]
type = "align"
effector = "r_hand"
feature = "right_armhole"
side = "torso"
time_limit_s = 4.0
"""

TOGETHER = """[[actions]]
type = "align"
effector = ["l_hand", "r_hand"]
feature = ["left_armhole", "right_armhole"]
side = "torso"
time_limit_s = 4.0
"""


@pytest.fixture(scope="module")
def both_run(tmp_path_factory):
    text = (SHIPPED / "robe-robot-ur5e.toml").read_text()
    assert ONE_AFTER_THE_OTHER in text, "the valet's two Aligns changed: update this test"
    text, n = re.subn(r"^triangles = \d+", "triangles = 350", text, count=1, flags=re.M)
    assert n == 1, "the valet's [garment] triangles line changed: update this test"
    text = text.replace(ONE_AFTER_THE_OTHER, TOGETHER)
    folder = tmp_path_factory.mktemp("both-hands")
    path = folder / "valet-both-hands.toml"
    path.write_text(text)
    res = run_scenario(
        load_scenario(path), video=False, quiet=True, folder=folder / "run", max_sim_s=2.2
    )
    actions = json.loads((res.folder / "actions.json").read_text())
    return res, next(a for a in actions if a["type"] == "align")


def test_both_hands_go_through_their_armholes_in_one_align(both_run):
    res, align = both_run
    assert res.metrics["triangles"] == 396
    assert align["status"] == "done", align["reason"]
    through = align["details"]["through_at_s"]
    assert set(through) == {"l_hand", "r_hand"}
    for hand, t in through.items():
        assert t is not None, hand
        assert align["start_time_s"] < t <= align["end_time_s"], (hand, t)
    assert align["end_time_s"] == max(through.values())  # done once the last one is through


def test_each_hand_is_steered_by_its_own_feedback_at_the_same_steps(both_run):
    _, align = both_run
    steps = align["steps"]
    by_hand = {h: [s for s in steps if s["effector"] == h] for h in ("l_hand", "r_hand")}
    first = min(len(v) for v in by_hand.values())
    assert first >= 3
    # Until the first hand is through, every control step moved both.
    assert [s["t"] for s in by_hand["l_hand"][:first]] == [
        s["t"] for s in by_hand["r_hand"][:first]
    ]
    for hand, hs in by_hand.items():
        assert all(s["geodesic_distance_m"] is not None for s in hs[:3]), hand
        # each toward its own armhole: the left one at +y, the right one at -y
        side = 1.0 if hand == "l_hand" else -1.0
        assert side * hs[0]["target"][1] > 0.1, (hand, hs[0]["target"])
