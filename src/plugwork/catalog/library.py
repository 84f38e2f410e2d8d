"""Loading module descriptions from catalog folders and looking them up by identifier."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Iterable

from ..documents import read_document, validate
from ..errors import CatalogError
from .schema import PLUGWORK_VENDOR_ID, BusMatch, Identifier, ModuleDescription

DEFAULT_DIR = Path(__file__).with_name("modules")


def load_description(path: Path) -> ModuleDescription:
    """One module description file, validated; errors name the file and the field."""
    desc = validate(ModuleDescription, read_document(path, CatalogError), str(path), CatalogError)
    return _resolve_meshes(desc, path)


def _resolve_meshes(desc: ModuleDescription, path: Path) -> ModuleDescription:
    """Mesh files are named relative to their description; make them absolute once, and
    refuse a description whose mesh is missing (a model that cannot be simulated)."""
    def fix(geoms, where: str):
        out = []
        for k, g in enumerate(geoms):
            if g.shape.mesh:
                mesh = (path.parent / g.shape.mesh).resolve()
                if not mesh.is_file():
                    raise CatalogError(f"{path}: {where}.{k}.shape.mesh: no such file {mesh}")
                g = g.model_copy(update={"shape": g.shape.model_copy(update={"mesh": str(mesh)})})
            out.append(g)
        return out
    if not any(g.shape.mesh for b in desc.bodies for g in (*b.visual, *b.collision)):
        return desc
    bodies = [b.model_copy(update={"visual": fix(b.visual, f"bodies.{i}.visual"),
                                   "collision": fix(b.collision, f"bodies.{i}.collision")})
              for i, b in enumerate(desc.bodies)]
    return desc.model_copy(update={"bodies": bodies})


@dataclass(frozen=True)
class Catalog:
    """Module descriptions by product code; later folders override earlier ones."""

    by_code: dict[int, ModuleDescription]
    sources: dict[int, Path]
    folders: tuple[Path, ...] = field(default=())

    @property
    def _matches(self) -> list[tuple[BusMatch, ModuleDescription]]:
        return [(d.match, d) for d in self.by_code.values() if d.match is not None]

    def find(self, vendor_id: int, product_code: int, revision: int) -> ModuleDescription | None:
        """The description a slave's identity names: a third-party `match` (one that names
        the revision first), else plugwork's identifier encoding; None: neither."""
        hits = [(m, d) for m, d in self._matches
                if (m.vendor_id, m.product_code) == (vendor_id, product_code) and m.revision in (None, revision)]
        if hits:
            return min(hits, key=lambda h: h[0].revision is None)[1]
        return self.by_code.get(product_code)

    def lookup_slave(self, vendor_id: int, product_code: int, revision: int, *, where: str = "") -> ModuleDescription:
        """The description of a slave by its identity; a clear error for an unknown one."""
        desc = self.find(vendor_id, product_code, revision)
        if desc is not None:
            return desc
        if vendor_id == PLUGWORK_VENDOR_ID:
            return self.lookup(product_code, where=where)  # says why the code names no module
        prefix = f"{where}: " if where else ""
        folders = ", ".join(str(f) for f in self.folders)
        raise CatalogError(f"{prefix}unknown slave: vendor 0x{vendor_id:08X} product 0x{product_code:08X} revision "
                           f"0x{revision:08X} is not plugwork's encoding and no description matches it ({folders}); "
                           "a third-party module needs `match:` (plugwork catalog import --format esi writes one)")

    def lookup(self, product_code: int, *, where: str = "") -> ModuleDescription:
        """The description of a slave's product code; a clear error for an unknown module."""
        prefix = f"{where}: " if where else ""
        try:
            ident = Identifier.from_product_code(product_code)
        except ValueError as e:
            raise CatalogError(f"{prefix}{e}") from None
        desc = self.by_code.get(product_code)
        if desc is None:
            folders = ", ".join(str(f) for f in self.folders)
            raise CatalogError(f"{prefix}unknown module {ident}: not in the catalog ({folders})")
        return desc

    def by_name(self, name: str, *, where: str = "") -> ModuleDescription:
        """A description by module name; `where` says who asked, for the error."""
        for desc in self.by_code.values():
            if desc.name == name:
                return desc
        prefix = f"{where}: " if where else ""
        raise CatalogError(f"{prefix}no module named {name!r} in the catalog; known: {', '.join(self.names())}")

    def names(self) -> list[str]:
        """Every module name, sorted."""
        return sorted(d.name for d in self.by_code.values())


