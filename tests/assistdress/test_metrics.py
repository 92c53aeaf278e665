"""The dressing metrics on hand-made geometry: which limb points a tube surrounds."""

import numpy as np
import pytest

from assistdress import metrics as M
from sim.garments import sleeve


@pytest.fixture(scope="module")
def tube():
    g = sleeve(radius=0.1, length=0.5, target_triangles=200)  # along +x from the origin
    return g.vertices, g.faces


def _line(x0, x1, y=0.0, z=0.0):
    return np.array([[x0, y, z], [x1, y, z]])


def test_a_limb_along_the_middle_of_a_tube_is_inside_where_the_tube_is(tube):
    V, F = tube
    # Limb from x = -0.25 to 0.75: the tube covers x in [0, 0.5], half of it.
    frac = M.dressed_fraction(_line(-0.25, 0.75), V, F, samples=41)
    assert frac == pytest.approx(0.5, abs=0.05)


def test_a_limb_touching_the_wall_of_a_wide_tube_is_still_inside(tube):
    V, F = tube
    # 8 cm off the axis of a 10 cm tube: no vertex lies in most directions close by,
    # but the wall is all around.
    assert M.dressed_fraction(_line(0.05, 0.45, y=0.08), V, F) == 1.0


def test_a_limb_beside_a_tube_is_not_inside(tube):
    V, F = tube
    assert M.dressed_fraction(_line(0.05, 0.45, y=0.13), V, F) == 0.0
    assert M.dressed_fraction(_line(0.05, 0.45, y=0.3), V, F) == 0.0


def test_a_flat_sheet_under_the_limb_does_not_count():
    V = np.array([[0, -0.2, -0.05], [0.5, -0.2, -0.05], [0.5, 0.2, -0.05], [0, 0.2, -0.05]], float)
    F = np.array([[0, 1, 2], [0, 2, 3]])
    assert M.dressed_fraction(_line(0.05, 0.45), V, F) == 0.0


def test_tube_faces_include_the_strip_stitched_to_the_opening(tube):
    V, F = tube
    region = np.zeros(len(V), dtype=bool)
    region[V[:, 0] > 0.01] = True  # every ring but the first (the "armhole")
    faces = M.tube_faces(F, region)
    assert len(faces) == len(F)  # the first strip touches ring 1, so it is kept


def test_points_near_an_obliquely_cut_end_still_count(tube):
    V, F = tube
    # Cut the tube's far end at 45 degrees: keep the faces whose centroid is before the
    # plane x + z = 0.4 (so the top of the tube ends at x = 0.3, the bottom at x = 0.5).
    c = V[F].mean(axis=1)
    cut = F[c[:, 0] + c[:, 2] < 0.4]
    inside = M.surrounded(np.array([[0.34, 0.0, 0.0]]), np.array([[1.0, 0.0, 0.0]]), V, cut)
    assert inside.all()
    # Past the longest side of the cut: outside.
    beyond = M.surrounded(np.array([[0.55, 0.0, 0.0]]), np.array([[1.0, 0.0, 0.0]]), V, cut)
    assert not beyond.any()


@pytest.mark.parametrize("gap", [0.105, 0.12, 0.2])
def test_no_point_outside_a_tube_counts_at_any_angle(tube, gap):
    V, F = tube
    for ang in np.linspace(0.0, 2 * np.pi, 13):
        p = np.array([[0.25, gap * np.cos(ang), gap * np.sin(ang)]])
        assert not M.surrounded(p, np.array([[1.0, 0.0, 0.0]]), V, F).any()


# -- the waistband ------------------------------------------------------------------------
HIPS, WAIST, NECK = np.array([0, 0, 0.93]), np.array([0, 0, 1.05]), np.array([0, 0, 1.5])


def _ellipse(z, cx=0.0, tilt=0.0, n=16):
    t = np.linspace(0, 2 * np.pi, n, endpoint=False)
    x, y = cx + 0.15 * np.cos(t), 0.2 * np.sin(t)
    return np.stack([x, y, z + tilt * x], axis=1)


def test_a_waistband_around_the_waist_is_at_the_waist():
    fit = M.waistband_fit(_ellipse(1.1, tilt=0.3), HIPS, WAIST, NECK)
    assert fit["around_trunk"] and fit["at_waist"]
    assert fit["height_above_waist_m"] == pytest.approx(0.05, abs=1e-3)


