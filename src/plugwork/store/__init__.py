"""What must persist beyond one run: the module store (identified parameters and history, by serial)."""

from .modules import ENV_STORE, ModuleStore, Seen, UnitHistory, default_store

__all__ = ["ENV_STORE", "ModuleStore", "Seen", "UnitHistory", "default_store"]
