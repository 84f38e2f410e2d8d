"""Simulation stage: the MuJoCo plant the controller runs on when no hardware is there."""

from .perturb import ModelErrorSpec, perturb
from .plant import JointState, Plant, PlantConfig

__all__ = ["JointState", "ModelErrorSpec", "Plant", "PlantConfig", "perturb"]
