"""Every bound on what a user can give plugwork, in one place (the README lists them).

Each is checked where the input enters, before the costly work. A bus can hold 65,535
slaves, but dynamics are not free: Pinocchio's ``Data`` holds four
nv x nv x nv tensors (about 32 nv³ bytes: 2.4 GB at 423 DOF), and MuJoCo's XML reader
nests at most 500 elements, which bounds how deep an MJCF body tree can go. A tree past
either bound is refused with its size and the limit, never left to exhaust the machine.
"""

from __future__ import annotations

import os

from .errors import ModelError

#: EtherCAT addresses at most 65,535 slaves on one segment (snapshots and assemblies)
MAX_SLAVES = 65535
#: a YAML or JSON document (catalog, assembly, snapshot, stack, mounts) larger than this is refused
MAX_DOCUMENT_BYTES = 16 * 1024 * 1024
#: SVG drawings: file size, paths, segments, coordinates (user units)
MAX_SVG_BYTES = 16 * 1024 * 1024
MAX_SVG_PATHS = 10_000
MAX_SVG_SEGMENTS = 200_000
MAX_SVG_COORDINATE = 1e7

#: bodies from the base to the deepest body (MuJoCo nests at most 500 XML elements)
MAX_BODY_DEPTH = 400
#: default bound on the memory of one Pinocchio Data; PLUGWORK_MAX_MODEL_MB overrides it
DEFAULT_MAX_MODEL_MB = 1024
ENV_MAX_MODEL_MB = "PLUGWORK_MAX_MODEL_MB"


def data_bytes(nv: int) -> int:
    """Estimated bytes of one Pinocchio Data (measured: 31–34 nv³ for 100–200 DOF)."""
    return 32 * nv**3 + 4096 * nv**2 + (1 << 20)


def max_model_bytes() -> int:
    """The memory a robot's dynamics may take (--max-model-mb or PLUGWORK_MAX_MODEL_MB, default 1 GiB): a Pinocchio Data grows as DOF³."""
    text = os.environ.get(ENV_MAX_MODEL_MB, "")
    try:
        mb = float(text) if text else DEFAULT_MAX_MODEL_MB
    except ValueError:
        raise ModelError(f"{ENV_MAX_MODEL_MB}={text!r}: expected a number of MiB") from None
    if not 0 < mb < 1e9:
        raise ModelError(f"{ENV_MAX_MODEL_MB}={text!r}: expected a positive number of MiB")
    return int(mb * 2**20)


def check_dof(nv: int) -> None:
    """Refuse a robot whose dynamics would not fit in max_model_bytes, before anything is allocated."""
    need, limit = data_bytes(nv), max_model_bytes()
    if need > limit:
        raise ModelError(
            f"a {nv}-DOF robot needs about {need / 2**20:,.0f} MiB for its dynamics (Pinocchio Data grows as DOF³); "
            f"the limit is {limit / 2**20:,.0f} MiB (set it with --max-model-mb or {ENV_MAX_MODEL_MB})"
        )


def check_depth(depth: int, body: str) -> None:
    """Refuse a tree deeper than the model can be built for, naming the body where it happens."""
    if depth > MAX_BODY_DEPTH:
        raise ModelError(
            f"body {body} is {depth} bodies deep below the base; plugwork builds trees up to {MAX_BODY_DEPTH} "
            f"bodies deep (MuJoCo's XML reader nests at most 500 elements)"
        )