def test_a_waistband_around_the_thighs_is_not_at_the_waist():
    # Pulled up only to the crotch: around the trunk axis's extension, but below the hips.
    fit = M.waistband_fit(_ellipse(0.85), HIPS, WAIST, NECK)
    assert not fit["around_trunk"] and not fit["at_waist"]
    fit = M.waistband_fit(_ellipse(0.95), HIPS, WAIST, NECK)  # around, but 10 cm low
    assert fit["around_trunk"] and not fit["at_waist"]


def test_a_waistband_held_in_front_of_the_body_is_not_around_it():
    fit = M.waistband_fit(_ellipse(1.05, cx=0.4), HIPS, WAIST, NECK)
    assert not fit["around_trunk"] and not fit["at_waist"]


# -- legs are judged against what their tube covers worn as cut ----------------------------
@pytest.fixture(scope="module")
def shorts_on_person():
    from humans import BodyShape, Human
    from sim.garments import GarmentSizing, make_garment

    human = Human(BodyShape(1.75))
    shorts = make_garment("shorts", GarmentSizing.for_human(human), 1000)
    return human, shorts, M.limbs_as_cut(human, shorts)


def _leg_verdicts(human, shorts, as_cut, shift, x=0.0, yaw=0.0):
    """Each leg's rule for the person standing at (x, 0) facing ``yaw`` and the shorts in
    their cut shape placed with them, then moved by ``shift`` (m)."""
    from robots.kinematics import rot_axis

    R = rot_axis(np.array([0.0, 0.0, 1.0]), yaw)
    placed = shorts.transformed(R, np.array([x, 0.0, 0.0]) + shift)
    q = human.standing(x, 0.0, yaw)
    out = {}
    for limb in M.MEASURED_AS_CUT:
        region, _, end, chain = M.LIMBS[limb]
        pts = M._joint_points(human, q, chain)
        tube = M.tube_faces(placed.faces, placed.regions[region])
        frac = M.dressed_fraction(pts, placed.vertices, tube)
        covered = M.dressed_fraction(pts, placed.vertices, tube, span=as_cut[limb]["span"])
        end_pts = placed.vertices[placed.features[end].vertices]
        along = M.end_along_limb(pts, end_pts)
        out[limb] = M.limb_dressed(frac, -1.0, along, as_cut[limb], covered)
    return out


def test_shorts_cover_a_quarter_of_each_leg_and_end_above_the_knee(shorts_on_person):
    human, _, as_cut = shorts_on_person
    assert set(as_cut) == {"left_leg", "right_leg"}
    hip_to_knee = human.shape.length("thigh")
    for cut in as_cut.values():
        assert 0.1 < cut["fraction"] < 0.5  # what the whole-leg rule (70%) could never reach
        assert 0.1 < cut["end_from_proximal_m"] < hip_to_knee


def test_shorts_worn_as_cut_dress_both_legs_wherever_the_person_stands(shorts_on_person):
    human, shorts, as_cut = shorts_on_person
    assert all(_leg_verdicts(human, shorts, as_cut, np.zeros(3)).values())
    assert all(_leg_verdicts(human, shorts, as_cut, np.zeros(3), x=0.7, yaw=1.2).values())


def test_shorts_left_at_the_knees_or_held_beside_the_person_dress_no_leg(shorts_on_person):
    human, shorts, as_cut = shorts_on_person
    for shift in ([0.0, 0.0, -0.35], [0.0, 0.0, -0.6], [0.0, 0.5, 0.0]):
        assert not any(_leg_verdicts(human, shorts, as_cut, np.array(shift)).values()), shift


def test_an_arm_keeps_the_whole_limb_rule():
    assert M.limb_dressed(0.72, -0.05)
    assert not M.limb_dressed(0.65, 0.0)
    assert not M.limb_dressed(0.9, -0.2)  # cuff far up the forearm


# -- whether the hand itself is in its tube ---------------------------------------------------
def _sleeve_along(start, direction, length=0.4, radius=0.07):
    """A sleeve tube from ``start`` along ``direction`` (vertices, tube faces)."""
    from robots.kinematics import rot_axis

    g = sleeve(radius=radius, length=length, target_triangles=300)  # along +x from the origin
    d = direction / np.linalg.norm(direction)
    axis = np.cross([1.0, 0.0, 0.0], d)
    angle = np.arctan2(np.linalg.norm(axis), d[0])
    R = rot_axis(axis / max(np.linalg.norm(axis), 1e-12), angle) if angle > 1e-9 else np.eye(3)
    return g.vertices @ R.T + start, M.tube_faces(g.faces, g.regions["left_sleeve"])


