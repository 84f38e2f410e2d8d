"""Drawings as strokes: built-in shapes or the paths of an SVG file, scaled to a sheet."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..errors import PlugworkError
from .sheet import Sheet

Strokes = list[np.ndarray]  # each an (N x 2) polyline in sheet coordinates (m), pen down


def _circle(n: int = 360) -> np.ndarray:
    a = np.linspace(0, 2 * np.pi, n + 1)
    return np.column_stack((np.cos(a), np.sin(a)))


def _star(points: int = 5) -> np.ndarray:
    a = np.pi / 2 + np.arange(2 * points + 1) * np.pi / points
    r = np.where(np.arange(2 * points + 1) % 2 == 0, 1.0, 0.42)
    return np.column_stack((r * np.cos(a), r * np.sin(a)))


BUILTIN = {
    "square": lambda: [np.array([[-1, -1], [1, -1], [1, 1], [-1, 1], [-1, -1]], dtype=float)],
    "circle": lambda: [_circle()],
    "star": lambda: [_star()],
    "house": lambda: [
        np.array([[-1, -1], [1, -1], [1, 0.3], [-1, 0.3], [-1, -1]], dtype=float),
        np.array([[-1.15, 0.3], [0, 1.2], [1.15, 0.3]], dtype=float),
        np.array([[-0.25, -1], [-0.25, -0.3], [0.25, -0.3], [0.25, -1]], dtype=float),
    ],
    "star_in_circle": lambda: [_circle(), 0.92 * _star()],
}


def builtin(name: str) -> Strokes:
    if name not in BUILTIN:
        raise PlugworkError(f"no built-in drawing {name!r}; built-in: {', '.join(sorted(BUILTIN))}")
    return BUILTIN[name]()


def from_svg(path: Path | str, tolerance: float = 0.5) -> Strokes:
    """Every continuous sub-path of every <path> (lines, arcs, Béziers), sampled every
    `tolerance` SVG units; y is flipped (SVG y points down, the sheet's y up)."""
    from svgpathtools import svg2paths

    try:
        paths, _ = svg2paths(str(path))
    except (OSError, ValueError, KeyError) as e:
        raise PlugworkError(f"{path}: cannot read the SVG: {e}") from None
    strokes: Strokes = []
    for p in paths:
        for sub in p.continuous_subpaths():
            length = sub.length()
            if length <= 0:
                continue
            ts = np.linspace(0, 1, max(2, int(np.ceil(length / tolerance)) + 1))
            z = np.array([sub.point(t) for t in ts])
            strokes.append(np.column_stack((z.real, -z.imag)))
    if not strokes:
        raise PlugworkError(f"{path}: no drawable path in the SVG")
    return strokes


def fit(strokes: Strokes, sheet: Sheet, margin: float = 0.015) -> Strokes:
    """Scale uniformly and centre the drawing inside the sheet, `margin` metres from its edges."""
    allp = np.vstack(strokes)
    lo, hi = allp.min(axis=0), allp.max(axis=0)
    size = np.maximum(hi - lo, 1e-12)
    room = np.array([sheet.width, sheet.height]) - 2 * margin
    if np.any(room <= 0):
        raise PlugworkError(f"sheet of {sheet.width:.3f} x {sheet.height:.3f} m leaves no room inside a {margin} m margin")
    scale = float(np.min(room / size))
    centre = np.array([sheet.width, sheet.height]) / 2
    return [(s - (lo + hi) / 2) * scale + centre for s in strokes]
