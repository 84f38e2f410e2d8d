"""Drawings as strokes: built-in shapes or the paths of an SVG file, scaled to a sheet."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..errors import PlugworkError
from ..limits import MAX_SVG_BYTES, MAX_SVG_COORDINATE, MAX_SVG_PATHS, MAX_SVG_SEGMENTS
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
    """A built-in drawing by name (square, circle, star, house, star_in_circle)."""
    if name not in BUILTIN:
        raise PlugworkError(f"no built-in drawing {name!r}; built-in: {', '.join(sorted(BUILTIN))}")
    return BUILTIN[name]()


#: a curve is sampled at 1/1000 of the drawing's extent, with at most this many points
MAX_POINTS_PER_CURVE = 64


def from_svg(path: Path | str) -> Strokes:
    """Every continuous run of segments of every shape (paths, lines, polylines, polygons,
    rectangles, circles, ellipses), where the group and element transforms put them; lines keep
    their end points, curves are sampled at 1/1000 of the drawing's extent; y is flipped
    (SVG y points down, the sheet's y up). Linear in the number of segments."""
    from xml.parsers.expat import ExpatError

    from svgpathtools import Document, Line

    path = Path(path)
    try:
        size = path.stat().st_size
    except OSError as e:
        raise PlugworkError(f"{path}: cannot read the SVG: {e.strerror}") from None
    if size > MAX_SVG_BYTES:
        raise PlugworkError(f"{path}: {size / 2**20:.1f} MiB; an SVG drawing may be at most {MAX_SVG_BYTES // 2**20} MiB")
    try:
        paths = Document(str(path)).paths()  # group and element transforms applied, as a browser draws them
    except (OSError, ValueError, KeyError, IndexError, TypeError, AttributeError, ExpatError, SyntaxError) as e:
        raise PlugworkError(f"{path}: cannot read the SVG: {e or type(e).__name__}") from None
    if len(paths) > MAX_SVG_PATHS:
        raise PlugworkError(f"{path}: {len(paths)} paths; an SVG drawing may have at most {MAX_SVG_PATHS}")
    segments = sum(len(p) for p in paths)
    if segments > MAX_SVG_SEGMENTS:
        raise PlugworkError(f"{path}: {segments} path segments; an SVG drawing may have at most {MAX_SVG_SEGMENTS}")
    ends = np.array([z for p in paths for seg in p for z in (seg.start, seg.end)], dtype=complex)
    if ends.size == 0:
        raise PlugworkError(f"{path}: no drawable path in the SVG")
    if not np.all(np.isfinite(ends)) or np.abs(ends.real).max() > MAX_SVG_COORDINATE or np.abs(ends.imag).max() > MAX_SVG_COORDINATE:
        raise PlugworkError(f"{path}: a path coordinate is not finite or beyond ±{MAX_SVG_COORDINATE:g} user units")
    extent = max(np.ptp(ends.real), np.ptp(ends.imag))
    if extent <= 0:
        raise PlugworkError(f"{path}: no drawable path in the SVG (every path is a single point)")
    tolerance = extent / 1000
    strokes: Strokes = []
    run: list[np.ndarray] = []

    def close_run() -> None:
        if run:
            z = np.concatenate(run)
            strokes.append(np.column_stack((z.real, -z.imag)))
            run.clear()

    for p in paths:
        last = None
        for seg in p:
            if last is None or abs(seg.start - last) > 1e-9 * extent:
                close_run()
                run.append(np.array([seg.start]))
            if isinstance(seg, Line):
                run.append(np.array([seg.end]))
            else:
                n = int(np.clip(np.ceil(seg.length(error=1e-4) / tolerance), 2, MAX_POINTS_PER_CURVE))
                run.append(np.asarray(seg.point(np.linspace(0.0, 1.0, n + 1)[1:]), dtype=complex))
            last = seg.end
        close_run()
    strokes = [s for s in strokes if np.ptp(s, axis=0).max() > 0]
    if not strokes:
        raise PlugworkError(f"{path}: no drawable path in the SVG")
    return strokes


def load_drawing(spec: str) -> Strokes:
    """A built-in drawing by name, or an SVG file (a name ending in .svg)."""
    return from_svg(spec) if spec.lower().endswith(".svg") else builtin(spec)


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