def test_a_hand_counts_as_inside_only_where_the_sleeve_covers_it_not_the_wrist():
    from assistdress.build import effectors_for
    from humans import BodyShape, Human

    human = Human(BodyShape(1.75))
    q = human.standing()
    eff = effectors_for(human)["l_hand"]
    T = human.tree.fk(q)
    hand = T[eff.link, :3, :3] @ eff.center + T[eff.link, :3, 3]
    wrist = T[human.tree.index("l_wrist_flexion"), :3, 3]
    d = (hand - wrist) / np.linalg.norm(hand - wrist)
    # Over the forearm and the hand: the hand is in.
    V, F = _sleeve_along(wrist - 0.25 * d, d)
    assert M.effector_inside(human, q, eff, "l_wrist_flexion", V, F)
    # Over the forearm only, ending 10 cm short of the wrist: the forearm is in, the hand is not.
    V, F = _sleeve_along(wrist - 0.5 * d, d)
    assert M.dressed_fraction(np.array([wrist - 0.3 * d, wrist - 0.15 * d]), V, F) == 1.0
    assert not M.effector_inside(human, q, eff, "l_wrist_flexion", V, F)


def test_tube_axis_position_is_the_share_along_the_tube_and_the_distance_off_its_axis():
    ring = np.array(
        [[0.0, np.cos(a), np.sin(a)] for a in np.linspace(0, 2 * np.pi, 12, endpoint=False)]
    )
    opening, end = 0.1 * ring, 0.08 * ring + [0.5, 0.0, 0.0]  # a tube along +x, 0.5 m long
    assert M.tube_axis_position(np.array([0.25, 0.0, 0.0]), opening, end) == pytest.approx(
        (0.5, 0.0)
    )
    along, off = M.tube_axis_position(np.array([0.4, 0.03, -0.04]), opening, end)
    assert along == pytest.approx(0.8) and off == pytest.approx(0.05)
    # before the opening and past the end: below 0 and above 1
    assert M.tube_axis_position(np.array([-0.1, 0.0, 0.2]), opening, end) == pytest.approx(
        (-0.2, 0.2)
    )
    assert M.tube_axis_position(np.array([0.75, 0.0, 0.0]), opening, end)[0] == pytest.approx(1.5)


def test_head_clearance_is_the_surface_gap_and_goes_negative_inside_the_head():
    head = np.array([[[0.0, 0.0, 1.65], [0.0, 0.0, 1.5]]] * 3)  # head and neck, 3 frames
    head_r = np.array([0.1, 0.05])
    # a 3 cm pad moving in from the side: 20 cm from the centre, 12 cm, then 5 cm
    pad = np.array([[[0.2, 0, 1.65], [0.5, 0, 1.65]], [[0.12, 0, 1.65], [0.5, 0, 1.65]],
                    [[0.05, 0, 1.65], [0.5, 0, 1.65]]])  # fmt: skip
    gap = M.head_clearance(pad, np.array([0.03, 0.03]), head, head_r)
    np.testing.assert_allclose(gap, [0.07, -0.01, -0.08], atol=1e-12)
    # the neck counts too: a sphere beside the neck, well below the head
    low = np.array([[[0.09, 0.0, 1.45]]] * 3)
    np.testing.assert_allclose(M.head_clearance(low, np.array([0.02]), head, head_r),
                               np.hypot(0.09, 0.05) - 0.07)  # fmt: skip