def load_catalog(folders: Iterable[Path | str] = (), *, include_default: bool = True) -> Catalog:
    """The default family, then each user folder layered over it (same identifier: later wins)."""
    chain = ([DEFAULT_DIR] if include_default else []) + [Path(f) for f in folders]
    by_code: dict[int, ModuleDescription] = {}
    sources: dict[int, Path] = {}
    for folder in chain:
        if not folder.is_dir():
            raise CatalogError(f"{folder}: catalog folder does not exist")
        seen: dict[int, Path] = {}
        for path in sorted(folder.glob("*.yaml")):
            desc = load_description(path)
            code = desc.identifier.product_code
            if code in seen:
                raise CatalogError(f"{path}: identifier {desc.identifier} already described by {seen[code]}")
            seen[code] = path
            by_code[code] = desc
            sources[code] = path
    matched: dict[tuple, int] = {}
    for code, desc in by_code.items():
        if desc.match is not None:
            key = (desc.match.vendor_id, desc.match.product_code, desc.match.revision)
            if key in matched:
                raise CatalogError(f"{sources[code]}: match ({desc.match}) is already {sources[matched[key]]}'s")
            matched[key] = code
    names = [d.name for d in by_code.values()]
    for name in set(names):
        if names.count(name) > 1:
            clash = [str(sources[c]) for c, d in by_code.items() if d.name == name]
            raise CatalogError(f"module name {name!r} is used by several identifiers: {', '.join(clash)}")
    return Catalog(by_code=by_code, sources=sources, folders=tuple(chain))


class LiveCatalog:
    """The catalog as its folders say now: read again when a file in them changed, so a
    module description added or fixed while the robot runs is used at the next change,
    and one that fails validation is reported (with its file and field) without a restart."""

    def __init__(self, folders: Iterable[Path | str] = (), *, include_default: bool = True) -> None:
        self.folders = tuple(Path(f) for f in folders)
        self.include_default = include_default
        self.catalog = load_catalog(self.folders, include_default=include_default)
        self.error: CatalogError | None = None
        self._tried = self._stamp()

    @classmethod
    def following(cls, catalog: Catalog) -> "LiveCatalog":
        """A live view of the folders `catalog` was read from, starting from it."""
        live = cls.__new__(cls)
        live.folders, live.include_default = catalog.folders, False
        live.catalog, live.error = catalog, None
        live._tried = live._stamp()
        return live

    def _stamp(self) -> tuple:
        chain = ([DEFAULT_DIR] if self.include_default else []) + list(self.folders)
        out = []
        for folder in chain:
            for path in sorted(folder.glob("*.yaml")) if folder.is_dir() else ():
                try:
                    st = path.stat()
                except FileNotFoundError:  # removed between the listing and the look
                    continue
                out.append((str(path), st.st_mtime_ns, st.st_size))
        return tuple(out)

    def changed(self) -> bool:
        """A file was added, changed or removed since the catalog was last read."""
        return self._stamp() != self._tried

    def current(self) -> Catalog:
        """The catalog, read again if a file changed; raises CatalogError (naming the file)
        while a file fails validation (read again only once a file changes again)."""
        stamp = self._stamp()
        if stamp != self._tried:
            self._tried = stamp
            try:
                self.catalog, self.error = load_catalog(self.folders, include_default=self.include_default), None
            except CatalogError as e:
                self.error = e
        if self.error is not None:
            raise self.error
        return self.catalog
