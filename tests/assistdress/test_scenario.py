"""Scenario files (pure tier): the shipped scenario parses and resolves, and every kind
of mistake raises a ScenarioError naming the file, the key and what was expected."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest

from assistdress.build import build_models
from assistdress.scenario import (
    ScenarioError,
    load_scenario,
    parse_scenario,
    shipped_scenarios,
)
from sim.garments import GarmentSizing, make_garment

FILE = "dress.toml"

MINIMAL = """
[scenario]
name = "minimal"
seed = 3

[human]
height_m = 1.75

[garment]
kind = "robe"
triangles = 300

[motion]
keyframes = [
  { time_s = 0.0 },
  { time_s = 1.0, joints_deg = { l_elbow = 30 } },
]

[[actions]]
type = "track"
duration_s = 1.0
"""


def parse(text: str):
    return parse_scenario(text, f"/somewhere/{FILE}")


def error_of(text: str, stage=parse) -> str:
    with pytest.raises(ScenarioError) as info:
        stage(text)
    return str(info.value)


def replace(old: str, new: str, text: str = MINIMAL) -> str:
    assert old in text, old
    return text.replace(old, new, 1)


# -- the shipped scenarios, and a fixed one for detailed checks ---------------------------
SLICE = Path(__file__).parent / "scenarios" / "robe-slice.toml"


def _builds_with_its_features(sc):
    """Build ``sc``; its queue is not empty and every feature its actions name exists."""
    m = build_models(sc)
    assert sc.actions and m.garment.n_triangles > 0
    for a in sc.actions:
        for key in ("feature", "toward"):
            names = a.get(key) or ()
            for name in (names,) if isinstance(names, str) else names:
                assert name in m.garment.features
    return m


@pytest.mark.parametrize("name", shipped_scenarios())
def test_every_shipped_scenario_parses_and_resolves(name):
    m = _builds_with_its_features(load_scenario(name))
    assert m.warnings == ()  # no reference keyframe in self-collision


DRAFTS = sorted((Path(__file__).parents[2] / "docs" / "drafts").glob("*.toml"))


@pytest.mark.parametrize("path", DRAFTS, ids=[p.stem for p in DRAFTS])
def test_every_draft_scenario_still_builds(path):
    """The drafts in docs/drafts (scenarios that do not dress yet, kept for the next try)
    must keep loading and building as the code changes, or they stop being a start."""
    _builds_with_its_features(load_scenario(path))


def test_slice_scenario_parses():
    assert "robe-assisted" in shipped_scenarios()
    sc = load_scenario(SLICE)
    assert sc.name == "robe-slice" and sc.seed == 1
    assert sc.garment.kind == "robe" and sc.garment.offset == (-0.42, 0.0, 0.0)
    assert sc.assistant.kind == "human" and sc.assistant.height_m == 1.70
    assert dict(sc.assistant.start_reach) == {"l_hand": "grip_left", "r_hand": "grip_right"}
    assert [a.type for a in sc.actions] == [
        "grip",
        "grip",
        "idle",
        "track",
        "release",
        "release",
        "idle",
    ]
    assert sc.actions[3].get("duration_s") == 3.0
    assert [k.time_s for k in sc.human_motion.keyframes] == [0.0, 1.5, 3.0]
    assert dict(sc.human_motion.keyframes[1].joints_deg)["l_elbow"] == 30.0
    assert sc.sim.time_step_s is None and sc.sim.control_rate_hz == 60.0


def test_slice_scenario_resolves():
    sc = load_scenario(SLICE)
    m = build_models(sc)
    assert {"grip_left", "grip_right"} <= set(m.garment.features)
    assert m.material.name == "terry"
    assert m.human_motion is not None and m.human_motion.duration == 3.0
    # The garment, cut for the person, is placed 0.42 m behind them.
    cut = make_garment("robe", GarmentSizing.for_human(m.human), 2000)
    np.testing.assert_allclose(
        m.garment.vertices - cut.vertices, [[-0.42, 0.0, 0.0]] * len(cut.vertices), atol=1e-12
    )


def test_minimal_scenario_and_defaults():
    sc = parse(MINIMAL)
    assert sc.name == "minimal" and sc.seed == 3 and sc.path.name == FILE
    assert sc.human.pose == "standing" and sc.human.mass_kg == 70.0
    assert sc.assistant.kind == "none"
    assert sc.sim.video is True and sc.sim.frame_rate_hz == 30.0
    m = build_models(sc)
    assert abs(m.garment.n_triangles - 300) < 60


def test_name_defaults_to_file_stem():
    sc = parse_scenario(replace('name = "minimal"\n', ""), "/x/my-robe.toml")
    assert sc.name == "my-robe"


# -- parse errors -------------------------------------------------------------------------
def assert_names(msg: str, *parts: str) -> None:
    assert msg.startswith(f"{FILE}: "), msg
    for p in parts:
        assert p in msg, f"{p!r} not in {msg!r}"


@pytest.mark.parametrize(
    ("old", "new", "parts"),
    [
        # unknown keys: top level, in a table, in an action, in a keyframe
        ("[scenario]", "colour = 'blue'\n[scenario]", ["(top level)", "unknown key", "'colour'"]),
        (
            "height_m = 1.75",
            "height_m = 1.75\nheigth_m = 1.8",
            ["[human]", "'heigth_m'", "expected"],
        ),
        ("duration_s = 1.0", "duration_s = 1.0\nspeed = 2", ["actions[0]", "'speed'"]),
        (
            "{ time_s = 0.0 }",
            "{ time_s = 0.0, joint_deg = {} }",
            ["[motion].keyframes[0]", "'joint_deg'"],
        ),
    ],
)
def test_unknown_keys(old, new, parts):
    assert_names(error_of(replace(old, new)), *parts)


@pytest.mark.parametrize(
    ("old", "new", "parts"),
    [
        (
            "height_m = 1.75",
            'height_m = "tall"',
            ["[human].height_m", "expected a number", "'tall'"],
        ),
        ("seed = 3", "seed = 3.5", ["[scenario].seed", "an integer"]),
        ("seed = 3", "seed = true", ["[scenario].seed", "an integer", "True"]),
        (
            "triangles = 300",
            "triangles = '300'",
            ["[garment].triangles", "an integer within 50..200000"],
        ),
        ("duration_s = 1.0", "duration_s = 'long'", ["actions[0].duration_s", "a number"]),
        (
            'kind = "robe"',
            'kind = "shorts"\nsymmetric = true',
            ["[garment].symmetric", "'robe', 'jacket' or 'vest'", "True"],
        ),
        (
            'kind = "robe"',
            'kind = "shorts"\neven_sleeves = true',
            ["[garment].even_sleeves", "'robe', 'jacket' or 'vest'", "True"],
        ),
        (
            'kind = "robe"',
            'kind = "shorts"\nfixed_armholes = true',
            ["[garment].fixed_armholes", "'robe', 'jacket' or 'vest'", "True"],
        ),
        ("[human]", "[human]\nposition = [1, 2, 3]", ["[human].position", "a list of 2 numbers"]),
        ("[human]", "[human]\nposition = 'here'", ["[human].position", "a list of 2 numbers"]),
        ("[scenario]", "simulation = 3\n[scenario]", ["simulation", "expected a table", "int"]),
        (
            "[[actions]]",
            "[simulation]\nvideo = 'yes'\n[[actions]]",
            ["[simulation].video", "true or false"],
        ),
    ],
)
def test_wrong_types(old, new, parts):
    assert_names(error_of(replace(old, new)), *parts)


@pytest.mark.parametrize(
    ("old", "new", "parts"),
    [
        ("height_m = 1.75", "height_m = 3.1", ["[human].height_m", "within 0.5..2.5", "3.1"]),
        ("triangles = 300", "triangles = 10", ["[garment].triangles", "50..200000", "10"]),
        ("duration_s = 1.0", "duration_s = -1", ["actions[0].duration_s", "0..600"]),
        ("duration_s = 1.0", "duration_s = 0", ["actions[0].duration_s", "0..600"]),
        (
            "[[actions]]",
            "[simulation]\ntime_step_s = 0.5\n[[actions]]",
            ["[simulation].time_step_s", "1e-5..0.02"],
        ),
        (
            "[[actions]]",
            "[simulation]\ncontrol_rate_hz = 2\n[[actions]]",
            ["[simulation].control_rate_hz", "5..1000"],
        ),
        (
            "{ time_s = 1.0,",
            "{ time_s = 0.0,",
            ["[motion].keyframes[1].time_s", "after the previous"],
        ),
    ],
)
def test_out_of_range_numbers(old, new, parts):
    assert_names(error_of(replace(old, new)), *parts)


def test_unknown_action_type():
    msg = error_of(replace('type = "track"', 'type = "dance"'))
    assert_names(msg, "actions[0].type", "one of", "'grip'", "'dance'")


def test_unknown_choice():
    msg = error_of(replace("height_m = 1.75", 'pose = "lying"'))
    assert_names(msg, "[human].pose", "'standing'", "'sitting'", "'lying'")
    msg = error_of(replace('kind = "robe"', 'kind = "gown"'))
    assert_names(msg, "[garment].kind", "'robe'", "'gown'")


@pytest.mark.parametrize(
    ("old", "new", "parts"),
    [
        (
            'type = "track"\nduration_s = 1.0',
            'type = "grip"\nfeature = "collar"',
            ["actions[0]", "missing key 'effector'"],
        ),
        (
            'type = "track"\nduration_s = 1.0',
            'type = "idle"',
            ["actions[0]", "missing key 'duration_s'"],
        ),
        ('type = "track"', "kind = 'track'", ["actions[0]", "missing key 'type'"]),
        (
            "{ time_s = 0.0 }",
            "{ joints_deg = {} }",
            ["[motion].keyframes[0]", "missing key 'time_s'"],
        ),
        ('kind = "robe"\n', "", ["[garment]", "exactly one of 'kind'", "'file'"]),
    ],
)
def test_missing_required_keys(old, new, parts):
    assert_names(error_of(replace(old, new)), *parts)


def test_no_actions():
    msg = error_of(MINIMAL.split("[[actions]]")[0])
    assert_names(msg, "no [[actions]]")


def test_robot_assistant_needs_a_robot():
    msg = error_of(replace("[motion]", "[assistant]\nkind = 'robot'\n[motion]"))
    assert_names(msg, "[assistant]", "robot = 'ur5e'")


@pytest.mark.parametrize(
    "text",
    ["[human\nheight_m = 1.75", "[human]\nheight_m = ", 'name = "a"\nname = "b"'],
)
def test_bad_toml(text):
    msg = error_of(text)
    assert_names(msg, "not valid TOML")


def test_load_scenario_names_the_file(tmp_path):
    path = tmp_path / FILE
    path.write_text(replace("height_m = 1.75", "height_m = 9"))
    with pytest.raises(ScenarioError, match=re.escape(f"{FILE}: [human].height_m")):
        load_scenario(path)
    with pytest.raises(ScenarioError, match="cannot read scenario"):
        load_scenario(tmp_path / "absent.toml")
    with pytest.raises(ScenarioError, match="no shipped scenario.*robe-assisted"):
        load_scenario("no-such-scenario")


# -- errors found when the models are built -----------------------------------------------
def build(text: str):
    return build_models(parse(text))


def test_unknown_joint_in_keyframes():
    msg = error_of(replace("l_elbow = 30", "l_elbo = 30"), build)
    assert_names(msg, "[motion]", "keyframes[1].joints_deg.l_elbo", "unknown joint", "l_elbow")


def test_joint_in_the_wrong_unit_table():
    msg = error_of(replace("joints_deg = { l_elbow = 30 }", "joints_m = { l_elbow = 0.5 }"), build)
    assert_names(msg, "keyframes[1].joints_m.l_elbow", "belongs in joints_deg")


def test_a_motion_can_be_interpolated_locally():
    three = replace(
        "  { time_s = 1.0, joints_deg = { l_elbow = 30 } },\n",
        "  { time_s = 1.0, joints_deg = { l_elbow = 30 } },\n"
        "  { time_s = 2.0, joints_deg = { l_elbow = 80 } },\n",
    )
    local = three.replace("[motion]\n", '[motion]\ninterpolation = "local"\n', 1)
    spline, pchip = build(three).human_motion, build(local).human_motion
    e = spline.tree.index("l_elbow")
    assert parse(three).human_motion.interpolation == "spline"
    assert spline.at(1.0)[e] == pytest.approx(pchip.at(1.0)[e])  # both through the keyframe
    assert abs(spline.velocity(1.0)[e] - pchip.velocity(1.0)[e]) > 1e-3  # by other curves
    msg = error_of(local.replace('"local"', '"cubic"'))
    assert_names(msg, "[motion].interpolation", '"spline" or "local"', "cubic")
    robot = replace("[motion]", HANGER_ROBOT).replace(
        "[assistant.motion]\n", '[assistant.motion]\ninterpolation = "local"\n'
    )
    msg = error_of(robot, build)
    assert_names(msg, "[assistant.motion].interpolation", "rest-to-rest")


def test_a_rest_keyframe_cuts_the_motion_there():
    rest = "  { time_s = 1.0, joints_deg = { l_elbow = 30 }, rest = true },\n"
    after = "  { time_s = 2.0, joints_deg = { l_elbow = %d } },\n"
    texts = [
        replace("  { time_s = 1.0, joints_deg = { l_elbow = 30 } },\n", rest + after % v)
        for v in (80, 10)
    ]
    assert [k.rest for k in parse(texts[0]).human_motion.keyframes] == [False, True, False]
    a, b = (build(t).human_motion for t in texts)
    np.testing.assert_array_equal(a.at(0.6), b.at(0.6))  # the motion to 1 s ignores 2 s
    assert not np.allclose(a.at(1.5), b.at(1.5))
    msg = error_of(texts[0].replace("rest = true", "rest = 1"))
    assert_names(msg, "[motion].keyframes[1].rest", "true or false")


ACTION_TAIL = '[[actions]]\ntype = "track"\nduration_s = 1.0\n'


@pytest.mark.parametrize(
    ("action", "parts"),
    [
        (
            'type = "grip"\neffector = "l_hand"\nfeature = "pocket"',
            ["actions[1] (grip).feature", "no feature 'pocket'", "grip_left"],
        ),
        (
            'type = "grip"\neffector = "l_paw"\nfeature = "grip_left"',
            ["actions[1] (grip).effector", "l_hand", "'l_paw'"],
        ),
        (
            'type = "grip"\nactor = "assistant"\neffector = "l_hand"\nfeature = "grip_left"',
            ["actions[1] (grip).actor", "no actor 'assistant'", "human"],
        ),
        (
            'type = "track"\nduration_s = 1.0\nactors = ["human", "robot"]',
            ["actions[1] (track).actor", "no actor 'robot'"],
        ),
        ('type = "release"\neffector = "tool"', ["actions[1] (release).effector", "'tool'"]),
        (
            'type = "align"\neffector = "l_hand"\nfeature = "left_armhole"\nside = "hood"',
            ["actions[1] (align).side", "no region 'hood'", "left_sleeve"],
        ),
        (
            'type = "drag"\neffector = "l_hand"\nalong = ["l_forearm", "l_wing"]',
            ["actions[1] (drag).along", "'l_wing'"],
        ),
    ],
)
def test_unknown_names_in_actions(action, parts):
    text = MINIMAL + "\n[[actions]]\n" + action + "\n"
    assert_names(error_of(text, build), *parts)


def test_unknown_effector_of_a_robot_assistant():
    text = (
        replace(
            "[motion]",
            "[assistant]\nkind = 'robot'\nrobot = 'ur5e'\nposition = [-0.8, 0, 0.8]\n[motion]",
        )
        + '\n[[actions]]\ntype = "grip"\nactor = "assistant"\n'
        + 'effector = "l_hand"\nfeature = "collar"\n'
    )
    assert_names(error_of(text, build), "actions[1] (grip).effector", "tool", "'l_hand'")


def test_bending_follows_the_resolution_when_asked():
    from sim.materials import get_material

    terry = get_material("terry")
    finer = terry.bending_for(8000, 2000)
    assert finer.bending_stiffness == pytest.approx(4 * terry.bending_stiffness)
    assert finer.stretch_stiffness == terry.stretch_stiffness and finer.name == "terry"
    assert terry.bending_for(2124, 2124) == terry  # at the reference, unchanged to the bit
    plain = build(MINIMAL)
    ref = plain.garment.n_triangles / 2
    sim = "[simulation]\nbending_reference_triangles = "
    scaled = build(replace("[motion]", f"{sim}{ref:.0f}\n[motion]"))
    assert scaled.material.bending_stiffness == pytest.approx(
        plain.material.bending_stiffness * plain.garment.n_triangles / round(ref)
    )
    msg = error_of(replace("[motion]", f"{sim}1.5\n[motion]"))
    assert_names(msg, "[simulation].bending_reference_triangles", "an integer")


def test_body_velocity_is_a_switch():
    assert parse(MINIMAL).sim.body_velocity is False  # bodies stop inside each step
    on = parse(replace("[motion]", "[simulation]\nbody_velocity = true\n[motion]"))
    assert on.sim.body_velocity is True
    msg = error_of(replace("[motion]", "[simulation]\nbody_velocity = 1\n[motion]"))
    assert_names(msg, "[simulation].body_velocity")


def test_grip_contact_is_a_switch():
    assert parse(MINIMAL).sim.grip_contact is True  # a gripping hand touches the cloth
    off = parse(replace("[motion]", "[simulation]\ngrip_contact = false\n[motion]"))
    assert off.sim.grip_contact is False
    msg = error_of(replace("[motion]", "[simulation]\ngrip_contact = 0\n[motion]"))
    assert_names(msg, "[simulation].grip_contact")


def test_self_collision_is_a_switch():
    assert parse(MINIMAL).sim.self_collision is False  # PyBullet's cloth passes through itself
    on = parse(replace("[motion]", "[simulation]\nself_collision = true\n[motion]"))
    assert on.sim.self_collision is True
    msg = error_of(replace("[motion]", '[simulation]\nself_collision = "yes"\n[motion]'))
    assert_names(msg, "[simulation].self_collision")


def test_robot_tools():
    robot = "[assistant]\nkind = 'robot'\nrobot = 'ur5e'\nposition = [-0.8, 0, 0.8]\n"
    text = replace("[motion]", robot + "tool = 'mop'\n[motion]")
    assert_names(error_of(text, build), "[assistant].tool", "unknown tool 'mop'", "hanger")
    helper = "[assistant]\nkind = 'human'\nposition = [-0.8, 0, 0]\ntool = 'hanger'\n"
    assert_names(error_of(replace("[motion]", helper + "[motion]")), "[assistant].tool")
    text = (
        replace("[motion]", robot + "tool = 'hanger'\n[motion]")
        + '\n[[actions]]\ntype = "grip"\nactor = "assistant"\n'
        + 'effector = "l_hand"\nfeature = "collar"\n'
    )
    assert_names(error_of(text, build), "left_clamp", "right_clamp")


def test_unknown_robot_and_bad_home():
    text = replace("[motion]", "[assistant]\nkind = 'robot'\nrobot = 'ur3'\n[motion]")
    assert_names(error_of(text, build), "[assistant].robot", "unknown robot 'ur3'")
    text = replace(
        "[motion]", "[assistant]\nkind = 'robot'\nrobot = 'ur5e'\nhome_deg = [0, 1]\n[motion]"
    )
    assert_names(error_of(text, build), "[assistant].home_deg", "expected 6 angles")


def test_unknown_material_and_missing_garment_file(tmp_path):
    text = replace('kind = "robe"', 'kind = "robe"\nmaterial = "silk"')
    assert_names(error_of(text, build), "[garment].material", "unknown material 'silk'", "cotton")
    text = replace('kind = "robe"', 'file = "robe.obj"')
    msg = error_of(text, build)
    assert_names(msg, "[garment].file", "robe.obj")


def test_unknown_start_reach_feature():
    text = replace(
        "[motion]",
        "[assistant]\nkind = 'human'\nposition = [-1.0, 0, 0]\n"
        "start_reach = { l_hand = 'pocket' }\n[motion]",
    )
    assert_names(error_of(text, build), "[assistant].start_reach.l_hand", "no feature 'pocket'")


def test_track_without_a_motion():
    text = MINIMAL.split("[motion]")[0] + ACTION_TAIL
    assert_names(error_of(text, build), "actions[0] (track)", "reference motion")


def test_keyframes_from_a_file_of_their_own(tmp_path):
    (tmp_path / "wave.toml").write_text(
        "keyframes = [\n  { time_s = 0.0 },\n"
        "  { time_s = 1.0, joints_deg = { l_shoulder_abduction = 80 } },\n]\n"
    )
    text = SLICE.read_text()
    start, end = text.index("[motion]"), text.index("[simulation]")
    scenario = tmp_path / "wave-scenario.toml"
    scenario.write_text(text[:start] + '[motion]\nfile = "wave.toml"\n\n' + text[end:])
    sc = load_scenario(scenario)
    assert [k.time_s for k in sc.human_motion.keyframes] == [0.0, 1.0]
    m = build_models(sc)
    i = m.human.tree.index("l_shoulder_abduction")
    assert m.human_motion.at(1.0)[i] == pytest.approx(np.radians(80))
    (tmp_path / "wave.toml").write_text("keyframes = [ { time_s = 0.0, joint_deg = {} } ]\n")
    with pytest.raises(
        ScenarioError, match=r"wave.toml: \(top level\).keyframes\[0\]: unknown key"
    ):
        load_scenario(scenario)
    scenario.write_text(scenario.read_text().replace("wave.toml", "absent.toml"))
    with pytest.raises(
        ScenarioError, match=r"wave-scenario.toml: \[motion\].file: expected a readable"
    ):
        load_scenario(scenario)


def test_a_robot_is_refused_a_garment_over_its_payload():
    robot = (
        "[assistant]\nkind = 'robot'\nrobot = 'open-manipulator-x'\n"
        "position = [-0.55, 0, 1.3]\nstart_reach = { tool = 'grip_collar' }\n[motion]"
    )
    heavy = replace(
        "[motion]", robot, replace("triangles = 300", 'triangles = 300\nmaterial = "denim"')
    )
    assert_names(
        error_of(heavy, build), "[garment].material", "0.5", "open-manipulator-x", "lighter"
    )
    light = replace(
        "[motion]", robot, replace("triangles = 300", 'triangles = 300\nmaterial = "cotton"')
    )
    assert build(light).assistant.payload_kg == 0.5


def test_a_robot_that_grips_later_is_held_to_its_payload_too():
    robot = (
        "[assistant]\nkind = 'robot'\nrobot = 'open-manipulator-x'\n"
        "position = [-0.55, 0, 1.3]\n[motion]"
    )
    grip = '\n[[actions]]\ntype = "grip"\nactor = "assistant"\neffector = "tool"\nfeature = "grip_collar"\n'
    heavy = replace(
        "[motion]", robot, replace("triangles = 300", 'triangles = 300\nmaterial = "denim"')
    )
    assert_names(error_of(heavy + grip, build), "[garment].material", "open-manipulator-x")
    assert build(heavy).assistant.payload_kg == 0.5  # holds nothing: no limit to break


def test_a_keyframe_at_time_zero_that_names_joints_is_the_start_pose(tmp_path):
    text = SLICE.read_text()
    start, end = text.index("[motion]"), text.index("[simulation]")
    motion = (
        "[motion]\nkeyframes = [\n"
        "  { time_s = 0.0, joints_deg = { spine_flexion = 30, l_elbow = 45 } },\n"
        "  { time_s = 1.0, joints_deg = { l_elbow = 90 } },\n]\n\n"
    )
    scenario = tmp_path / "bent.toml"
    scenario.write_text(text[:start] + motion + text[end:])
    m = build_models(load_scenario(scenario))
    tree = m.human.tree
    assert m.human_q0[tree.index("spine_flexion")] == pytest.approx(np.radians(30))
    np.testing.assert_allclose(m.human_q0, m.human_motion.at(0.0))
    # A bare keyframe at time 0 leaves the [human] pose as it is.
    plain = build_models(load_scenario(SLICE))
    assert plain.human_q0[tree.index("spine_flexion")] == 0.0


def test_a_garment_placed_under_the_floor_is_refused_with_how_far():
    # The robe's hem sits about 0.6 m up: 0.7 m lower puts it 10 cm under the floor.
    msg = error_of(replace("triangles = 300", "triangles = 300\noffset = [0.0, 0.0, -0.7]"), build)
    assert_names(msg, "[garment].offset", "below the floor", "raise offset[2]")
    build(replace("triangles = 300", "triangles = 300\noffset = [0.0, 0.0, -0.3]"))  # above: ok


def test_a_keyframe_in_self_collision_is_named_in_a_warning():
    # Both forearms folded across the chest, into each other: Track plays it, but a Track
    # that plans its way back to it fails, so the scenario says where and by how much.
    crossed = (
        "l_shoulder_flexion = 60, l_shoulder_abduction = -30, l_elbow = 120, "
        "r_shoulder_flexion = 60, r_shoulder_abduction = -30, r_elbow = 120"
    )
    m = build(replace("l_elbow = 30", crossed))
    assert len(m.warnings) == 1
    (w,) = m.warnings
    assert_names(w, FILE, "[motion] keyframe at 1 s", "overlap by", "goal configuration")
    assert re.search(r"[lr]_(forearm|hand|upperarm) and [lr]_(forearm|hand|upperarm)", w), w
    assert build(MINIMAL).warnings == ()


def test_a_person_reaching_the_garment_uses_the_arm_before_the_spine():
    # A jacket held at the person's left side, its front edge at the left shoulder: the
    # right arm reaches it alone, so the person stays upright (with the spine free from the
    # start the IK bowed them 80 degrees).
    text = replace(
        '[garment]\nkind = "robe"',
        '[garment]\nkind = "jacket"\noffset = [0.0, 0.35, -0.1]\nyaw_deg = -90',
    )
    text = replace(
        "height_m = 1.75", 'height_m = 1.75\nstart_reach = { r_hand = "front_left" }', text
    )
    m = build(text)
    tree = m.human.tree
    for joint in ("spine_flexion", "spine_twist"):
        assert m.human_q0[tree.index(joint)] == pytest.approx(0.0, abs=1e-9), joint
    hand = m.human.end_effector("r_hand")
    T = tree.fk(m.human_q0)
    at = T[hand.link, :3, :3] @ hand.center + T[hand.link, :3, 3]
    spot = m.garment.vertices[m.garment.features["front_left"].vertices].mean(axis=0)
    assert np.linalg.norm(at - spot) < 0.05


def test_a_helper_leans_in_to_reach_the_garment_from_the_start():
    # The arm-first rule is the dressing person's: the robe-assisted helper's start pose
    # (its regression baselines) comes from one solve with the spine free.
    m = build_models(load_scenario("robe-assisted"))
    tree = m.assistant.tree
    assert abs(np.degrees(m.assistant_q0[tree.index("spine_flexion")])) > 5.0


def test_robot_lookahead_key():
    robot = (
        "[assistant]\nkind = 'robot'\nrobot = 'ur5e'\nposition = [-0.6, 0, 1.8]\n"
        "lookahead_s = 2.5\n[motion]"
    )
    sc = parse(replace("[motion]", robot))
    assert sc.assistant.lookahead_s == 2.5
    assert parse(MINIMAL).assistant.lookahead_s == 0.0
    assert_names(
        error_of(replace("[motion]", robot.replace("2.5", "-1"))),
        "[assistant].lookahead_s",
        "0..60",
    )
    helper = "[assistant]\nkind = 'human'\nposition = [-0.75, 0, 0]\nlookahead_s = 1\n[motion]"
    assert_names(error_of(replace("[motion]", helper)), "[assistant].lookahead_s", "only a robot")


def test_a_garment_turns_by_roll_then_pitch_then_yaw_about_the_feet():
    base = build(MINIMAL).garment.vertices
    turns = "roll_deg = 90\npitch_deg = 90\nyaw_deg = 90\noffset = [0.0, 0.0, 1.0]"
    turned = build(replace("triangles = 300", f"triangles = 300\n{turns}")).garment.vertices
    # roll +90 about x: (x, y, z) -> (x, -z, y); pitch +90 about y: -> (y, -z, -x);
    # yaw +90 about z: -> (z, y, -x); then 1 m up.
    want = np.stack([base[:, 2], base[:, 1], 1.0 - base[:, 0]], axis=1)
    np.testing.assert_allclose(turned, want, atol=1e-9)
    assert_names(
        error_of(replace("triangles = 300", "triangles = 300\nroll_deg = 200")), "roll_deg"
    )


def test_an_align_aiming_at_its_openings_middle_needs_a_way_through():
    align = '[[actions]]\ntype = "align"\neffector = "l_hand"\nfeature = "left_armhole"\n'
    text = MINIMAL + "\n" + align + "centre_within = 1.0\n"
    assert_names(
        error_of(text, build), "actions[1] (align).centre_within", "needs 'side' or 'inside'"
    )
    build(text.replace("centre_within = 1.0", 'centre_within = 1.0\nside = "torso"'))
    build(text.replace("centre_within = 1.0", 'centre_within = 1.0\ninside = "left_sleeve"'))
    negative = text.replace("centre_within = 1.0", 'centre_within = -1\nside = "torso"')
    assert_names(error_of(negative, build), "actions[1] (align).centre_within", ">= 0")


def test_an_outward_align_needs_the_region_it_goes_out_of():
    text = (
        MINIMAL
        + '[[actions]]\ntype = "align"\neffector = "l_hand"\nfeature = "left_armhole"\noutward = true\n'
    )
    assert_names(error_of(text, build), "actions[1] (align).outward", "needs 'side'")
    build(text.replace("outward = true", 'outward = true\nside = "torso"'))


BOTH_ALIGN = (
    '[[actions]]\ntype = "align"\neffector = ["l_hand", "r_hand"]\n'
    'feature = ["left_armhole", "right_armhole"]\n'
)
BOTH_GRIP = (
    '[[actions]]\ntype = "grip"\neffector = ["l_hand", "r_hand"]\n'
    'feature = ["grip_left", "grip_right"]\n'
)
BOTH_RELEASE = '[[actions]]\ntype = "release"\neffector = ["l_hand", "r_hand"]\n'


def test_actions_of_both_hands_name_a_feature_for_each():
    build(MINIMAL + BOTH_ALIGN + BOTH_GRIP + BOTH_RELEASE)
    align, grip, release = parse(MINIMAL + BOTH_ALIGN + BOTH_GRIP + BOTH_RELEASE).actions[1:]
    assert align.get("effector") == ("l_hand", "r_hand")
    assert align.get("feature") == ("left_armhole", "right_armhole")
    assert "effector=('l_hand', 'r_hand')" in str(align)
    assert grip.get("feature") == ("grip_left", "grip_right")
    assert release.get("effector") == ("l_hand", "r_hand")


@pytest.mark.parametrize(
    "action, old, new, stage, parts",
    [
        # one feature for two hands, two for one, the same hand twice, an empty list
        (
            BOTH_ALIGN,
            '["left_armhole", "right_armhole"]',
            '"left_armhole"',
            parse,
            ["actions[1].feature", "a list of 2 names"],
        ),
        (BOTH_ALIGN, '["l_hand", "r_hand"]', '"l_hand"', parse, ["actions[1].feature", "one name"]),
        (
            BOTH_ALIGN,
            '"r_hand"]',
            '"l_hand"]',
            parse,
            ["actions[1].effector", "distinct effectors"],
        ),
        (
            BOTH_ALIGN,
            '"right_armhole"]\n',
            '"right_armhole"]\ninside = ["left_sleeve"]\n',
            parse,
            ["actions[1].inside", "a list of 2 names"],
        ),
        (BOTH_ALIGN, '["l_hand", "r_hand"]', "[]", parse, ["a list of names"]),
        (
            BOTH_GRIP,
            '["grip_left", "grip_right"]',
            '["grip_left"]',
            parse,
            ["actions[1].feature", "a list of 2 names"],
        ),
        (
            BOTH_RELEASE,
            '"r_hand"]',
            '"l_hand"]',
            parse,
            ["actions[1].effector", "distinct effectors"],
        ),
        # each name is checked against the models
        (BOTH_ALIGN, '"r_hand"]', '"r_paw"]', build, ["actions[1] (align).effector", "'r_paw'"]),
        (
            BOTH_ALIGN,
            '"right_armhole"]',
            '"right_pocket"]',
            build,
            ["actions[1] (align).feature", "no feature 'right_pocket'"],
        ),
        (
            BOTH_GRIP,
            '"grip_right"]',
            '"grip_middle"]',
            build,
            ["actions[1] (grip).feature", "no feature 'grip_middle'"],
        ),
    ],
)
def test_actions_of_several_effectors_refuse_lists_that_do_not_pair_up(
    action, old, new, stage, parts
):
    assert_names(error_of(MINIMAL + replace(old, new, action), stage), *parts)


def test_a_guided_track_names_effectors_with_a_tube_to_follow():
    guided = '[[actions]]\ntype = "track"\nduration_s = 1.0\nguide = ["l_hand", "r_hand"]\n'
    build(MINIMAL + guided)
    assert parse(MINIMAL + guided).actions[1].get("guide") == ("l_hand", "r_hand")
    assert_names(
        error_of(MINIMAL + guided.replace('"r_hand"]', '"r_paw"]'), build),
        "actions[1] (track).guide",
        "l_hand",
        "'r_paw'",
    )
    vest = replace('kind = "robe"', 'kind = "vest"')  # armholes, but no sleeves to follow
    assert_names(
        error_of(vest + guided, build), "actions[1] (track).guide", "no left_cuff", "'l_hand'"
    )
    build(MINIMAL + guided + "guide_wrist = true\n")
    wrist_alone = '[[actions]]\ntype = "track"\nduration_s = 1.0\nguide_wrist = true\n'
    assert_names(
        error_of(MINIMAL + wrist_alone, build), "actions[1] (track).guide_wrist", "needs 'guide'"
    )


def test_a_guided_stretch_guides_the_persons_own_limbs():
    stretch = (
        '[[actions]]\ntype = "stretch"\neffector = "l_hand"\nanchor = "r_clavicle"\n'
        'guide = ["l_hand"]\nguide_gain = 1.0\nguide_wrist = true\n'
    )
    build(MINIMAL + stretch)
    assert parse(MINIMAL + stretch).actions[1].get("guide") == ("l_hand",)
    helper = replace(
        "[motion]", '[assistant]\nkind = "human"\nposition = [-0.75, 0.0, 0.0]\n[motion]'
    )
    build(helper + stretch)
    assert_names(
        error_of(helper + stretch + 'actor = "assistant"\n', build),
        "actions[1] (stretch).guide",
        'actor = "human"',
    )
    assert_names(
        error_of(MINIMAL + stretch.replace('guide = ["l_hand"]\n', ""), build),
        "actions[1] (stretch).guide_wrist",
        "needs 'guide'",
    )


HANGER_ROBOT = """
[assistant]
kind = "robot"
robot = "ur5e"
tool = "hanger"
position = [-0.6, 0.0, 1.8]
start_reach = { left_clamp = "left_armhole_top", right_clamp = "right_armhole_top" }
[assistant.motion]
keyframes = [
  { time_s = 0.0 },
  { time_s = 3.0, points_m = { left_clamp = [-0.11, 0.25, 1.50], right_clamp = [-0.11, -0.25, 1.50] } },
]
[motion]"""


def test_a_robot_keyframe_names_grip_points_and_is_solved_clear_of_the_person():
    from assistdress.build import effectors_for
    from planners.context import ROBOT_CLEARANCE_M

    text = replace("[motion]", HANGER_ROBOT).replace(
        'kind = "robe"', 'kind = "robe"\noffset = [-0.15, 0.0, 0.0]'
    )
    m = build(text)
    robot, base = m.assistant, m.assistant_base
    effs = effectors_for(robot)

    def clamps(t):
        T = robot.tree.fk(m.assistant_motion.at(t), base)
        return {
            e: T[effs[e].link, :3, :3] @ effs[e].center + T[effs[e].link, :3, 3]
            for e in ("left_clamp", "right_clamp")
        }

    start, lifted = clamps(0.0), clamps(3.0)
    np.testing.assert_allclose(lifted["left_clamp"], [-0.11, 0.25, 1.50], atol=0.01)
    np.testing.assert_allclose(lifted["right_clamp"], [-0.11, -0.25, 1.50], atol=0.01)
    assert np.linalg.norm(start["left_clamp"] - lifted["left_clamp"]) > 0.1  # it moves
    # Clear of the person there (the robot's spheres against the person's at 3 s).
    person = m.human.tree.sphere_centers(m.human.tree.fk(m.human_motion.at(3.0)))
    arm = robot.tree.sphere_centers(robot.tree.fk(m.assistant_motion.at(3.0), base))
    gap = np.linalg.norm(arm[:, None] - person[None], axis=2) - (
        robot.tree.sphere_radius[:, None] + m.human.tree.sphere_radius[None]
    )
    assert gap.min() > ROBOT_CLEARANCE_M - 1e-3
    # The clamps' points are where the keyframe's joint angles come from: no spin round.
    assert np.abs(np.diff(np.degrees(m.assistant_motion.poses), axis=0)).max() < 90

    key = "[assistant.motion].keyframes[1].points_m"
    msg = error_of(text.replace("left_clamp = [-0.11", "left_clip = [-0.11"), build)
    assert_names(msg, f"{key}.left_clip", "left_clamp", "right_clamp")
    far = text.replace("[-0.11, 0.25, 1.50]", "[2.5, 0.25, 1.50]")
    assert_names(error_of(far, build), key, "cannot put its grip points there", "left_clamp")
    fast = text.replace("time_s = 3.0", "time_s = 0.5")
    assert_names(error_of(fast, build), "[assistant.motion]", "m/s", "further apart")
    msg = error_of(text.replace("[-0.11, 0.25, 1.50]", "[-0.11, 0.25]"))
    assert_names(msg, "points_m.left_clamp", "a list of 3 numbers")
    person = replace(
        "{ time_s = 1.0, joints_deg = { l_elbow = 30 } }",
        "{ time_s = 1.0, points_m = { l_hand = [0, 0, 1] } }",
    )
    assert_names(error_of(person, build), "[motion].keyframes[1].points_m", "robot assistant")


@pytest.mark.parametrize("option", ["symmetric", "even_sleeves", "fixed_armholes"])
def test_a_garment_mesh_option_is_built_as_asked(option):
    from humans import Human

    sc = parse(replace('kind = "robe"', f'kind = "robe"\n{option} = true'))
    assert getattr(sc.garment, option)
    g = build_models(sc).garment
    want = make_garment("robe", GarmentSizing.for_human(Human()), 300, **{option: True})
    np.testing.assert_array_equal(g.faces, want.faces)
    np.testing.assert_array_equal(g.vertices, want.vertices)
    assert not getattr(parse(MINIMAL).garment, option)


def test_a_near_robot_stands_a_hanger_off_the_robe_as_one_piece():
    # The OpenMANIPULATOR-X's base is 0.2-0.3 m behind the armhole tops: each clamp's start
    # target moved 3 cm toward the base on its own brings the two 0.47 m apart, nearer
    # than the 0.5 m bar allows (it failed here, 3 cm short); moved the same way, toward
    # the base from their middle, they are reached.
    from assistdress.build import effectors_for

    omx = (
        HANGER_ROBOT.replace('"ur5e"', '"open-manipulator-x"')
        .replace("[-0.6, 0.0, 1.8]", "[-0.45, 0.0, 1.3]")
        .split("[assistant.motion]")[0]
        + "[motion]"
    )
    text = replace("[motion]", omx).replace(
        'kind = "robe"',
        'kind = "robe"\nmaterial = "cotton"\noffset = [-0.15, 0.0, 0.0]\nsymmetric = true',
    )
    m = build(text)
    robot, base, g = m.assistant, m.assistant_base, m.garment
    T = robot.tree.fk(m.assistant_q0, base)
    effs = effectors_for(robot)
    off = {}
    for side in ("left", "right"):
        e = effs[f"{side}_clamp"]
        clamp = T[e.link, :3, :3] @ e.center + T[e.link, :3, 3]
        top = g.vertices[g.features[f"{side}_armhole_top"].vertices].mean(axis=0)
        off[side] = clamp - top
    for side, d in off.items():
        assert 0.02 < np.linalg.norm(d) < 0.05, (side, d)  # just outside its armhole top
        assert d[0] < -0.02, (side, d)  # toward the robot, behind the person
    np.testing.assert_allclose(off["left"], off["right"], atol=0.01)  # the same way


def test_robot_keyframe_points_can_follow_a_joint_of_the_person():
    # `points_from`: the points are offsets from where that joint of the person is at the
    # keyframe's time, so a taller person gets the robe lifted higher.
    from assistdress.build import effectors_for

    text = replace("[motion]", HANGER_ROBOT).replace(
        'kind = "robe"', 'kind = "robe"\noffset = [-0.15, 0.0, 0.0]'
    )
    relative = text.replace(
        "{ time_s = 3.0, points_m = { left_clamp = [-0.11, 0.25, 1.50], right_clamp = [-0.11, -0.25, 1.50] } }",
        '{ time_s = 3.0, points_from = "neck_flexion", points_m = { left_clamp = [-0.11, 0.25, 0.04], right_clamp = [-0.11, -0.25, 0.04] } }',
    )
    assert relative != text

    def lifted(src):
        m = build(src)
        robot, base = m.assistant, m.assistant_base
        e = effectors_for(robot)["left_clamp"]
        T = robot.tree.fk(m.assistant_motion.at(3.0), base)
        neck = m.human.tree.fk(m.human_motion.at(3.0))[m.human.tree.index("neck_flexion"), :3, 3]
        return T[e.link, :3, :3] @ e.center + T[e.link, :3, 3], neck

    for height in ("1.75", "1.85"):
        clamp, neck = lifted(relative.replace("height_m = 1.75", f"height_m = {height}"))
        np.testing.assert_allclose(clamp, neck + [-0.11, 0.25, 0.04], atol=0.01)
    short, _ = lifted(relative)
    tall, _ = lifted(relative.replace("height_m = 1.75", "height_m = 1.85"))
    assert tall[2] - short[2] > 0.04  # the neck is 5-6 cm higher on the taller person
    world, _ = lifted(text.replace("height_m = 1.75", "height_m = 1.85"))
    np.testing.assert_allclose(world, [-0.11, 0.25, 1.50], atol=0.01)  # world points stay

    key = "[assistant.motion].keyframes[1].points_from"
    bad = relative.replace('points_from = "neck_flexion"', 'points_from = "neck"')
    assert_names(error_of(bad, build), key, "a joint of the person", "'neck'")
    alone = text.replace(
        "{ time_s = 3.0, points_m",
        '{ time_s = 2.0, points_from = "neck_flexion" },\n  { time_s = 3.0, points_m',
    )
    assert_names(error_of(alone), "keyframes[1].points_from", "points_m beside it")


def test_garment_friction_overrides_the_materials():
    plain = build(MINIMAL)
    slick = build(replace("[garment]", "[garment]\nfriction = 0.05"))
    assert plain.material.friction > 0.05
    assert slick.material.friction == 0.05
    assert slick.material.name == plain.material.name
    assert slick.material.stretch_stiffness == plain.material.stretch_stiffness
    msg = error_of(replace("[garment]", "[garment]\nfriction = -1"))
    assert_names(msg, "[garment].friction", "0..2")


def test_an_align_told_its_way_through_needs_the_tube_and_a_known_way():
    align = '[[actions]]\ntype = "align"\neffector = "l_hand"\nfeature = "left_armhole"\n'
    text = MINIMAL + "\n" + align + 'through = "in"\n'
    assert_names(error_of(text, build), "actions[1] (align).through", "needs 'inside'")
    build(text.replace('through = "in"', 'through = "in"\ninside = "left_sleeve"'))
    sideways = MINIMAL + "\n" + align + 'through = "sideways"\ninside = "left_sleeve"\n'
    assert_names(error_of(sideways, build), "actions[1] (align).through", "'in', 'out' or 'auto'")


def test_the_seated_shorts_keyframes_are_what_their_script_solves(capsys):
    """`scripts/shorts_sitting_keyframes.py` prints the shipped file's keyframe lines: a
    change to the IK or the body that moves them shows here, not as a failed dressing."""
    import runpy

    root = Path(__file__).parents[2]
    runpy.run_path(str(root / "scripts" / "shorts_sitting_keyframes.py"), run_name="__main__")
    solved = [line.split("  #")[0] for line in capsys.readouterr().out.splitlines()]
    text = (root / "assistdress" / "scenarios" / "shorts-sitting.toml").read_text()
    block = text[text.index("keyframes = [\n") :].split("\n]\n")[0].splitlines()[1:]
    assert solved == [line.split("  #")[0] for line in block]


def test_body_friction_by_segment():
    assert parse(MINIMAL).human.friction == ()
    text = replace("height_m = 1.75", "height_m = 1.75\nfriction = { torso = 3, neck = 2.5 }")
    assert dict(parse(text).human.friction) == {"torso": 3.0, "neck": 2.5}
    for bad in ("-1", "11", "'high'", "true"):
        msg = error_of(
            replace("height_m = 1.75", f"height_m = 1.75\nfriction = {{ torso = {bad} }}")
        )
        assert_names(msg, "[human].friction.torso", "within 0..10")
    msg = error_of(replace("height_m = 1.75", "height_m = 1.75\nfriction = 3"))
    assert_names(msg, "[human].friction", "body segment = friction")
    msg = error_of(replace("height_m = 1.75", "height_m = 1.75\nfriction = { belly = 3 }"), build)
    assert_names(msg, "[human].friction.belly", "unknown body segment 'belly'", "torso")


@pytest.mark.sim
def test_body_friction_reaches_the_simulator():
    from assistdress.build import build_context
    from sim.world import World

    text = replace("height_m = 1.75", "height_m = 1.75\nfriction = { torso = 3, r_clavicle = 1.5 }")
    sc = parse(text)
    models = build_models(sc)
    tree = models.human.tree
    with World() as w:
        body = build_context(sc, models, w, 1 / 60).actors["human"].body
        assert body.friction(tree.body_link("torso")) == 3.0
        assert body.friction(tree.body_link("r_clavicle")) == 1.5
        assert body.friction(tree.body_link("l_clavicle")) == 0.5  # PyBullet's default


HELPER = """
[assistant]
kind = "human"
position = [-0.75, 0.0, 0.0]

