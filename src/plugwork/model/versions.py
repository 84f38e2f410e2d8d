"""Is a published model version whole? Both engines load it, and every file is what its own
snapshot gives (the check a fresh start, a crash test and the fault campaign make)."""

from __future__ import annotations

import xml.etree.ElementTree as ET
from pathlib import Path

from ..catalog import Catalog
from ..errors import PlugworkError


def check_version(folder: Path, catalog: Catalog, mounts: dict[int, float] | None = None) -> None:
    """Raises PlugworkError naming the first file that is missing, unreadable or not the
    version's own."""
    import mujoco
    import pinocchio as pin

    from ..bus.snapshot import load_snapshot
    from .robot import build_robot

    folder = Path(folder).resolve()
    try:
        urdf = (folder / "robot.urdf").read_text()
        pin.buildModelFromXML(urdf)
        mujoco.MjModel.from_xml_string((folder / "robot.mjcf.xml").read_text())
        snapshot = load_snapshot(folder / "snapshot.json")
        name = ET.fromstring(urdf).get("name")
    except (OSError, ValueError, ET.ParseError, PlugworkError) as e:
        raise PlugworkError(f"{folder}: {e}") from None
    for file, text in build_robot(snapshot, catalog, mounts=mounts, name=name).files().items():
        if (folder / file).read_text() != text:
            raise PlugworkError(f"{folder / file}: not what the version's own snapshot gives")
