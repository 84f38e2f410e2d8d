"""A vendor's EtherCAT Slave Information file (ETG.2000) as plugwork catalog descriptions.

An ESI file says what the electronics are: the vendor and each device's product code and
revision, its ports (`Physics`, one letter per port), its sync managers, its PDOs (fixed or
assignable), its mailbox protocols, its DC op-modes and its object dictionary with default
values. It says nothing of the mechanics. So a description is the ESI's side (`match`, the
ESC and its mailbox, the CiA 402 units from 0x608F, 0x6091 and 0x6076) joined with a
mapping file's (identifier, bodies, connectors, which connector each port serves, the
joint's frame and limits), keyed by the device's type name: `modules: {TYPE: {...}}`, or
`TYPE@0xREVISION` for one revision of a type that the file lists several times.

Numbers in ESI files are decimal or `#x` hexadecimal; `DefaultData` is the value's bytes in
hexadecimal, little-endian.
"""

from __future__ import annotations

import copy
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from pathlib import Path

from ..bus.standard import cia402
from ..bus.master import drive

MAPPING_KEYS = ("identifier", "name", "kind", "summary", "variant_of", "ports", "connectors", "bodies", "joint", "tcp",
                "cia402")


@dataclass(frozen=True)
class Pdo:
    """One PDO as the ESI lists it."""

    index: int
    fixed: bool
    sm: int | None  # the sync manager it is assigned to by default (None: not assigned)
    entries: tuple[tuple[int, int, int], ...]  # (index, subindex, bits)


@dataclass
class Device:
    """What an ESI file says of one device."""

    type: str
    name: str
    vendor_id: int
    product_code: int
    revision: int
    ports: tuple[int, ...]
    profile: int | None
    coe: bool
    pdo_assign: bool
    pdo_config: bool
    sync_managers: tuple[str, ...]
    rx: tuple[Pdo, ...]
    tx: tuple[Pdo, ...]
    dc_modes: tuple[str, ...]
    defaults: dict[tuple[int, int], int] = field(default_factory=dict)  # (index, subindex) -> default value
    objects: set[int] | None = None  # the dictionary's indices (None: the file has no dictionary)

    @property
    def key(self) -> str:
        """The mapping key of this revision."""
        return f"{self.type}@0x{self.revision:08X}"


class EsiError(ValueError):
    """A file that is not a readable ESI file."""


def number(text: str | None, where: str) -> int:
    """An ESI number: decimal, `#x` hexadecimal (also `0x`)."""
    t = (text or "").strip()
    try:
        if t[:2].lower() in ("#x", "0x"):
            return int(t[2:], 16)
        return int(t)
    except ValueError:
        raise EsiError(f"{where}: {t!r} is not a number") from None


def _flag(value: str | None) -> bool:
    return (value or "").strip().lower() in ("1", "true")


def read_esi(path: Path) -> list[Device]:
    """Every device of an ESI file; raises EsiError naming the file and the element."""
    try:
        root = ET.parse(path).getroot()
    except (OSError, ET.ParseError) as e:
        raise EsiError(f"{path}: not a readable XML file: {e}") from None
    if root.tag != "EtherCATInfo":
        raise EsiError(f"{path}: the root element is <{root.tag}>, an ESI file's is <EtherCATInfo> (ETG.2000)")
    vendor = root.find("Vendor/Id")
    if vendor is None:
        raise EsiError(f"{path}: Vendor/Id: missing")
    vendor_id = number(vendor.text, f"{path}: Vendor/Id")
    devices = root.findall("Descriptions/Devices/Device")
    if not devices:
        raise EsiError(f"{path}: Descriptions/Devices: no device")
    return [_device(d, vendor_id, f"{path}: Descriptions/Devices/Device[{k + 1}]") for k, d in enumerate(devices)]


