"""The paper's application: teach a sheet, plan a drawing within limits, check it is
reachable, and draw it with the Cartesian impedance task."""

from .plan import Timeline, Unreachable, check_reach, plan_drawing
from .plugins import DrawPlugin, TeachPlugin, guide
from .shapes import BUILTIN, builtin, fit, from_svg, load_drawing
from .sheet import PAPER_SHEETS, Sheet

__all__ = [
    "BUILTIN", "DrawPlugin", "PAPER_SHEETS", "Sheet", "TeachPlugin", "Timeline", "Unreachable", "builtin", "check_reach",
    "fit", "from_svg", "guide", "load_drawing", "plan_drawing",
]
