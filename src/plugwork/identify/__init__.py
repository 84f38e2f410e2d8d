"""Identification: excite a running robot, estimate each unit's friction and inertias (or a
payload), kept physically consistent and regularised towards what the model says now."""

from .estimate import Dataset, Identification, identify, identify_payload
from .excitation import Excitation, Workspace, design_excitation
from .session import ExcitePlugin, excite, identify_running

__all__ = ["Dataset", "ExcitePlugin", "Excitation", "Identification", "Workspace", "design_excitation", "excite",
           "identify", "identify_payload", "identify_running"]
