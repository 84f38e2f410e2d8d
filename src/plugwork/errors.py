"""One exception family, so callers can catch everything plugwork reports on bad input."""


class PlugworkError(Exception):
    """Bad input or a state plugwork cannot model; the message names where."""


class SnapshotError(PlugworkError):
    """A bus snapshot is missing a field or holds a malformed one."""


class TopologyError(PlugworkError):
    """The open ports of the ring cannot form a tree wired with port 0 upstream."""


class CatalogError(PlugworkError):
    """A module description does not validate, or an identifier is unknown."""


class AssemblyError(PlugworkError):
    """An assembly file names a module or connector that does not exist or fit."""


class ModelError(PlugworkError):
    """The discovered modules cannot be turned into a body tree."""


class IdentificationError(PlugworkError):
    """The recorded motion cannot identify what was asked (too short, joints not moving)."""


class StoreError(PlugworkError):
    """The module store cannot be opened, read or written; the message names the file."""


class TaskError(PlugworkError):
    """A design task file is malformed or asks for something no assembly could be checked against."""


class BusFault(PlugworkError):
    """A slave reports a fault of its own (an emergency, a drive out of "operation enabled"):
    the robot holds, with the message as its reason, until a poll finds the fault over and
    the bus as modelled; then the plugins start again from where the robot stands."""
