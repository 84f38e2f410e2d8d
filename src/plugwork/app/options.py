"""Command-line values checked where they enter: finite, in range, and paths that can be written.

Each checker raises ``argparse.ArgumentTypeError`` (argparse names the option) or
``PlugworkError`` (the message names it), so every mistake ends in one line and exit code 2.
"""

from __future__ import annotations

import argparse
import math
import os
from pathlib import Path
from typing import Any

from ..catalog.schema import Plant as PlantSection
from ..documents import read_document, validate
from ..errors import PlugworkError

#: what `--plot` may write (matplotlib's raster and vector formats)
PLOT_FORMATS = ("png", "pdf", "svg", "jpg", "jpeg", "eps", "ps", "tif", "tiff", "webp")


def _number(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"expected a finite number, got {text!r}")
    return value


def bounded(low: float, high: float, *, above: bool = False):
    """A finite number in [low, high]; with `above`, in (low, high]."""
    def check(text: str) -> float:
        value = _number(text)
        if not (low < value if above else low <= value) or value > high:
            raise argparse.ArgumentTypeError(
                f"must be > {low:g} and at most {high:g}, got {text!r}" if above else f"must be within [{low:g}, {high:g}], got {text!r}")
        return value
    check.__name__ = "number"
    return check


def positive(high: float):
    """A finite number in (0, high]."""
    return bounded(0.0, high, above=True)


def count(low: int, high: int):
    """An argparse type: an integer within [low, high], with a clear error."""
    def check(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected an integer, got {text!r}") from None
        if not low <= value <= high:
            raise argparse.ArgumentTypeError(f"must be within [{low}, {high}], got {text!r}")
        return value
    check.__name__ = "integer"
    return check


def finite_floats(text: str, counts: tuple[int, ...], what: str, *, bound: float) -> list[float]:
    """Comma-separated finite numbers, each within ±bound."""
    try:
        values = [float(x) for x in text.split(",")]
    except ValueError:
        values = []
    if len(values) not in counts:
        raise PlugworkError(f"{what}: expected {' or '.join(map(str, counts))} comma-separated numbers, got {text!r}")
    if not all(math.isfinite(v) and abs(v) <= bound for v in values):
        raise PlugworkError(f"{what}: every value must be a finite number within ±{bound:g}, got {text!r}")
    return values


def package_path(text: str) -> tuple[str, Path]:
    """NAME=DIR: where the package that package://NAME/... references name lies."""
    name, eq, folder = text.partition("=")
    if not eq or not name or not folder:
        raise argparse.ArgumentTypeError(f"expected NAME=DIR (a package and its folder), got {text!r}")
    if not Path(folder).is_dir():
        raise argparse.ArgumentTypeError(f"{text!r}: {folder} is no folder")
    return name, Path(folder)


def check_plot_path(text: str) -> Path:
    """A file to write a plot to: its folder exists and is writable, its extension a format."""
    path = Path(text)
    ext = path.suffix.lower().lstrip(".")
    if path.is_dir():
        raise PlugworkError(f"--plot {text}: is a folder; give a file name such as {path / 'plot.png'}")
    if ext not in PLOT_FORMATS:
        raise PlugworkError(f"--plot {text}: the file name must end in one of .{', .'.join(PLOT_FORMATS)}")
    folder = path.parent
    if not folder.is_dir():
        raise PlugworkError(f"--plot {text}: folder {folder} does not exist")
    if not os.access(folder, os.W_OK | os.X_OK) or (path.exists() and not os.access(path, os.W_OK)):
        raise PlugworkError(f"--plot {text}: cannot write there (permission denied)")
    return path


def plant_option(text: str) -> tuple[str, dict[str, Any]]:
    """`--plant realistic|ideal|FILE.yaml` -> (profile, overrides for every module); a file's
    keys are checked as a module's `plant` section is, each mistake named by file and field."""
    if text in ("realistic", "ideal"):
        return text, {}
    path = Path(text)
    if not path.is_file():
        raise argparse.ArgumentTypeError(f"{text}: neither realistic, ideal nor a file")
    try:
        data = read_document(path, PlugworkError)
        if not isinstance(data, (dict, type(None))):
            raise PlugworkError(f"{path}: expected a mapping of plant keys (encoder_bits: 18, ...), got {type(data).__name__}")
        validate(PlantSection, data or {}, str(path), PlugworkError)
    except PlugworkError as e:
        raise argparse.ArgumentTypeError(str(e)) from None
    return "realistic", dict(data or {})


def plant_config(args, **kw):
    """The PlantConfig that a command's --plant and --drive-loop ask for."""
    from ..sim import PlantConfig

    profile, overrides = args.plant
    return PlantConfig(profile=profile, overrides=overrides, drive_loop=getattr(args, "drive_loop", False), **kw)


def add_record_option(p: argparse.ArgumentParser, default: str = "") -> None:
    """`--record FILE.mcap`: the run as a ROS 2 bag (MCAP)."""
    p.add_argument("--record", metavar="FILE.mcap", type=_mcap_path, default=None,
                   help="record the run as an MCAP file that ROS 2 tools read as a bag (joint states, commanded "
                        "torques, /tf, the URDF after every reconfiguration, events)" + default)


def _mcap_path(text: str) -> Path:
    path = Path(text)
    if path.suffix.lower() != ".mcap":
        raise argparse.ArgumentTypeError(f"{text!r}: a recording is an .mcap file")
    if path.is_dir():
        raise argparse.ArgumentTypeError(f"{text!r} is a folder")
    return path