def _device(d: ET.Element, vendor_id: int, where: str) -> Device:
    t = d.find("Type")
    if t is None or not (t.text or "").strip():
        raise EsiError(f"{where}: Type: missing")
    where = f"{where} ({t.text.strip()})"
    names = d.findall("Name")
    name = next((n.text for n in names if n.get("LcId") == "1033"), names[0].text if names else t.text)
    physics = d.get("Physics")
    profile = d.find("Profile/ProfileNo")
    if profile is None:
        profile = d.find("Profile/ChannelInfo/ProfileNo")
    coe = d.find("Mailbox/CoE")
    defaults, objects = _dictionary(d.find("Profile/Dictionary"), where)
    dc = [(m.findtext("Name") or "?").strip() + f" (AssignActivate {(m.findtext('AssignActivate') or '0').strip()})"
          for m in d.findall("Dc/OpMode")]
    return Device(
        type=t.text.strip(), name=(name or "").strip(), vendor_id=vendor_id,
        product_code=number(t.get("ProductCode"), f"{where}: Type@ProductCode"),
        revision=number(t.get("RevisionNo", "0"), f"{where}: Type@RevisionNo"),
        ports=tuple(k for k, c in enumerate(physics) if c != " ") if physics else (),
        profile=number(profile.text, f"{where}: Profile/ProfileNo") if profile is not None else None,
        coe=coe is not None, pdo_assign=coe is not None and _flag(coe.get("PdoAssign")),
        pdo_config=coe is not None and _flag(coe.get("PdoConfig")),
        sync_managers=tuple((sm.text or "").strip() for sm in d.findall("Sm")),
        rx=tuple(_pdo(p, f"{where}: RxPdo[{k + 1}]") for k, p in enumerate(d.findall("RxPdo"))),
        tx=tuple(_pdo(p, f"{where}: TxPdo[{k + 1}]") for k, p in enumerate(d.findall("TxPdo"))),
        dc_modes=tuple(dc), defaults=defaults, objects=objects)


def _pdo(p: ET.Element, where: str) -> Pdo:
    entries = []
    for k, e in enumerate(p.findall("Entry")):
        w = f"{where}: Entry[{k + 1}]"
        index = number(e.findtext("Index"), f"{w}: Index")
        sub = number(e.findtext("SubIndex") or "0", f"{w}: SubIndex")
        entries.append((index, sub if index else 0, number(e.findtext("BitLen"), f"{w}: BitLen")))
    sm = p.get("Sm")
    return Pdo(number(p.findtext("Index"), f"{where}: Index"), _flag(p.get("Fixed")),
               number(sm, f"{where}: Sm") if sm is not None else None, tuple(entries))


def _value(info: ET.Element | None, where: str) -> int | None:
    """An object's default from its Info: DefaultData (little-endian hex bytes) or DefaultValue."""
    if info is None:
        return None
    data = info.findtext("DefaultData")
    if data:
        try:
            return int.from_bytes(bytes.fromhex(data.strip()), "little")
        except ValueError:
            raise EsiError(f"{where}: DefaultData {data.strip()!r} is not hexadecimal bytes") from None
    value = info.findtext("DefaultValue")
    return number(value, f"{where}: DefaultValue") if value else None


def _dictionary(dictionary: ET.Element | None, where: str) -> tuple[dict[tuple[int, int], int], set[int] | None]:
    """Default values by (index, subindex), and the indices the dictionary has."""
    if dictionary is None:
        return {}, None
    subitems = {(dt.findtext("Name") or "").strip(): {(s.findtext("Name") or "").strip(): number(s.findtext("SubIdx"), where)
                                                      for s in dt.findall("SubItem") if s.findtext("SubIdx")}
                for dt in dictionary.findall("DataTypes/DataType")}
    defaults: dict[tuple[int, int], int] = {}
    objects: set[int] = set()
    for k, o in enumerate(dictionary.findall("Objects/Object")):
        w = f"{where}: Profile/Dictionary/Objects/Object[{k + 1}]"
        index = number(o.findtext("Index"), f"{w}: Index")
        objects.add(index)
        value = _value(o.find("Info"), w)
        if value is not None:
            defaults[(index, 0)] = value
        subs = subitems.get((o.findtext("Type") or "").strip(), {})
        for j, s in enumerate(o.findall("Info/SubItem")):
            sub = subs.get((s.findtext("Name") or "").strip())
            value = _value(s.find("Info"), f"{w}: Info/SubItem[{j + 1}]")
            if sub is not None and value is not None:
                defaults[(index, sub)] = value
    return defaults, objects


