"""The parametric kinematic human: skeleton, limits, geometry and reference motion."""

from humans.body import BodyShape, EndEffector, Human

__all__ = ["BodyShape", "EndEffector", "Human"]
