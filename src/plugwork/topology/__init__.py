"""Topology stage: the network tree χ rebuilt from a bus snapshot (a pure function)."""

from .reconstruct import NetworkNode, NetworkTree, reconstruct

__all__ = ["NetworkNode", "NetworkTree", "reconstruct"]
