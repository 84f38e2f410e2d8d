"""Module catalog: one description per module type and revision, keyed by identifier."""

from .library import DEFAULT_DIR, Catalog, LiveCatalog, load_catalog, load_description
from .schema import PLUGWORK_VENDOR_ID, Identifier, ModuleDescription
from .grouping import ModuleNode, ModuleTree, group_modules

__all__ = [
    "DEFAULT_DIR", "Catalog", "Identifier", "LiveCatalog", "ModuleDescription", "ModuleNode", "ModuleTree", "PLUGWORK_VENDOR_ID",
    "group_modules", "load_catalog", "load_description",
]
