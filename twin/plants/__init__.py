"""Procedural seedlings (perilla, tomato, rapeseed) with their ground truth.

``generate_plant(cfg, seed)`` grows a :class:`Plant`: a labelled triangle mesh in the plant
frame (stem base on the soil, z up, metres), per-leaf traits (area, PROSPECT-D parameters,
rank, node height) and dense surface samples, the seed's laser-scanner ground truth.
"""

from twin.plants.mesh import Organ, PlantMesh
from twin.plants.plant import Plant, generate_plant
from twin.plants.presets import PRESETS, PlantParams, SpeciesPreset, preset_for
from twin.plants.sampling import SurfaceSamples
from twin.plants.traits import LeafTraits

__all__ = [
    "PRESETS",
    "LeafTraits",
    "Organ",
    "Plant",
    "PlantMesh",
    "PlantParams",
    "SpeciesPreset",
    "SurfaceSamples",
    "generate_plant",
    "preset_for",
]