# ESI + mapping -> description ---------------------------------------------------------------------
def describe(device: Device, given: dict, where: str, need, note) -> dict | None:
    """The description (as plain data, to be validated) of one device, with the mapping's
    entry `given`; `need(where, why)` and `note(text)` collect what is missing and what was
    taken by default."""
    hint = f"give it in the mapping file under modules.{device.type}"
    unknown = sorted(set(given) - set(MAPPING_KEYS))
    if unknown:
        need(where, f"mapping keys {unknown}: not read (known: {', '.join(MAPPING_KEYS)})")
    d = {k: copy.deepcopy(v) for k, v in given.items() if k not in ("ports", "cia402")}
    for key in ("identifier", "connectors", "bodies"):
        if key not in d:
            need(where, f"{key}: an ESI file does not say it; {hint}.{key}")
    d.setdefault("name", "".join(c if c.isalnum() else "_" for c in device.type).strip("_").lower() or "device")
    d.setdefault("summary", device.name)
    d["match"] = {"vendor_id": device.vendor_id, "product_code": device.product_code, "revision": device.revision}
    ports = given.get("ports")
    if not isinstance(ports, dict) or not ports:
        need(where, f"ports: which connector each port serves (0: the input); {hint}.ports")
        ports = {}
    d["escs"] = [{"implemented": list(device.ports or sorted(ports)), "ports": ports,
                  "mailbox": "coe" if device.coe else "none"}]
    for part in ("MBoxOut", "MBoxIn") if device.coe else ():
        if part not in device.sync_managers:
            need(where, f"Sm: a CoE mailbox and no {part} sync manager")
    identifier = d.get("identifier") or {}
    if identifier.get("type") == "joint":
        _joint(device, d, given, where, hint, need, note)
    if device.dc_modes:
        note(f"{where}: DC op-modes {', '.join(device.dc_modes)} (the master finds DC in the ESC and SYNC0 in 0x1C32)")
    return d


def _joint(device: Device, d: dict, given: dict, where: str, hint: str, need, note) -> None:
    """A joint's drive: CiA 402 (the profile plugwork drives a third-party joint with), its
    units from the dictionary's defaults or the mapping, its PDOs checked for torque control."""
    if device.profile != cia402.PROFILE:
        need(where, f"Profile/ProfileNo: {device.profile}; a third-party joint is driven through CiA 402 (402)")
        return
    if not device.coe:
        need(where, "Mailbox/CoE: a CiA 402 drive is configured through its CoE mailbox; the device has none")
        return
    joint = d.setdefault("joint", {})
    units = dict(given.get("cia402") or {})
    increments, revolutions = (device.defaults.get((cia402.ENCODER_RESOLUTION, k)) for k in (1, 2))
    found = {"counts_per_revolution": increments // (revolutions or 1) if increments else None,
             "rated_torque": device.defaults.get((cia402.RATED_TORQUE, 0))}
    if found["rated_torque"] is not None:
        found["rated_torque"] /= 1000.0  # mN m
    motor, shaft = (device.defaults.get((cia402.GEAR_RATIO, k)) for k in (1, 2))
    gear = motor / shaft if motor and shaft else None
    if gear is not None:
        if "gear_ratio" in joint and joint["gear_ratio"] != gear:
            note(f"{where}: joint.gear_ratio: the mapping's {joint['gear_ratio']} used, not 0x6091's {gear:g}")
        joint.setdefault("gear_ratio", gear)
    elif "gear_ratio" not in joint:
        need(where, f"joint.gear_ratio: no default for {cia402.object_name(cia402.GEAR_RATIO, 1)} in the file; "
             f"{hint}.joint.gear_ratio")
    for key, index, sub in (("counts_per_revolution", cia402.ENCODER_RESOLUTION, 1), ("rated_torque", cia402.RATED_TORQUE, 0)):
        if key in units and found[key] is not None and units[key] != found[key]:
            note(f"{where}: cia402.{key}: the mapping's {units[key]} used, not {cia402.object_name(index, sub)}'s {found[key]:g}")
        elif key not in units and found[key] is not None:
            units[key] = found[key]
        elif key not in units:
            need(where, f"cia402.{key}: no default for {cia402.object_name(index, sub)} in the file; {hint}.cia402.{key}")
    joint["drive"] = {**(joint.get("drive") or {}), "profile": "cia402", "cia402": units}
    _check_pdos(device, where, need, csp=units.get("hold") == "csp")


def _check_pdos(device: Device, where: str, need, csp: bool) -> None:
    """What the master maps must be there: the objects in the dictionary, and in the PDOs
    when the device's mapping cannot be written (`PdoConfig` off, or every PDO fixed)."""
    rx_needed = drive.RX_NEEDED + ((drive.CSP_HOLD,) if csp else ())
    if device.objects is not None:
        for index, sub, _ in rx_needed + drive.TX_NEEDED:
            if index not in device.objects:
                need(where, f"Profile/Dictionary: no object {cia402.object_name(index, sub)}, which torque control needs")
    for tag, pdos, needed in (("RxPdo", device.rx, rx_needed), ("TxPdo", device.tx, drive.TX_NEEDED)):
        if device.pdo_config and (not pdos or not all(p.fixed for p in pdos)):
            continue  # the master writes its own mapping
        usable = [p for p in pdos if device.pdo_assign or p.sm is not None]
        missing = cia402.Layout(tuple(e for p in usable for e in p.entries)).missing(needed)  # the master's own rule
        if missing:
            need(where, f"{tag}: the fixed mapping lacks {drive.lacking(missing)}")