# -- a sleeveless garment: the arm through its armhole -------------------------------------
def test_through_fraction_is_the_share_of_the_arm_past_the_armhole():
    t = np.linspace(0, 2 * np.pi, 16, endpoint=False)
    ring = np.stack([np.zeros(16), 0.1 * np.cos(t), 0.1 * np.sin(t)], axis=1)
    arm = np.array([[-0.6, 0.0, 0.0], [-0.3, 0.0, 0.0], [0.2, 0.0, 0.0]])  # wrist .. shoulder
    assert M.through_fraction(arm, ring) == pytest.approx(0.75)
    assert M.through_fraction(arm, ring + [0.1, 0, 0]) == pytest.approx(0.875)
    assert M.through_fraction(arm, ring + [1.0, 0, 0]) == 0.0  # not reached yet
    assert M.through_fraction(arm, ring + [0.0, 0.3, 0]) == 0.0  # beside the arm
    # Slid past the shoulder (an armhole in the armpit of a raised arm): the whole arm.
    assert M.through_fraction(arm, ring + [0.3, 0, 0], beyond=[0.5, 0.0, 0.0]) == 1.0
    assert M.through_fraction(arm, ring, beyond=[0.5, 0.0, 0.0]) == pytest.approx(0.75)


def test_a_folded_armhole_still_counts_the_arm_through_it():
    # A ring folded along its middle, one half 0.25 m further along the arm: the surface
    # the loop spans still has the arm through it, between the two halves.
    t = np.linspace(0, 2 * np.pi, 24, endpoint=False)
    ring = np.stack([0.25 * (np.sin(t) > 0), 0.1 * np.cos(t), 0.1 * np.sin(t)], axis=1)
    arm = np.array([[-0.6, 0.0, 0.0], [-0.3, 0.0, 0.0], [0.4, 0.0, 0.0]])
    assert 0.5 < M.through_fraction(arm, ring) < 1.0


class _Standing:
    """A planning actor stand-in for the metrics: the human model's forward kinematics."""

    def __init__(self, human):
        self.tree, self.effectors = human.tree, {}

    def fk(self, q):
        return self.tree.fk(q)


@pytest.mark.parametrize(
    ("shift", "dressed"),
    [((0.0, 0.0, 0.0), True), ((-0.3, 0.0, 0.0), False), ((0.0, 0.0, 0.45), False)],
)
def test_a_vest_worn_dresses_both_arms_and_one_held_behind_or_above_does_not(shift, dressed):
    from types import SimpleNamespace

    from humans import BodyShape, Human
    from sim.garments import GarmentSizing, make_garment

    human = Human(BodyShape(1.75))
    vest = make_garment("vest", GarmentSizing.for_human(human), 800)
    frame = vest.vertices + np.array(shift)
    q = human.standing()
    models = SimpleNamespace(garment=vest, limbs_as_cut={})
    ctx = SimpleNamespace(actors={"human": _Standing(human)})
    traj = {"human": {"times": [0.0], "positions": [q.tolist()]}}
    m = M.scenario_metrics(ctx, models, frame[None], np.array([0.0]), traj)
    for limb in ("left_arm", "right_arm"):
        assert m["limbs"][limb]["measure"] == "through the armhole"
        assert m["limbs"][limb]["dressed"] is dressed, (limb, m["limbs"][limb])
    assert m["all_limbs_dressed"] is dressed


def test_a_legs_history_is_the_share_of_what_its_tube_covers_as_cut(shorts_on_person, tmp_path):
    # Shorts pulled from the knees to the waist over three frames: the leg's judged share
    # (of the stretch its tube covers worn as cut) goes 0 -> 1, while the whole leg's
    # share stays near a quarter; the plot draws the judged one.
    from types import SimpleNamespace

    human, shorts, as_cut = shorts_on_person
    frames = np.stack([shorts.vertices + [0.0, 0.0, dz] for dz in (-0.45, -0.2, 0.0)])
    q = human.standing()
    models = SimpleNamespace(garment=shorts, limbs_as_cut=as_cut)
    ctx = SimpleNamespace(actors={"human": _Standing(human)})
    traj = {"human": {"times": [0.0], "positions": [q.tolist()]}}
    m = M.scenario_metrics(ctx, models, frames, np.array([0.0, 0.5, 1.0]), traj)
    for limb in ("left_leg", "right_leg"):
        cut = m["history"][f"{limb}_cut_covered"]
        assert cut[0] == 0.0 and cut[-1] >= 0.7, cut
        assert cut[-1] == m["limbs"][limb]["cut_covered_fraction"]
        assert m["limbs"][limb]["max_cut_covered_fraction"] == max(cut)
        assert max(m["history"][limb]) < 0.5 and m["limbs"][limb]["dressed"]
    m["scenario"], m["triangles"] = "shorts", shorts.n_triangles
    M.write_plots(tmp_path, m)
    assert (tmp_path / "progress.png").stat().st_size > 0
