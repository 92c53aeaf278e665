"""Solve the seated shorts' keyframes with the collision-free IK (sessions 27-29).

Prints the ``[motion] keyframes`` lines of ``assistdress/scenarios/shorts-sitting.toml``; each
stage below places a foot (and, softly, its knee) or the two hands, or sets the legs'
angles (straight, bent again, standing), and lets the IK find collision-free joint angles,
warm-started from the previous stage. The report on stderr gives each keyframe's closest
sphere pair (negative: clear) and where the feet and knees end.

Run from the repository root: ``python scripts/shorts_sitting_keyframes.py``
"""

from __future__ import annotations

import sys

import numpy as np

from humans import Human
from planners.ik import CollisionFreeIK, PositionTarget

SEAT_M = 0.65  # a counter stool: the feet hang free and so do the leg tubes
PELVIS_X = 0.08  # sitting on the stool's front half
WAIST = (0.62, 0.53)  # the waistband held open (x, z), the hands at its hips
HAND_Y = 0.21
KNEE_W = 300.0  # the soft knee target's weight (30: the knees stayed out past the hands)

h = Human()
tree = h.tree
ik = CollisionFreeIK(tree, h.collision_pairs)


def arm(s: str) -> list[str]:
    return [f"{s}_{j}" for j in ("clavicle_elevation", "clavicle_protraction", "shoulder_flexion",
                                 "shoulder_abduction", "shoulder_rotation", "elbow")]  # fmt: skip


def leg(s: str) -> list[str]:
    return [f"{s}_hip_flexion", f"{s}_hip_abduction", f"{s}_hip_rotation", f"{s}_knee"]


def point(q: np.ndarray, name: str) -> np.ndarray:
    e = h.end_effector(name)
    T = tree.fk(q)[e.link]
    return T[:3, :3] @ e.center + T[:3, 3]


def joints(q: np.ndarray, **deg) -> np.ndarray:
    q = q.copy()
    for k, v in deg.items():
        q[tree.index(k)] = v if k.startswith("pelvis_t") else np.radians(v)
    return q


def foot_to(q, s, foot, knee=None):
    e, targets = h.end_effector(f"{s}_foot"), []
    targets.append((e.link, e.center, foot))
    if knee is not None:  # soft: keeps the knee in front of the hip, not out to the side
        targets.append(PositionTarget(tree.index(f"{s}_knee"), np.zeros(3), np.array(knee), KNEE_W))
        q = joints(q, **{f"{s}_hip_abduction": 5, f"{s}_hip_rotation": -10})  # warm start
    return ik.solve(q, leg(s), targets).q


def hands_to(q, x, z, spine=True):
    le, re = h.end_effector("l_hand"), h.end_effector("r_hand")
    active = arm("l") + arm("r") + (["spine_flexion"] if spine else [])
    targets = [(le.link, le.center, [x, HAND_Y, z]), (re.link, re.center, [x, -HAND_Y, z])]
    return ik.solve(q, active, targets).q


def side(s: str, **deg) -> dict:
    return {f"{s}_{k}": v for k, v in deg.items()}


KNEES = ("l_knee", "r_knee")
TUCK = dict(hip_flexion=120, hip_abduction=30, hip_rotation=-20, knee=135)
RAISE = dict(hip_flexion=120, hip_abduction=30, hip_rotation=-45, knee=90)
STRAIGHT_LEG = dict(hip_flexion=85, hip_abduction=0, hip_rotation=0, knee=5, ankle_flexion=0)
HALF_STRAIGHT_LEG = dict(
    hip_flexion=86, hip_abduction=0, hip_rotation=0, knee=45, ankle_flexion=-20
)
STRAIGHTEN_S = 2.0  # from half-way down the tubes to straight legs
DRAW_S = 1.0  # the waistband drawn from the knees to 0.25 m from the hips, 4 cm below them
# From the draw on, the thighs are 10 deg apart, pressing out on the leg openings as the
# waistband comes up them and the person stands (session 33: with the thighs together, seed
# 2 lost the left leg as the person stood, its leg opening sliding off the thigh's outer
# side; 10 deg apart it keeps both; 8 deg (arms not re-solved) as well, 9 and 15 deg not).
APART_DEG = 10.0
X, Z = WAIST


