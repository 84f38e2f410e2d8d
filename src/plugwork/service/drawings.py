"""Drawings the application plans and runs: a job per request, what the API shows of it."""

from __future__ import annotations

import tempfile
from dataclasses import dataclass, field

import numpy as np

from ..drawing import Sheet
from ..drawing.plan import Timeline
from ..drawing.shapes import Strokes, from_svg


@dataclass
class DrawingJob:
    """A drawing planned on the sheet: its timeline, reachability, and progress once running."""

    id: str
    strokes_on_sheet: Strokes
    sheet: Sheet
    timeline: Timeline
    reachable: bool
    reason: str
    version: int
    state: str = "planned"
    started: float = 0.0
    actual: np.ndarray | None = field(default=None, repr=False)


def job_errors(job: DrawingJob) -> dict:
    """Max and RMS x-y error on the sheet so far (None before the pen touched it)."""
    if job.actual is None:
        return {"max_xy_error_mm": None, "rms_xy_error_mm": None}
    mask = job.timeline.pen_down & ~np.isnan(job.actual[:, 0])
    if not mask.any():
        return {"max_xy_error_mm": None, "rms_xy_error_mm": None}
    err = np.linalg.norm(job.sheet.to_sheet(job.actual[mask]) - job.sheet.to_sheet(job.timeline.position[mask]), axis=1)
    return {"max_xy_error_mm": float(err.max() * 1e3), "rms_xy_error_mm": float(np.sqrt(np.mean(err**2)) * 1e3)}


def sheet_json(sheet: Sheet) -> dict:
    """A sheet as plain data."""
    return {"origin": sheet.origin.tolist(), "x": sheet.x.tolist(), "y": sheet.y.tolist(), "z": sheet.z.tolist(),
            "width": sheet.width, "height": sheet.height}


def svg_strokes(text: str) -> Strokes:
    """An uploaded SVG's strokes, read by the same reader (and bounds) as a file."""
    with tempfile.NamedTemporaryFile("w", suffix=".svg", delete=True) as fh:
        fh.write(text)
        fh.flush()
        return from_svg(fh.name)


def shrink(placed: Strokes, sheet: Sheet, size: float) -> Strokes:
    """A drawing fitted to the sheet, made at most `size` metres across, still centred."""
    allp = np.vstack(placed)
    lo, hi = allp.min(axis=0), allp.max(axis=0)
    scale = min(1.0, size / float(np.max(hi - lo)))
    centre = np.array([sheet.width, sheet.height]) / 2
    return [(s - (lo + hi) / 2) * scale + centre for s in placed]


def on_sheet(job: DrawingJob, most: int = 2000) -> tuple[list, list]:
    """Reference and actual tip on the sheet, at most `most` points, [None, None] pen up."""
    tl = job.timeline
    step = max(1, len(tl.position) // most)
    idx = np.arange(0, len(tl.position), step)
    down = tl.pen_down[idx]
    ref = job.sheet.to_sheet(tl.position[idx])
    ref = np.where(down[:, None], ref, np.nan)
    act = np.full_like(ref, np.nan)
    if job.actual is not None:
        a = job.actual[idx]
        ok = down & ~np.isnan(a[:, 0])
        act[ok] = job.sheet.to_sheet(a[ok])
    clean = lambda xy: [[None, None] if np.isnan(p[0]) else [float(p[0]), float(p[1])] for p in xy]  # noqa: E731
    return clean(ref), clean(act)
