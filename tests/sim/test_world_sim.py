"""The PyBullet world (sim tier): grips, release, draping on a body, blow-up detection,
and refusing unusable meshes. Short runs on a coarse robe (~400 triangles), fixed seeds."""

from __future__ import annotations

import dataclasses
import subprocess
import sys
import textwrap

import numpy as np
import pytest

from assistdress.build import capsule_specs
from humans import Human
from robots.kinematics import rot_axis
from sim.garment import Garment, MeshError
from sim.garments import GarmentSizing, make_garment
from sim.materials import get_material

pytestmark = pytest.mark.sim

TRIANGLES = 400


@pytest.fixture(scope="module")
def human():
    return Human()


@pytest.fixture(scope="module")
def robe(human):
    return make_garment("robe", GarmentSizing.for_human(human), TRIANGLES)


@pytest.fixture(scope="module")
def material(robe):
    return get_material(robe.material)


def stable_dt(garment, material):
    node_mass = material.mass_per_area * garment.area() / len(garment.vertices)
    return material.stable_time_step(node_mass)


def world_with_human(human, dt, q):
    from sim.world import World

    w = World(time_step=dt)
    body = w.add_kinematic(
        "human", human.urdf(), capsule_specs(human.tree), joint_order=human.tree.joint_names
    )
    body.set_state(q)
    return w, body


def link_frame(body, link):
    from scipy.spatial.transform import Rotation

    pos, orn, _, _ = body.link_state(link)
    return Rotation.from_quat(orn).as_matrix(), np.array(pos)


def test_time_step_rule(robe, material):
    dt = stable_dt(robe, material)
    assert 1 / 480 <= dt <= 1 / 120
    assert (1 / 60) / dt == pytest.approx(round((1 / 60) / dt))  # frames fall on whole steps
    finer = make_garment("robe", GarmentSizing(), 4 * TRIANGLES)
    assert stable_dt(finer, material) < 0.75 * dt  # ~halved for 4x the triangles


def test_cloth_loads_in_vertex_order(human, robe, material):
    from sim.world import World

    with World(time_step=stable_dt(robe, material)) as w:
        cloth = w.add_cloth(robe, material)
        np.testing.assert_allclose(cloth.positions(), robe.vertices, atol=1e-5)
        assert cloth.mass == pytest.approx(material.mass_per_area * robe.area())
        with pytest.raises(ValueError, match="already holds a garment"):
            w.add_cloth(robe, material)


def test_gripped_cloth_follows_the_hand_and_falls_after_release(human, robe, material):
    dt = stable_dt(robe, material)
    q0 = human.standing()
    hand = human.end_effector("l_hand").link
    # Hang the robe beside the person (to their left, +y), turned so that its width runs
    # along x, the back of its collar at the left hand's height.
    T = human.tree.fk(q0)
    hand_pos = T[hand, :3, :3] @ human.end_effector("l_hand").center + T[hand, :3, 3]
    turned = robe.transformed(rot_axis(np.array([0.0, 0.0, 1.0]), np.pi / 2), np.zeros(3))
    # A hand-sized grip: the back of the collar. (Rotation is tracked with about one
    # step of lag, ~omega * lever * dt, so a wide grip turned fast drifts by millimetres.)
    grip_ids = robe.features["grip_collar"].vertices
    top = turned.vertices[grip_ids].mean(axis=0)
    y_clear = hand_pos[1] + human.shape.radius("hand") + 0.08
    shift = [hand_pos[0] - top[0], y_clear - turned.vertices[:, 1].min(), hand_pos[2] - top[2]]
    garment = turned.transformed(np.eye(3), shift)
    w, body = world_with_human(human, dt, q0)
    with w:
        cloth = w.add_cloth(garment, material)
        R0, t0 = link_frame(body, hand)
        local = (cloth.positions()[grip_ids] - t0) @ R0  # frozen offsets, hand frame
        grip = cloth.grip(grip_ids, body, hand)
        start = cloth.positions()
        # Walk 0.3 m forward and raise the arm 0.6 rad over 1 s (a dressing assistant's
        # pace), setting positions and velocities.
        n = int(round(1.0 / dt))
        i_tx, i_sf = human.tree.index("pelvis_tx"), human.tree.index("l_shoulder_flexion")
        qdot = np.zeros_like(q0)
        qdot[i_tx], qdot[i_sf] = 0.3, 0.6
        worst = 0.0
        for k in range(1, n + 1):
            body.set_state(q0 + qdot * k * dt, qdot)
            w.step()
            if k % 10 == 0 or k == n:
                pos = cloth.positions()
                w.check_health(pos, 10 * dt)
                R, t = link_frame(body, hand)
                worst = max(worst, np.linalg.norm(pos[grip_ids] - (local @ R.T + t), axis=1).max())
        assert worst < 0.002
        moved = cloth.positions() - start
        assert moved[:, 0].mean() > 0.15  # the whole robe came along, not only the grip
        # Release: the hand stops, the robe falls.
        body.set_state(q0 + qdot * n * dt)
        cloth.release(grip)
        assert cloth.grips == []
        before = cloth.positions()
        for _ in range(int(round(0.3 / dt))):
            w.step()
        drop = before[:, 2] - cloth.positions()[:, 2]
        assert drop[grip_ids].min() > 0.2  # free fall over 0.3 s is 0.44 m
        assert drop.mean() > 0.2


