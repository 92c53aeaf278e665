"""BVH import: parsing, rest-pose alignment and mapping onto our joints."""

import numpy as np
import pytest

from humans import Human
from humans.bvh import BvhError, bvh_motion, parse_bvh

# A T-pose skeleton (y up, facing +z, left +x), cm units; frame 0 T-pose, frame 1 left arm
# hanging down (LeftArm rotated -90 deg about z), left elbow bent 90 deg about y... frame 2
# hips raised 10 cm and turned 30 deg about the vertical axis.
BVH = """HIERARCHY
ROOT Hips
{
  OFFSET 0 0 0
  CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation
  JOINT Chest
  {
    OFFSET 0 10 0
    CHANNELS 3 Zrotation Xrotation Yrotation
    JOINT LeftShoulder
    {
      OFFSET 2 35 0
      CHANNELS 3 Zrotation Xrotation Yrotation
      JOINT LeftArm
      {
        OFFSET 15 0 0
        CHANNELS 3 Zrotation Xrotation Yrotation
        JOINT LeftForeArm
        {
          OFFSET 30 0 0
          CHANNELS 3 Zrotation Xrotation Yrotation
          End Site
          {
            OFFSET 25 0 0
          }
        }
      }
    }
  }
  JOINT LeftUpLeg
  {
    OFFSET 9 0 0
    CHANNELS 3 Zrotation Xrotation Yrotation
    JOINT LeftLeg
    {
      OFFSET 0 -43 0
      CHANNELS 3 Zrotation Xrotation Yrotation
      JOINT LeftFoot
      {
        OFFSET 0 -43 0
        CHANNELS 3 Zrotation Xrotation Yrotation
        End Site
        {
          OFFSET 0 0 15
        }
      }
    }
  }
}
MOTION
Frames: 3
Frame Time: 0.0333333
0 90 0 0 0 0  0 0 0  0 0 0  0 0 0  0 0 0  0 0 0  0 0 0  0 0 0
0 90 0 0 0 0  0 0 0  0 0 0  -90 0 0  0 0 0  0 0 0  0 0 0  0 0 0
0 100 0 0 0 30  0 0 0  0 0 0  -90 0 0  0 0 0  0 0 0  0 0 0  0 0 0
"""


def test_parse_counts_joints_and_frames():
    clip = parse_bvh(BVH)
    assert [j.name for j in clip.joints][:3] == ["Hips", "Chest", "LeftShoulder"]
    assert clip.frames.shape == (3, 6 + 3 * 7)
    assert clip.frame_time == pytest.approx(1 / 30, rel=1e-4)


def test_t_pose_maps_to_abducted_arm_and_hanging_arm_to_zero():
    h = Human()
    base = h.standing()
    clip = parse_bvh(BVH)
    motion = bvh_motion(h, clip, base, fps=30)
    i = h.tree.index("l_shoulder_abduction")
    assert motion.poses[0][i] == pytest.approx(np.pi / 2, abs=1e-6)
    assert motion.poses[1][i] == pytest.approx(0.0, abs=1e-6)
    assert motion.poses[1][h.tree.index("l_shoulder_flexion")] == pytest.approx(0.0, abs=1e-6)


def test_root_translation_is_scaled_and_yaw_follows():
    h = Human()
    base = h.standing()
    motion = bvh_motion(h, parse_bvh(BVH), base, fps=30)
    leg_ours = h.shape.length("thigh") + h.shape.length("shank")
    expected = 10 * leg_ours / 86.0  # 10 cm raise scaled by our leg / the clip's leg
    tz = h.tree.index("pelvis_tz")
    assert motion.poses[2][tz] - base[tz] == pytest.approx(expected, rel=1e-6)
    assert motion.poses[2][h.tree.index("pelvis_rz")] == pytest.approx(np.radians(30), abs=1e-6)


def test_errors_name_the_problem():
    with pytest.raises(BvhError, match="expected HIERARCHY"):
        parse_bvh("HELLO")
    with pytest.raises(BvhError, match="no pelvis"):
        bvh_motion(Human(), parse_bvh(BVH.replace("Hips", "Root")), Human().standing())
