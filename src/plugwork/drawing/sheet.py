"""A sheet of paper: a plane taught by three points (origin, a point on +x, a point on +y)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import PlugworkError


#: the paper's two sheets (corner in the base frame (m), width, height): the first within the
#: 4-DOF arm's reach, the second farther, where only the 5-DOF arm reaches
PAPER_SHEETS: dict[str, tuple[tuple[float, float, float], float, float]] = {
    "sheet 1": ((0.45, -0.09, 0.10), 0.20, 0.18),
    "sheet 2": ((0.74, -0.09, 0.10), 0.18, 0.18),
}


@dataclass(frozen=True)
class Sheet:
    """A plane to draw on, taught by three points: origin, +x and +y."""

    origin: np.ndarray  # base frame (m)
    x: np.ndarray  # unit axes of the sheet in the base frame; z is the normal (away from the paper)
    y: np.ndarray
    z: np.ndarray
    width: float  # along x (m)
    height: float  # along y (m)

    @classmethod
    def from_points(cls, origin, px, py) -> "Sheet":
        """The sheet of three recorded points; a clear error when they are on one line."""
        o, a, b = (np.asarray(p, dtype=float) for p in (origin, px, py))
        ex = a - o
        width = float(np.linalg.norm(ex))
        if width < 1e-3:
            raise PlugworkError("sheet: the +x point coincides with the origin")
        ex /= width
        ey = (b - o) - ((b - o) @ ex) * ex
        height = float(np.linalg.norm(ey))
        if height < 1e-3:
            raise PlugworkError("sheet: the three points are on one line")
        ey /= height
        return cls(o, ex, ey, np.cross(ex, ey), width, height)

    @classmethod
    def horizontal(cls, corner, width: float, height: float) -> "Sheet":
        """A sheet lying flat with its origin at `corner` and x along the base's x axis."""
        c = np.asarray(corner, dtype=float)
        return cls.from_points(c, c + [width, 0, 0], c + [0, height, 0])

    def to_base(self, uv: np.ndarray, lift: float = 0.0) -> np.ndarray:
        """Sheet coordinates (N x 2, m) to base-frame points, `lift` metres above the paper."""
        uv = np.atleast_2d(uv)
        return self.origin + uv[:, :1] * self.x + uv[:, 1:2] * self.y + lift * self.z

    def to_sheet(self, points: np.ndarray) -> np.ndarray:
        """Base-frame points to sheet coordinates (N x 2)."""
        d = np.atleast_2d(points) - self.origin
        return np.column_stack((d @ self.x, d @ self.y))
