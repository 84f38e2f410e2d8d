"""`plugwork slaves`, `plugwork pdos`, `plugwork drives` and `plugwork sdo`: the service tools every EtherCAT user expects (the
IgH master's `ethercat` tool and SOEM's slaveinfo are the conventions), each with --json."""

from __future__ import annotations

import json

from ..errors import PlugworkError


def _bus(args):
    from ..bus.master.sdo import Bus

    if not args.bus.startswith("soem:"):
        raise PlugworkError(f"--bus {args.bus!r}: the service tools talk to a real bus: soem:IFNAME")
    return Bus(args.bus.partition(":")[2], args.scan_timeout)


def _listing(args, ask) -> list | None:
    """What `ask(bus)` lists, or None once it is printed as JSON (with --json)."""
    with _bus(args) as bus:
        found = ask(bus)
    if args.json:
        print(json.dumps([item.json() for item in found], indent=2))
        return None
    return found


def cmd_slaves(args) -> int:
    """Every slave on the bus: identity, state, mailbox, DC, process-data sizes."""
    info = _listing(args, lambda bus: bus.info())
    if info is None:
        return 0
    print(f"{'pos':>3}  {'vendor':>10}  {'product':>10}  {'revision':>10}  {'serial':>8}  {'state':<8}  {'mailbox':<8}  {'DC':<3}"
          f"  {'sync ns':>7}  {'out B':>5}  {'in B':>5}  name")
    for s in info:
        sync = "ref" if s.dc_reference else "-" if s.sync_ns is None else str(s.sync_ns)
        serial = "-" if s.serial is None else str(s.serial)
        print(f"{s.position:>3}  0x{s.vendor_id:08X}  0x{s.product_code:08X}  0x{s.revision:08X}  {serial:>8}  {s.state:<8}  "
              f"{','.join(s.mailbox) or '-':<8}  {'yes' if s.dc else 'no':<3}  {sync:>7}  {s.outputs_bytes:>5}  {s.inputs_bytes:>5}  "
              f"{s.name}")
    return 0


def cmd_pdos(args) -> int:
    """A slave's process data objects, entry by entry."""
    found = _listing(args, lambda bus: bus.pdos(args.slave))
    if found is None:
        return 0
    if not found:
        print(f"slave {args.slave}: no process data (no PDO assigned or described in its SII)")
    for p in found:
        print(f"{'RxPDO' if p.direction == 'outputs' else 'TxPDO'} 0x{p.index:04X} ({p.direction}, SM{p.sm})")
        for e in p.entries:
            print(f"  0x{e.index:04X}:{e.sub:02X}  {e.bits:>3} bit  {e.type}")
    return 0


def cmd_drives(args) -> int:
    """Every CiA 402 drive: state by name, statusword, mode, error code, position, velocity, torque."""
    from ..bus.standard.objects import error_meaning

    found = _listing(args, lambda bus: bus.drives())
    if found is None:
        return 0
    if not found:
        print("no CiA 402 drive on the bus (no slave with CoE and device type 402)")
    for d in found:
        error = f"error 0x{d.error_code:04X} ({error_meaning(d.error_code)})" if d.error_code else "no error"
        print(f"{d.position:>3}  {d.name:<24}  {d.state:<22}  0x{d.statusword:04X}  mode {d.mode} ({d.mode_name})  {error}  "
              f"q {d.position_rad:+.4f} rad  v {d.velocity_rad_s:+.4f} rad/s  tau {d.torque_nm:+.3f} N m")
    return 0


def cmd_sdo(args) -> int:
    """An SDO upload (read) or download (write) of one object."""
    from ..bus.master.sdo import parse_object, parse_value

    index, sub = parse_object(args.object)
    with _bus(args) as bus:
        if args.action == "upload":
            value = bus.upload(args.slave, index, sub, args.type)
            shown = value.hex() if isinstance(value, bytes) else value
            if args.json:
                print(json.dumps({"slave": args.slave, "index": index, "subindex": sub, "type": args.type or "bytes",
                                  "value": shown}))
            else:
                print(f"0x{value:X} ({value})" if isinstance(value, int) and not isinstance(value, bool) else shown)
            return 0
        if args.type is None:
            raise PlugworkError("sdo download: --type is needed to encode the value (u8, i16, u32, f32, str, …)")
        bus.download(args.slave, index, sub, parse_value(args.value, args.type))
    if args.json:
        print(json.dumps({"slave": args.slave, "index": index, "subindex": sub, "written": args.value}))
    return 0


def add_parsers(sub, scan_timeout) -> None:
    """The slaves and sdo commands."""
    from ..bus.master.sdo import TYPE_NAMES

    p = sub.add_parser("slaves", help="every slave on a bus: identity, AL state, mailbox protocols, DC, process-data sizes")
    p.add_argument("--bus", required=True, help="soem:IFNAME")
    scan_timeout(p)
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=cmd_slaves)

    p = sub.add_parser("pdos", help="a slave's process data objects, entry by entry (a CoE drive's assigned PDOs, else its SII's)")
    p.add_argument("--bus", required=True, help="soem:IFNAME")
    p.add_argument("--slave", required=True, type=int, help="ring position (1 = the first slave)")
    scan_timeout(p)
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=cmd_pdos)

    p = sub.add_parser("drives", help="every CiA 402 drive: state, statusword, mode, error code, position, velocity, torque")
    p.add_argument("--bus", required=True, help="soem:IFNAME")
    scan_timeout(p)
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=cmd_drives)

    p = sub.add_parser("sdo", help="read (upload) or write (download) an object of a slave's object dictionary")
    actions = p.add_subparsers(dest="action", required=True)
    for action, text in (("upload", "read an object"), ("download", "write an object")):
        a = actions.add_parser(action, help=text)
        a.add_argument("--bus", required=True, help="soem:IFNAME")
        a.add_argument("--slave", required=True, type=int, help="ring position (1 = the first slave)")
        a.add_argument("object", help="INDEX:SUBINDEX in hex, e.g. 0x6060:00")
        if action == "download":
            a.add_argument("value", help="the value, as --type reads it (hex bytes for bytes)")
        a.add_argument("--type", choices=TYPE_NAMES, help="the object's data type (upload: raw bytes without it)")
        scan_timeout(a)
        a.add_argument("--json", action="store_true")
        a.set_defaults(func=cmd_sdo)