[[actions]]
type = "drag"
actor = "assistant"
effector = "l_hand"
along = ["l_forearm", "l_upperarm"]
follow = true

[[actions]]
type = "release"
actor = "assistant"
effector = "l_hand"
retreat_m = 0.2
"""


def test_holding_on_and_withdrawing_are_a_helpers_alone():
    sc = parse(MINIMAL + HELPER)
    assert sc.actions[1].get("follow") is True and sc.actions[2].get("retreat_m") == 0.2
    # the person's own drag does not follow: its hands track their reference motion
    msg = error_of(
        MINIMAL
        + HELPER.replace(
            'actor = "assistant"\neffector = "l_hand"\nalong',
            'actor = "human"\neffector = "r_hand"\nalong',
        )
    )
    assert f"{FILE}: actions[1].follow: expected only on a helper's action" in msg
    assert "got actor 'human'" in msg
    # a robot moves on planned paths (tool-speed cap, the person's keep-out)
    robot = HELPER.replace('kind = "human"', 'kind = "robot"\nrobot = "ur5e"')
    assert "with an assistant of kind 'robot'" in error_of(MINIMAL + robot)
    far = HELPER.replace("retreat_m = 0.2", "retreat_m = 3")
    assert "actions[2].retreat_m: expected a distance within 0..1 m, got 3" in error_of(
        MINIMAL + far
    )
