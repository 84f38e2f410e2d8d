"""Topology stage: the network tree χ rebuilt from a bus snapshot (a pure function), and
its assembly incidence matrix."""

from .incidence import IncidenceMatrix, incidence_matrix
from .reconstruct import NetworkNode, NetworkTree, reconstruct

__all__ = ["IncidenceMatrix", "NetworkNode", "NetworkTree", "incidence_matrix", "reconstruct"]
