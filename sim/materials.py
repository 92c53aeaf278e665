"""Cloth materials: every cloth-engine parameter lives here, in one place.

Values are tuned for PyBullet 3.2.7's mass-spring deformable world (see
``shared/NOTES-pybullet-cloth.md``); mass per area follows typical fabric weights
(cotton shirting ~150 g/m^2, denim ~350 g/m^2, terry towelling ~400 g/m^2), thickened
as the paper did for layered garments.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np


@dataclass(frozen=True)
class Material:
    """Mass-spring cloth parameters.

    Attributes:
        name: material name used in scenario files.
        mass_per_area: kg/m^2.
        stretch_stiffness: PyBullet ``springElasticStiffness`` (per spring; for a 2D
            spring network this gives a sheet stiffness independent of resolution).
        damping: ``springDampingStiffness``.
        bending_stiffness: ``springBendingStiffness``.
        friction: cloth-body friction coefficient.
        collision_margin: contact margin (m).
        rgba: display colour in videos and render sheets (nothing simulated reads it).
    """

    name: str
    mass_per_area: float
    stretch_stiffness: float
    damping: float
    bending_stiffness: float
    friction: float
    collision_margin: float = 0.006
    rgba: tuple[float, float, float, float] = (0.25, 0.4, 0.75, 1.0)

    def bending_for(self, triangles: int, reference_triangles: int) -> Material:
        """This material with its bending springs scaled by ``triangles /
        reference_triangles``, so a finer mesh bends about as stiffly as the reference one.

        The per-spring bending stiffness gives a sheet bending stiffness that falls with the
        square of the edge length (about 1 / triangles): with it fixed, an 8k robe crumples
        where the 2k robe it was tuned on keeps its sleeve open.
        """
        scale = triangles / reference_triangles
        return replace(self, bending_stiffness=self.bending_stiffness * scale)

    def stable_time_step(self, node_mass: float, safety: float = 0.9) -> float:
        """Largest stable explicit step for this material at a given node mass (s).

        Rule measured on PyBullet's mass-spring cloth: dt_max ~ sqrt(m / k). A finer mesh
        has lighter nodes and so a smaller step: halve dt for every 4x triangles.
        """
        dt = safety * float(np.sqrt(node_mass / self.stretch_stiffness))
        # Round down to 1/(60 * n) so that video frames fall on whole steps.
        steps_per_60th = int(np.ceil((1.0 / 60.0) / dt))
        return 1.0 / (60.0 * steps_per_60th)


@dataclass(frozen=True)
class GripYield:
    """How a grip lets go of cloth that the bodies hold back (one place for its numbers).

    PyBullet's soft-body anchors are hard constraints: they override contact, so cloth
    held by a moving hand is pulled straight through a body in its way. A yielding grip
    measures the pull of the cloth on the held patch (the elastic force of the springs
    from held to free vertices) every step; while the pull is over ``force_factor``
    times the garment's weight, the held patch slips in the direction of the pull, no
    faster than ``max_speed``, as cloth slides through fingers. While the pull is under
    half the limit, the hand takes the slipped cloth back in at ``reel_speed``.

    Off by default (``force_factor`` 0: hard grips): in the robe queue it did not dress
    the 2k robe and it cost the 300-triangle robe its left sleeve
    (``docs/soft-grip-experiment.md``).

    Attributes:
        force_factor: pull that starts a slip, in garment weights (0: never slip).
        max_speed: fastest slip (m/s).
        gain: fraction of the excess stretch taken up per step (below 1 for stability).
        reel_speed: how fast a slack grip takes slipped cloth back (m/s).
    """

    force_factor: float = 0.0
    max_speed: float = 0.5
    gain: float = 0.5
    reel_speed: float = 0.05


MATERIALS = {
    "cotton": Material("cotton", 0.15, 60.0, 0.1, 0.5, 0.2, rgba=(0.8, 0.3, 0.25, 1.0)),
    "denim": Material("denim", 0.35, 120.0, 0.1, 0.2, 0.6, rgba=(0.25, 0.4, 0.75, 1.0)),
    # terry: friction 0.3 (was 0.6): with 0.6 the 2k robe's sleeve caught on the forearm
    # and came off the arm at the end of the helper's Drag (docs/soft-grip-experiment.md)
    "terry": Material("terry", 0.30, 100.0, 0.1, 0.1, 0.3, rgba=(0.3, 0.6, 0.55, 1.0)),
}


def get_material(name: str) -> Material:
    """The material called ``name``.

    Raises:
        KeyError: unknown name, listing the known ones.
    """
    try:
        return MATERIALS[name]
    except KeyError:
        raise KeyError(
            f"unknown material {name!r}; expected one of: {', '.join(MATERIALS)}"
        ) from None
