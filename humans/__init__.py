"""The parametric kinematic human: skeleton, limits, geometry and reference motion."""

from humans.body import BodyShape, EndEffector, Human

__all__ = ["BodyShape", "EndEffector", "Human"]
from humans.motion import Keyframe, ReferenceMotion, keyframes_from_tables  # noqa: E402

__all__ += ["Keyframe", "ReferenceMotion", "keyframes_from_tables"]
