"""The PyBullet world (the only package that imports pybullet), garments and cloth.

``import sim`` stays light: the PyBullet-backed classes load from :mod:`sim.world` and
:mod:`sim.render` when asked for.
"""

from sim.garment import Feature, FeatureError, Garment, MeshError, load_garment, save_garment
from sim.garments import GARMENT_KINDS, GarmentSizing, make_garment
from sim.materials import MATERIALS, GripYield, Material, get_material

__all__ = [
    "GARMENT_KINDS",
    "MATERIALS",
    "Feature",
    "FeatureError",
    "Garment",
    "GripYield",
    "GarmentSizing",
    "Material",
    "MeshError",
    "get_material",
    "load_garment",
    "make_garment",
    "save_garment",
]
