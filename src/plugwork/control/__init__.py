"""Control stage: a stack of tasks (Cartesian impedance over posture) solved as QPs in δτ."""

from .controller import Controller, Status
from .stack import (PAPER_STACK, CartesianImpedance, CartesianPosition, ControlError, LimitDampers, LimitScale, PenAxis,
                    Posture, StackSpec, load_stack)
from .tasks import Reference

__all__ = [
    "CartesianImpedance", "CartesianPosition", "ControlError", "Controller", "LimitDampers", "LimitScale", "PAPER_STACK", "PenAxis",
    "Posture", "Reference", "StackSpec", "Status", "load_stack",
]
