"""A helper's hands between its own actions: keep hold on the person, withdraw after letting go."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

from assistdress.scenario import ActionSpec
from humans import Human
from planners.context import Actor, DressingContext, Effector
from planners.drag import Drag, path_nodes
from planners.follow import (
    WITHDRAW_DROP_M,
    WITHDRAW_LIFT_M,
    WITHDRAW_SPEED_MPS,
    HoldOn,
    Withdraw,
    step_followers,
    withdraw_path,
)
from planners.release import Release

DT = 1.0 / 60.0


@pytest.fixture(scope="module")
def human():
    return Human()


def _actor(human: Human, name: str, q: np.ndarray) -> Actor:
    effectors = {}
    for e_name in ("l_hand", "r_hand"):
        e = human.end_effector(e_name)
        effectors[e_name] = Effector(e_name, e.link, e.center, e.tip, e.parent_joint_link)
    return Actor(
        name, human.tree, None, np.eye(4), q.copy(), None, 0.0, effectors,
        human.collision_pairs, human,
    )  # fmt: skip


def _scene(human: Human):
    """The person, and a helper standing 0.7 m behind them, facing their back."""
    person = _actor(human, "human", human.pose({"l_shoulder_abduction": 0.5}, human.standing()))
    helper = _actor(human, "assistant", human.standing(-0.7, 0.0, 0.0))
    cloth = SimpleNamespace(release=lambda grip: None)
    ctx = DressingContext(
        SimpleNamespace(cloth=cloth),
        None,
        {"human": person, "assistant": helper},
        DT,
        np.random.default_rng(0),
    )
    return ctx, person, helper


def _steps(ctx: DressingContext, n: int, person_moves=None) -> list[np.ndarray]:
    """``n`` control steps as the runner takes them (no action moves the helper); the
    helper's pose after each."""
    poses = []
    for k in range(n):
        for a in ctx.actors.values():
            a.target = None
        if person_moves is not None:
            ctx.actors["human"].command(person_moves(k))
        step_followers(ctx)
        for a in ctx.actors.values():
            if a.target is not None:
                a.q = a.target
        ctx.time += DT
        poses.append(ctx.actors["assistant"].q.copy())
    return poses


def _hold_on(ctx, body="l_upperarm") -> dict:
    log: dict = {}
    ctx.followers[("assistant", "l_hand")] = HoldOn("assistant", "l_hand", log, body, 0.02)
    return log


def test_a_held_hand_keeps_to_the_shoulder_as_the_person_moves(human):
    ctx, person, helper = _scene(human)
    log = _hold_on(ctx)
    _steps(ctx, 90)  # the hand moves onto the hold from where it stood
    node = path_nodes(person, ["l_upperarm"], 0.02)[-1]
    assert np.linalg.norm(helper.effector_position("l_hand") - node) < 0.01
    # The person turns and shrugs: the hold goes with the shoulder.
    q0 = person.q.copy()
    moved = human.pose({"spine_twist": 0.3, "l_clavicle_elevation": 0.2}, q0)
    right0 = helper.effector_position("r_hand")
    _steps(ctx, 60, person_moves=lambda k: q0 + (moved - q0) * min(1.0, (k + 1) / 40))
    node_now = path_nodes(person, ["l_upperarm"], 0.02)[-1]
    assert np.linalg.norm(node_now - node) > 0.05  # the shoulder did move
    assert np.linalg.norm(helper.effector_position("l_hand") - node_now) < 0.01
    # Only that arm moved: the other hand (and the spine) stayed where they were.
    assert np.linalg.norm(helper.effector_position("r_hand") - right0) < 1e-9
    assert log["held_on_s"] == pytest.approx(150 * DT, abs=1e-3)
    assert ("assistant", "l_hand") in ctx.followers  # until released


def test_a_step_the_running_action_moves_the_helper_is_left_to_the_action(human):
    ctx, person, helper = _scene(human)
    _hold_on(ctx)
    held = helper.q + 0.01
    helper.command(held)
    person.target = None
    step_followers(ctx)
    np.testing.assert_array_equal(helper.target, helper.tree.clamp(held))


def test_a_withdrawing_hand_lifts_off_then_draws_back_unhurried(human):
    ctx, person, helper = _scene(human)
    _hold_on(ctx)
    _steps(ctx, 90)  # the hand on the person's shoulder, where it lets go
    del ctx.followers[("assistant", "l_hand")]
    hand0 = helper.effector_position("l_hand")
    path = withdraw_path(helper, person, hand0, 0.2)
    np.testing.assert_allclose(path[0], hand0 + [0.0, 0.0, WITHDRAW_LIFT_M])
    # back = from the person toward the helper (-x here), and a little down
    np.testing.assert_allclose(path[1], hand0 + [-0.2, 0.0, -WITHDRAW_DROP_M], atol=1e-9)
    log: dict = {}
    ctx.followers[("assistant", "l_hand")] = Withdraw("assistant", "l_hand", log, list(path))
    poses = _steps(ctx, 120)
    hands = np.array([helper.effector_position("l_hand", q) for q in [poses[0], *poses]])
    speed = np.linalg.norm(np.diff(hands, axis=0), axis=1) / DT
    assert speed.max() <= WITHDRAW_SPEED_MPS * 1.05
    assert hands[:, 2].max() > hand0[2] + 0.8 * WITHDRAW_LIFT_M  # it went up first
    assert np.linalg.norm(hands[-1] - path[-1]) < 0.015
    assert ("assistant", "l_hand") not in ctx.followers  # done: it stands still again
    assert log["withdrawal"]["l_hand"]["short_of_goal_m"] < 0.015


def test_release_ends_the_hold_and_starts_the_withdrawal(human):
    ctx, person, helper = _scene(human)
    _hold_on(ctx)
    ctx.grips[("assistant", "l_hand")] = SimpleNamespace(vertices=[1, 2], yields=False)
    spec = ActionSpec(
        "release", (("actor", "assistant"), ("effector", "l_hand"), ("retreat_m", 0.2)), 0
    )
    release = Release(spec)
    assert release.update(ctx) and release.record.status == "done"
    follower = ctx.followers[("assistant", "l_hand")]
    assert isinstance(follower, Withdraw) and follower.log is release.record.details
    # Without retreat_m the hand just stops following.
    ctx.grips[("assistant", "l_hand")] = SimpleNamespace(vertices=[1], yields=False)
    Release(ActionSpec("release", (("actor", "assistant"), ("effector", "l_hand")), 0)).update(ctx)
    assert not ctx.followers


def test_a_following_drag_hands_its_hold_on_once_done(human):
    ctx, person, helper = _scene(human)
    spec = ActionSpec(
        "drag",
        (
            ("actor", "assistant"),
            ("effector", "l_hand"),
            ("along", ("l_forearm", "l_upperarm")),
            ("offset_m", 0.02),
            ("duration_s", 1.0),
            ("follow", True),
        ),
        0,
    )
    drag = Drag(spec)
    drag.start(ctx)
    assert not ctx.followers  # not while it drags
    done = False
    while not done:
        helper.target = None
        done = drag.update(ctx)
        helper.q = helper.target
        ctx.time += DT
    follower = ctx.followers[("assistant", "l_hand")]
    assert isinstance(follower, HoldOn) and follower.body == "l_upperarm"
    assert follower.log is drag.record.details