def stages():
    q = joints(h.sitting(SEAT_M), pelvis_tx=PELVIS_X, spine_flexion=30, l_knee=110, r_knee=110)
    q = hands_to(q, X, Z)
    yield 0.0, q, "start: the waistband held open in front of the knees", False
    over = None
    for s, y, t0 in (("l", 1, 0.75), ("r", -1, 3.25)):
        q = hands_to(joints(q, **side(s, **TUCK)), X, Z)
        yield t0, q, f"{s} knee up, foot tucked back", False
        if over is None:
            q = foot_to(joints(q, **side(s, **RAISE)), s, [X, 0.07 * y, 0.68])
            over = {k[2:]: np.degrees(q[tree.index(k)]) for k in leg("l")}
            q = hands_to(joints(q, **{f"{s}_ankle_flexion": -45}), X, Z)
        else:  # the mirror of the left foot's pose over the waistband
            q = hands_to(joints(q, **side(s, **over), **{f"{s}_ankle_flexion": -45}), X, Z)
        yield t0 + 0.75, q, f"{s} foot over the waistband", False
        q = joints(q, **{f"{s}_ankle_flexion": -45})  # toes down
        q = hands_to(foot_to(q, s, [X, 0.09 * y, 0.36], [0.50, 0.10 * y, 0.66]), X, Z)
        yield t0 + 1.75, q, f"{s} foot in through the waistband", False
    # Feet half-way down their leg tubes: the leg-opening Aligns start here.
    q = joints(q, l_ankle_flexion=-45, r_ankle_flexion=-45)
    for s, y in (("l", 1), ("r", -1)):
        q = foot_to(q, s, [X, 0.09 * y, 0.20], [0.50, 0.09 * y, 0.62])
    q = hands_to(q, X, 0.56)
    yield 5.75, q, "feet half-way down their leg tubes", False
    # Then the knees straighten instead of the feet stepping down: stepping down drops the
    # knees 13 cm into the waistband's plane, which then rides round the knee corners and
    # off (session 28: lost within 1.4 s in 16 variants). Straight legs have no corner.
    # The hands hold the waistband's sides at the knees, a little below them, as the shins
    # swing up (session 29): held 10 cm in front of the knees instead, or above them, the
    # waistband ended flat on the lap, its back half on top of the thighs, and standing up
    # left it folded in front of the hips.
    q = joints(q, **side("l", **HALF_STRAIGHT_LEG), **side("r", **HALF_STRAIGHT_LEG))
    knee = tree.fk(q)[tree.index("l_knee"), :3, 3]
    q = hands_to(q, knee[0], knee[2] - 0.06)
    yield 5.75 + STRAIGHTEN_S / 2, q, "the knees half straightened, the hands at them", False
    q = joints(q, **side("l", **STRAIGHT_LEG), **side("r", **STRAIGHT_LEG))
    knee = tree.fk(q)[tree.index("l_knee"), :3, 3]
    q = hands_to(q, knee[0], knee[2] - 0.07)
    # rest: the motion to here does not depend on the keyframes that follow
    yield 5.75 + STRAIGHTEN_S, q, "the knees straightened, the waistband held round them", True
    hip = tree.fk(q)[tree.index("l_hip_flexion"), :3, 3]
    q = joints(q, l_hip_abduction=APART_DEG, r_hip_abduction=APART_DEG)
    q = hands_to(q, hip[0] + 0.25, hip[2] - 0.04)
    t = 5.75 + STRAIGHTEN_S + DRAW_S
    yield t, q, "the waistband drawn along the thighs toward the hips", False
    q = joints(q, l_hip_flexion=90, r_hip_flexion=90, l_knee=90, r_knee=90)
    yield t + 1.0, q, "the knees bent again, the feet down", False
    feet = point(q, "l_foot")
    hold = dict(clavicle_elevation=38, clavicle_protraction=30, shoulder_flexion=-34,
                shoulder_abduction=-13, shoulder_rotation=36, elbow=79, wrist_flexion=-15,
                wrist_deviation=-9)  # fmt: skip
    straight = dict(hip_flexion=0, hip_abduction=APART_DEG, hip_rotation=0, knee=0, ankle_flexion=0)
    q = joints(q, pelvis_tx=feet[0] - 0.08, pelvis_tz=0.928, spine_flexion=0,
               **side("l", **straight, **hold), **side("r", **straight, **hold))  # fmt: skip
    yield t + 4.0, q, "standing, the hands at the waist", False


def main() -> None:
    prev = None
    for t, q, what, rest in stages():
        feet = [np.round(point(q, f), 2).tolist() for f in ("l_foot", "r_foot")]
        pen = 1000 * tree.penetration(q, h.collision_pairs)
        knees = [np.round(tree.fk(q)[tree.index(k), :3, 3], 2).tolist() for k in KNEES]
        print(
            f"# {t:5.2f} {what}: closest pair {pen:.1f} mm, feet {feet} knees {knees}",
            file=sys.stderr,
        )
        deg, metres = {}, {}
        for i, name in enumerate(tree.joint_names):
            if prev is not None and abs(q[i] - prev[i]) < 1e-6:
                continue
            if tree.links[i].kind == "prismatic":
                if name in ("pelvis_tx", "pelvis_tz"):
                    metres[name] = round(float(q[i]), 3)
            elif prev is not None or abs(q[i]) > 1e-9:
                deg[name] = round(float(np.degrees(q[i])), 3)
        line = f"  {{ time_s = {t}, joints_deg = {{ "
        line += ", ".join(f"{k} = {v}" for k, v in deg.items()) + " }"
        if metres:
            line += ", joints_m = { " + ", ".join(f"{k} = {v}" for k, v in metres.items()) + " }"
        print(line + (", rest = true" if rest else "") + " },  # " + what)
        prev = q


if __name__ == "__main__":
    main()