def test_the_garment_is_drawn_in_its_materials_colour(robe, material):
    from sim.render import Camera, render_frame
    from sim.world import World

    seen = []
    for rgba in ((0.8, 0.1, 0.1, 1.0), (0.1, 0.1, 0.8, 1.0)):
        with World(time_step=stable_dt(robe, material)) as w:
            w.add_cloth(robe, dataclasses.replace(material, rgba=rgba))
            cam = Camera(
                target=tuple(robe.vertices.mean(0)),
                distance=1.2,
                yaw_deg=-90.0,
                pitch_deg=0.0,
                width=64,
                height=64,
            )
            img = render_frame(w, cam).astype(float)
        centre = img[24:40, 24:40].reshape(-1, 3).mean(0)
        seen.append(centre)
    red, blue = seen
    assert red[0] > red[2] + 60 and blue[2] > blue[0] + 60  # not washed out to white


def test_world_grip_holds_cloth_in_place(robe, material):
    from sim.world import World

    dt = stable_dt(robe, material)
    with World(time_step=dt) as w:
        cloth = w.add_cloth(robe, material)
        ids = np.concatenate([robe.features[n].vertices for n in ("grip_left", "grip_right")])
        cloth.grip(ids, None)
        for _ in range(int(round(0.3 / dt))):
            w.step()
        pos = cloth.positions()
        np.testing.assert_allclose(pos[ids], robe.vertices[ids], atol=1e-3)
        assert (robe.vertices[:, 2] - pos[:, 2]).max() > 0.02  # the rest sags


def test_stepping_is_deterministic(robe, material):
    from sim.world import World

    dt = stable_dt(robe, material)
    runs = []
    for _ in range(2):
        with World(time_step=dt) as w:
            cloth = w.add_cloth(robe, material)
            cloth.grip(robe.features["grip_collar"].vertices, None)
            for _ in range(40):
                w.step()
            runs.append(cloth.positions())
            assert w.steps == 40 and w.time == pytest.approx(40 * dt)
    np.testing.assert_array_equal(runs[0], runs[1])


def test_draped_robe_stays_outside_the_body(human, robe, material):
    """The robe cut for the person, put on them: after ~1 s it rests on the body."""
    dt = stable_dt(robe, material)
    w, _ = world_with_human(human, dt, human.standing())
    with w:
        cloth = w.add_cloth(robe, material)
        n = int(round(1.0 / dt))
        for k in range(1, n + 1):
            w.step()
            if k % 20 == 0:
                w.check_health(cloth.positions(), 20 * dt)
        pos = cloth.positions()
        depth = w.penetration_depths(pos)
        assert np.mean(depth > 0.005) < 0.01
        assert np.linalg.norm(pos - robe.vertices, axis=1).mean() > 0.01  # it did move
        assert pos[:, 2].min() > 0.3  # and it stayed on the person instead of falling off


def test_huge_time_step_is_caught_as_a_blow_up(robe, material):
    from sim.world import SimulationBlowUp, World

    stiff = dataclasses.replace(material, stretch_stiffness=100 * material.stretch_stiffness)
    dt = 1 / 60  # ~50x the stable step of this material at this resolution
    assert dt > 20 * stable_dt(robe, stiff)
    with World(time_step=dt) as w:
        cloth = w.add_cloth(robe, stiff)
        cloth.grip(robe.features["grip_collar"].vertices, None)
        with pytest.raises(SimulationBlowUp, match=r"t=\d+\.\d+s: "):
            for _ in range(120):
                w.step()
                w.check_health(cloth.positions(), dt)
        assert w.steps < 120


def test_check_health_catches_nan_fly_away_speed_and_tunnelling(human, robe, material):
    from sim.world import SimulationBlowUp

    w, _ = world_with_human(human, stable_dt(robe, material), human.standing())
    with w:
        w.add_cloth(robe, material)
        ok = robe.vertices.copy()
        report = w.check_health(ok, 0.01)
        assert report["max_speed"] < 0.01 and report["deep_fraction"] <= 0.05
        bad = ok.copy()
        bad[5] = np.nan
        with pytest.raises(SimulationBlowUp, match="NaN"):
            w.check_health(bad, 0.01)
        bad = ok.copy()
        bad[5] = [0.0, 0.0, 9.0]
        with pytest.raises(SimulationBlowUp, match="flew"):
            w.check_health(bad, 0.01)
        w.check_health(ok, 0.01)
        bad = ok.copy()
        bad[5] += [0.0, 0.0, 0.5]  # 0.5 m in 10 ms
        with pytest.raises(SimulationBlowUp, match="moved at 50"):
            w.check_health(bad, 0.01)
        # Tunnelling: a tenth of the vertices deep inside the torso.
        w.check_health(ok, 10.0)  # back to rest (the last check remembered the jump)
        T = human.tree.fk(human.standing())
        torso = human.tree.index("spine_twist")
        centre = T[torso, :3, 3] + T[torso, :3, 2] * 0.2
        bad = ok.copy()
        bad[: len(ok) // 10] = centre
        with pytest.raises(SimulationBlowUp, match="inside a body"):
            w.check_health(bad, 10.0)


def test_penetration_depths_find_points_inside_every_segment(human, robe, material):
    """Capsules sit on the right links (PyBullet numbers the right arm before the left
    leg; the tree does not): a point at each segment's capsule is found inside it."""
    q = human.standing()
    w, _ = world_with_human(human, stable_dt(robe, material), q)
    with w:
        T = human.tree.fk(q)
        points, radii = [], []
        for k, link in enumerate(human.tree.links):
            for c in link.capsules:
                mid = (np.array(c.a) + np.array(c.b)) / 2
                points.append(T[k, :3, :3] @ mid + T[k, :3, 3])
                radii.append(c.radius)
        depth = w.penetration_depths(np.array(points))
        assert np.all(depth >= 0.99 * np.array(radii))
        assert w.penetration_depths(np.array([[0.0, 0.0, 3.0]]))[0] == 0.0


def test_saved_restores_bodies(human, robe, material):
    q0 = human.standing()
    w, body = world_with_human(human, stable_dt(robe, material), q0)
    with w:
        before = body.link_poses()[0]
        with w.saved():
            body.set_state(human.sitting(0.45))
            assert np.abs(body.link_poses()[0] - before).max() > 0.1
        np.testing.assert_allclose(body.link_poses()[0], before, atol=1e-9)
        np.testing.assert_array_equal(body.q, q0)
        with pytest.raises(ValueError, match="already in the world"):
            w.add_kinematic("human", human.urdf(), [])
        with pytest.raises(ValueError, match="expected 43 joint positions"):
            body.set_state(np.zeros(3))


def _unwelded(robe: Garment) -> Garment:
    """The robe with its sleeves cut off at the armholes (duplicated ring vertices)."""
    v, f = robe.vertices, robe.faces
    sleeve = robe.regions["left_sleeve"]
    ring = robe.features["left_armhole"].vertices
    copies = len(v) + np.arange(len(ring))
    remap = np.arange(len(v))
    remap[ring] = copies
    f = f.copy()
    on_sleeve = sleeve[f].any(axis=1)
    f[on_sleeve] = remap[f[on_sleeve]]
    return dataclasses.replace(robe, vertices=np.concatenate([v, v[ring]]), faces=f)


def test_unwelded_garment_is_refused_before_pybullet(robe, material):
    """In PyBullet's deformable world an unwelded OBJ loops forever, so this runs in a
    subprocess with a timeout: a regression fails the test instead of hanging CI."""
    code = textwrap.dedent(
        """
        import sys
        import numpy as np
        from sim.garment import Garment, MeshError
        from sim.materials import get_material
        from sim.world import World
        d = np.load(sys.argv[1])
        g = Garment("cut_robe", d["v"], d["f"])
        with World() as w:
            try:
                w.add_cloth(g, get_material("terry"))
            except MeshError as exc:
                print("MeshError:", exc)
                sys.exit(0)
        sys.exit(3)
        """
    )
    import tempfile

    g = _unwelded(robe)
    with pytest.raises(MeshError):  # the validator itself, in-process
        from sim.garment import validate_mesh

        validate_mesh(g.vertices, g.faces)
    with tempfile.NamedTemporaryFile(suffix=".npz") as fh:
        np.savez(fh.name, v=g.vertices, f=g.faces)
        proc = subprocess.run(
            [sys.executable, "-c", code, fh.name], capture_output=True, text=True, timeout=60
        )
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert "garment 'cut_robe'" in proc.stdout and "not welded" in proc.stdout


HAND_URDF = """<robot name="hand"><link name="base"/><link name="hand">
<inertial><mass value="0.1"/><inertia ixx="1e-4" iyy="1e-4" izz="1e-4" ixy="0" ixz="0" iyz="0"/>
</inertial></link><joint name="z" type="prismatic"><parent link="base"/><child link="hand"/>
<axis xyz="0 0 1"/><limit lower="-2" upper="2" effort="1" velocity="10"/></joint></robot>"""


def held_sheet(n=13, size=0.3, z=1.0):
    """A square denim sheet and its 9 middle vertices (the held patch)."""
    from sim.garment import Feature

    xs, ys = np.meshgrid(np.linspace(-size / 2, size / 2, n), np.linspace(-size / 2, size / 2, n))
    v = np.stack([xs.ravel(), ys.ravel(), np.full(n * n, z)], axis=1)
    f = []
    for j in range(n - 1):
        for i in range(n - 1):
            a, b, c, d = j * n + i, j * n + i + 1, (j + 1) * n + i + 1, (j + 1) * n + i
            f += [(a, b, c), (a, c, d)]
    mid = n // 2
    held = np.array([(mid + dj) * n + mid + di for dj in (-1, 0, 1) for di in (-1, 0, 1)])
    feats = {"grip": Feature("grip", "patch", held)}
    return Garment("sheet", v, np.array(f), feats, {}, "denim"), held


@pytest.mark.parametrize("force_factor", [0.0, 3.0])
def test_a_yielding_grip_lets_a_bar_stop_the_held_cloth(force_factor):
    # A hand lowers a held sheet 0.2 m onto a bar 8 cm below it, then lifts it 0.5 m.
    # Hard anchors (factor 0) pull the held cloth through the bar; a grip that slips
    # once the cloth pulls with 3 sheet weights leaves it on the bar and still lifts it.
    from sim.materials import GripYield
    from sim.world import World

    sheet, held = held_sheet()
    dt = 1 / 600
    bar_bottom = 0.905
    with World(time_step=dt) as w:
        hand = w.add_kinematic("hand", HAND_URDF, [], base_position=(0, 0, 1.0))
        hand.set_state(np.zeros(1))
        w.add_box("bar", (0.3, 0.015, 0.015), (0.0, 0.0, bar_bottom + 0.015))
        cloth = w.add_cloth(sheet, get_material("denim"), GripYield(force_factor=force_factor))
        grip = cloth.grip(held, hand, 0)
        n = int(round(1.0 / dt))
        lowest = np.inf
        for k in range(1, n + 1):
            hand.set_state(np.array([-0.2 * k * dt]), np.array([-0.2]))
            w.step()
            lowest = min(lowest, cloth.positions()[held, 2].mean())
        before = cloth.positions()
        for k in range(1, n + 1):
            hand.set_state(np.array([-0.2 + 0.5 * k * dt]), np.array([0.5]))
            w.step()
        lift = cloth.positions()[:, 2] - before[:, 2]
    assert lift.mean() > 0.35  # the sheet came up with the hand either way
    if force_factor == 0.0:
        assert lowest < bar_bottom - 0.05  # pulled through the bar
        assert grip.max_pull == 0.0 and not grip.slip.any()
    else:
        assert lowest > bar_bottom  # stopped on the bar
        assert grip.max_pull > grip.max_force > 0.0


PALM_URDF = HAND_URDF.replace(
    "</inertial></link>",
    '</inertial><collision><origin xyz="0.16 0 -0.03"/><geometry><box size="0.24 0.24 0.01"/>'
    "</geometry></collision></link>",
)


@pytest.mark.parametrize("grip_contact", [True, False])
def test_a_gripping_hand_touches_the_cloth_only_with_grip_contact(grip_contact):
    # A hand holds a sheet by the middle of one edge, its palm (a flat box) 3 cm under the
    # rest of the sheet. With grip contact the cloth lies on the palm; without, the sheet
    # swings down through the palm while held, and the palm catches it again once the
    # grip has been released.
    from sim.world import World

    sheet, _ = held_sheet()
    n = 13
    edge = np.array([j * n + i for j in range(n // 2 - 1, n // 2 + 2) for i in (0, 1)])
    dt = 1 / 600
    palm_bottom = 1.0 - 0.035
    over = (np.abs(sheet.vertices[:, 0]) < 0.1) & (np.abs(sheet.vertices[:, 1]) < 0.1)

    def lowest_over_palm(release_first: bool) -> float:
        with World(time_step=dt) as w:
            hand = w.add_kinematic("hand", PALM_URDF, [], base_position=(-0.15, 0, 1.0))
            hand.set_state(np.zeros(1))
            cloth = w.add_cloth(sheet, get_material("denim"), grip_contact=grip_contact)
            grip = cloth.grip(edge, hand, 0)
            if release_first:
                cloth.release(grip)
            for _ in range(int(round(0.5 / dt))):
                w.step()
            return float(cloth.positions()[over, 2].min())

    held_low = lowest_over_palm(release_first=False)
    if grip_contact:
        assert held_low > palm_bottom  # on the palm
    else:
        assert held_low < palm_bottom - 0.02  # swinging down through it
    assert lowest_over_palm(release_first=True) > palm_bottom  # contact is back


PLATE_URDF = """<robot name="plate"><link name="base"/><link name="plate">
<inertial><mass value="0.1"/><inertia ixx="1e-4" iyy="1e-4" izz="1e-4" ixy="0" ixz="0" iyz="0"/>
</inertial><collision><geometry><box size="1.0 1.0 0.02"/></geometry></collision></link>
<joint name="y" type="prismatic"><parent link="base"/><child link="plate"/>
<axis xyz="0 1 0"/><limit lower="-2" upper="2" effort="1" velocity="10"/></joint></robot>"""


@pytest.mark.parametrize(
    ("body_velocity", "friction", "carried"),
    [(True, 1.0, True), (True, 0.0, False), (False, 1.0, False)],
)
def test_a_moving_body_carries_the_cloth_on_it_by_friction(body_velocity, friction, carried):
    # A sheet lies on a level plate that then slides sideways at 0.2 m/s for 0.5 s. With
    # body velocity and friction the sheet goes with the plate; without friction the plate
    # slides out under it. Without body velocity PyBullet's default joint motors stop the
    # plate inside every step, and the sheet stays where it is at any friction.
    from sim.world import World

    sheet, _ = held_sheet()
    material = dataclasses.replace(get_material("terry"), friction=friction)
    dt, speed, steps = 1 / 600, 0.2, 300
    with World(time_step=dt, body_velocity=body_velocity) as w:
        plate = w.add_kinematic("plate", PLATE_URDF, [], base_position=(0, 0, 0.98))
        plate.set_state(np.zeros(1))
        cloth = w.add_cloth(sheet, material)
        start = cloth.positions().mean(axis=0)
        for k in range(1, steps + 1):
            plate.set_state(np.array([speed * k * dt]), np.array([speed]))
            w.step()
        moved = cloth.positions().mean(axis=0) - start
    plate_moved = speed * steps * dt
    if carried:
        assert moved[1] > 0.8 * plate_moved
    else:
        assert abs(moved[1]) < 0.1 * plate_moved
    assert abs(moved[2]) < 0.01  # on the plate throughout


SLAB_URDF = """<?xml version="1.0"?>
<robot name="slab"><link name="base"><collision><origin xyz="0 0 0" rpy="0 {pitch} 0"/>
<geometry><box size="0.6 0.6 0.04"/></geometry></collision></link></robot>"""


def test_a_body_segments_friction_holds_cloth_on_a_slope():
    """Cloth on a slab tilted 20 deg: it slides down with the slab's friction at 0, and stays
    with 4 (Bullet's contact friction is the cloth's times the body's)."""
    from sim.world import World

    sheet, _ = held_sheet(n=9, size=0.2, z=0.04)
    pitch = np.radians(20.0)
    tilt = rot_axis((0.0, 1.0, 0.0), pitch)
    g = dataclasses.replace(sheet, vertices=sheet.vertices @ tilt.T)  # on the slab's top
    material = get_material("cotton")
    dt = stable_dt(g, material)
    slid = {}
    for friction in (0.0, 4.0):
        with World(time_step=dt) as w:
            body = w.add_kinematic("slab", SLAB_URDF.format(pitch=pitch), [])
            body.set_friction(-1, friction)
            assert body.friction(-1) == pytest.approx(friction)
            cloth = w.add_cloth(g, material)
            for _ in range(int(round(0.6 / dt))):
                w.step()
            slid[friction] = float(np.abs(cloth.positions()[:, 0] - g.vertices[:, 0]).mean())
    assert slid[0.0] > 0.05  # slides several cm down the slope in 0.6 s
    assert slid[4.0] < 0.2 * slid[0.0]


def _folded_strip(length=0.3, radius=0.03, width=0.24):
    """A strip of cloth folded in a U on the floor: a bottom layer at 2 cm, a fold, and a
    top layer 2 * ``radius`` above it; returns the garment and the two layers' vertices
    (each away from the fold)."""
    nu, nv = 40, 8
    arc = np.pi * radius
    us = np.linspace(0.0, 2 * length + arc, nu + 1)
    vs = np.linspace(-width / 2, width / 2, nv + 1)

    def xz(u):
        if u <= length:
            return u, 0.02
        if u <= length + arc:
            a = (u - length) / radius
            return length + radius * np.sin(a), 0.02 + radius * (1 - np.cos(a))
        return length - (u - length - arc), 0.02 + 2 * radius

    verts = np.array([[xz(u)[0], v, xz(u)[1]] for u in us for v in vs])
    faces = []
    for i in range(nu):
        for j in range(nv):
            a = i * (nv + 1) + j
            faces += [(a, a + 1, a + nv + 2), (a, a + nv + 2, a + nv + 1)]
    row = np.repeat(us, nv + 1)
    bottom = np.flatnonzero(row < 0.7 * length)
    top = np.flatnonzero(row > 1.3 * length + arc)
    return Garment("fold", verts, np.array(faces), {}, {}, "cotton"), bottom, top


@pytest.mark.parametrize("self_collision", [False, True])
def test_self_collision_keeps_a_folded_cloths_layers_apart(self_collision):
    from sim.world import World

    strip, bottom, top = _folded_strip()
    with World(time_step=1 / 480) as w:
        w.add_floor()
        cloth = w.add_cloth(strip, get_material("cotton"), self_collision=self_collision)
        for _ in range(480):  # 1 s: the top layer falls 6 cm onto the bottom one
            w.step()
        z = cloth.positions()[:, 2]
    gap = np.median(z[top]) - np.median(z[bottom])
    if self_collision:
        assert gap > 0.008, gap  # resting on the bottom layer (measured 12 mm)
    else:
        assert abs(gap) < 0.003, gap  # fallen through it to the floor
