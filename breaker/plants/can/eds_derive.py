"""Derive a device's EDS from its DBC messages and a template EDS of the same device family.

The shared EDS files (``urdf/breaker_valve.eds``, ``urdf/breaker_analog.eds``) map the shared
DBC's messages. A boom with its own DBC (five spools, a fourth pressure frame, other widths) has
the same device family with other PDOs; :func:`derive_eds` writes its EDS without hand work:

- every object of the template is kept (identity, heartbeat, EMCY, SYNC, the own objects),
  except the PDOs, which are rebuilt from the DBC messages the node sends (TPDOs) and receives
  (RPDOs), in frame order, gaps filled with 1-bit dummies (CiA 301 Dummy0001);
- each DBC signal is mapped to the object its ``BreakerRole`` kind maps to in the template
  (``spool:*`` -> 2200h, ``p1:*``/``p2:*`` -> 2410h, ``counter`` -> 2100h sub 2, ...), looked
  up first in the template message of the same name, then by direction; arrays are resized to
  the boom's element count; roles the template lacks take the objects of :data:`NEW_ARRAYS`;
- the resolution objects (:data:`~breaker.plants.can.eds.SCALINGS`) get the DBC's scales and
  offsets (a spool actual resolution other than the set-points' gets its own 2301h);
- own objects no PDO maps any more are dropped (an enable handshake the boom has not).

``python -m breaker.plants.can.eds_derive urdf/eds_derived.toml`` writes every file the table
lists (DBC, node, template, output, product code); a test checks the shipped files equal it.
"""

from __future__ import annotations

import argparse
import configparser
import io
import sys
import tomllib
from collections.abc import Iterator
from pathlib import Path

import cantools
from cantools.database.can import Database, Message, Signal

from breaker.errors import ModelError
from breaker.plants.can.eds import SCALINGS, resolution_value

#: Objects for roles the template has no object for: role kind -> (array index, element
#: name, CANopen data type, (resolution index, name), (zero index, name)).
NEW_ARRAYS: dict[str, tuple[int, str, int, tuple[int, str], tuple[int, str]]] = {
    "q": (0x2430, "Angle input", 0x7, (0x2431, "Angle counts per revolution"), (0x2432, "Angle at count 0 (rad)")),
}
#: Spool actual positions at another resolution than the set-points: their own object.
SPOOL_ACTUAL_RESOLUTION = (0x2301, "Spool actual counts per full travel")
_FALLBACK = {SPOOL_ACTUAL_RESOLUTION[0]: 0x2300}
_KEYS = ("ParameterName", "ObjectType", "DataType", "AccessType", "DefaultValue", "PDOMapping")


def _kind(role: str) -> str:
    """``spool:lift`` -> ``spool``, ``p2:lift`` -> ``p``, ``extra:spool_lift`` -> ``extra:spool``."""
    if role.startswith("extra:spool_"):
        return "extra:spool"
    head = role.split(":", 1)[0]
    if ":" in role and head in ("p1", "p2"):
        return "p"
    return head if ":" in role and head != "extra" else role


def _role(sig: Signal) -> str:
    attr = sig.dbc.attributes.get("BreakerRole") if sig.dbc is not None else None
    return str(attr.value) if attr is not None else sig.name


def _read(text: str) -> configparser.ConfigParser:
    cp = configparser.ConfigParser(interpolation=None)
    cp.optionxform = str  # type: ignore[assignment,method-assign]
    cp.read_string(text)
    return cp


def _int(text: str, node_id: int = 0) -> int:
    text = text.strip()
    if "$NODEID" in text:
        return node_id + int(text.replace("$NODEID", "").replace("+", ""), 0)
    return int(text, 0)


def _pdos(db: Database, node: str, node_id: int) -> Iterator[tuple[int, Message]]:
    """(communication index, message) of every PDO of ``node`` by the CiA 301 COB-ID rule."""
    for m in sorted(db.messages, key=lambda x: x.frame_id):
        rel = m.frame_id - node_id
        if node in m.senders and rel in (0x180, 0x280, 0x380, 0x480):
            yield 0x1800 + (rel - 0x180) // 0x100, m
        elif node not in m.senders and rel in (0x200, 0x300, 0x400, 0x500) and any(node in s.receivers for s in m.signals):
            yield 0x1400 + (rel - 0x200) // 0x100, m


def _template_roles(cp: configparser.ConfigParser, tdb: Database, node: str, node_id: int) -> tuple[dict[tuple[str, str], tuple[int, int]], dict[tuple[bool, str], tuple[int, int]]]:
    """Where the template maps each role: by (message, role) and by (receive?, kind)."""
    by_msg: dict[tuple[str, str], tuple[int, int]] = {}
    by_kind: dict[tuple[bool, str], tuple[int, int]] = {}
    for comm, m in _pdos(tdb, node, node_id):
        mapping = f"{comm + 0x200:04X}"
        signals = {s.start: s for s in m.signals}
        start = 0
        for k in range(1, _int(cp[f"{mapping}sub0"]["DefaultValue"]) + 1):
            raw = _int(cp[f"{mapping}sub{k:X}"]["DefaultValue"])
            if raw >> 16 >= 0x20:
                s = signals[start]
                by_msg[(m.name, _role(s))] = (raw >> 16, (raw >> 8) & 0xFF)
                by_kind.setdefault((comm < 0x1800, _kind(_role(s))), (raw >> 16, (raw >> 8) & 0xFF))
            start += raw & 0xFF
    return by_msg, by_kind


def _load(path: Path) -> Database:
    db = cantools.database.load_file(str(path))
    if not isinstance(db, Database):
        raise ModelError("DBC", str(path), "a CAN database", str(path))
    return db


def _index(section: str) -> int:
    """The object index of an EDS section (``"1A00sub3"`` -> 0x1A00), -1 for the info sections."""
    try:
        return int(section[:4], 16)
    except ValueError:
        return -1


def _section(name: str, kind: int, data_type: int, access: str, default: str, mappable: bool) -> dict[str, str]:
    return dict(zip(_KEYS, (name, f"0x{kind:X}", f"0x{data_type:04X}", access, default, "1" if mappable else "0"), strict=True))


def derive_eds(dbc: Path, node: str, template: Path, template_dbc: Path, product: int) -> str:
    """The EDS text of DBC node ``node`` derived from ``template`` (which maps ``template_dbc``).

    Args:
        dbc: The boom's DBC.
        node: The DBC node (e.g. ``"ValveNode"``).
        template: The shared EDS of the same device family.
        template_dbc: The DBC the template's PDOs map.
        product: The product code (1018h sub 2) of the derived device.

    Raises:
        ModelError: A signal's role has no object in the template nor in :data:`NEW_ARRAYS`.
    """
    db, tdb = _load(dbc), _load(template_dbc)
    node_id = int(db.get_node_by_name(node).dbc.attributes["NodeId"].value)
    text = template.read_text()
    cp = _read(text)
    by_msg, by_kind = _template_roles(cp, tdb, node, node_id)
    sections: dict[str, dict[str, str]] = {s: dict(cp[s]) for s in cp.sections()}
    pdo_sections = [s for s in sections if 0x1400 <= _index(s) < 0x1C00]
    comm_style = {k: dict(sections[k]) for k in ("1800", "1800sub0", "1800sub1", "1800sub2", "1A00", "1A00sub1")}
    for name in pdo_sections:
        del sections[name]
    # ---- map every PDO of the boom's DBC
    counts: dict[int, int] = {}
    mapped: set[int] = set()
    new_pdos: list[tuple[int, Message, list[int]]] = []
    period = tdb.get_message_by_name("SYNC").cycle_time or 10
    scales: dict[int, tuple[float, float]] = {}
    for comm, m in _pdos(db, node, node_id):
        entries: list[int] = []
        start = 0
        for s in sorted(m.signals, key=lambda x: x.start):
            entries += [0x00010001] * (s.start - start)
            role, receive = _role(s), comm < 0x1800
            where = by_msg.get((m.name, role)) or by_kind.get((receive, _kind(role)))
            new = NEW_ARRAYS.get(_kind(role))
            if where is None and new is None:
                raise ModelError(f"DBC {dbc.name}, {m.name}.{s.name}", role, f"a role the template {template.name} maps", str(dbc))
            index = where[0] if where is not None else new[0]  # type: ignore[index]
            obj = sections.get(f"{index:04X}")
            if obj is None or obj["ObjectType"] == "0x8":  # an array: the next element
                counts[index] = counts.get(index, 0) + 1
                sub = counts[index]
            else:
                sub = where[1] if where is not None else 0
            entries.append((index << 16) | (sub << 8) | s.length)
            mapped.add(index)
            scales.setdefault(index, (float(s.scale), float(s.offset)))
            start = s.start + s.length
        new_pdos.append((comm, m, entries))
    # ---- resize the arrays, add the new ones, drop own objects nothing maps
    for index, n in counts.items():
        key = f"{index:04X}"
        if key in sections:
            first = dict(sections[f"{key}sub1"])
            kept = {k: sec for k in range(1, 256) if (sec := sections.pop(f"{key}sub{k:X}", None)) is not None}
        else:
            kind = next(k for k, v in NEW_ARRAYS.items() if v[0] == index)
            _, elem, dtype, (ri, rname), (zi, zname) = NEW_ARRAYS[kind]
            sections[key] = {"ParameterName": f"{elem}s (counts)", "ObjectType": "0x8", "SubNumber": "0"}
            sections[f"{key}sub0"] = _section("Highest sub-index supported", 7, 5, "ro", "0", False)
            first, kept = _section(f"{elem} 1", 7, dtype, "ro", "0", True), {}
            sections[f"{ri:04X}"] = _section(rname, 7, 7, "rw", "0", False)
            sections[f"{zi:04X}"] = _section(zname, 7, 8, "rw", "0.0", False)
        sections[key]["SubNumber"] = str(n + 1)
        sections[f"{key}sub0"]["DefaultValue"] = str(n)
        for k in range(1, n + 1):  # the template's elements, more named after its first
            sections[f"{key}sub{k:X}"] = kept.get(k) or {**first, "ParameterName": first["ParameterName"].rsplit(" ", 1)[0] + f" {k}"}
    if 0x2200 in scales and 0x2210 in scales and scales[0x2200][0] != scales[0x2210][0]:
        sections[f"{SPOOL_ACTUAL_RESOLUTION[0]:04X}"] = _section(SPOOL_ACTUAL_RESOLUTION[1], 7, 6, "rw", "0", False)
    for key in [name for name in sections if len(name) == 4 and name.startswith("2")]:
        mappable = any(v.get("PDOMapping") == "1" for name, v in sections.items() if name.startswith(key))
        if mappable and int(key, 16) not in mapped:
            for name in [name for name in sections if name.startswith(key)]:
                del sections[name]
    # ---- the resolution objects from the DBC's scales
    for mapped_index, sc in scales.items():
        if mapped_index not in SCALINGS:
            continue
        res, kind, zero, factor = SCALINGS[mapped_index]
        key = f"{res:04X}" if f"{res:04X}" in sections else f"{_FALLBACK.get(res, res):04X}"
        if key in sections:
            sections[key]["DefaultValue"] = str(round(resolution_value(kind, sc[0], factor)))
        if zero is not None and f"{zero:04X}" in sections:
            z = sections[f"{zero:04X}"]
            z["DefaultValue"] = repr(sc[1] / factor) if z["DataType"] == "0x0008" else str(round(sc[1] / factor))
    # ---- the PDOs
    pdo: dict[str, dict[str, str]] = {}
    for comm, m, _ in new_pdos:
        receive, n = comm < 0x1800, comm % 0x100 + 1
        word = "Receive" if receive else "Transmit"
        base = 0x200 if receive else 0x180
        ttype = 255 if not m.cycle_time else round(m.cycle_time / period)
        pdo[f"{comm:04X}"] = {**comm_style["1800"], "ParameterName": f"{word} PDO {n} communication parameter"}
        pdo[f"{comm:04X}sub0"] = dict(comm_style["1800sub0"])
        pdo[f"{comm:04X}sub1"] = {**comm_style["1800sub1"], "DefaultValue": f"$NODEID+0x{base + 0x100 * (n - 1):X}"}
        pdo[f"{comm:04X}sub2"] = {**comm_style["1800sub2"], "DefaultValue": str(ttype)}
    for comm, _m, entries in new_pdos:
        receive, n, mp = comm < 0x1800, comm % 0x100 + 1, comm + 0x200
        word = "Receive" if receive else "Transmit"
        pdo[f"{mp:04X}"] = {**comm_style["1A00"], "ParameterName": f"{word} PDO {n} mapping parameter", "SubNumber": str(len(entries) + 1)}
        pdo[f"{mp:04X}sub0"] = {**_section("Number of mapped objects", 7, 5, "rw", str(len(entries)), False)}
        for k, e in enumerate(entries, 1):
            pdo[f"{mp:04X}sub{k:X}"] = {**comm_style["1A00sub1"], "ParameterName": f"Mapped object {k}", "DefaultValue": f"0x{e:08X}"}
    return _write(sections, pdo, text, dbc, node, template, product)


def _write(sections: dict[str, dict[str, str]], pdo: dict[str, dict[str, str]], text: str, dbc: Path, node: str,
           template: Path, product: int) -> str:
    out_name = f"{dbc.stem}_{template.stem.removeprefix('breaker_')}.eds"
    rx = sorted(k for k in pdo if len(k) == 4 and 0x1400 <= _index(k) < 0x1600)
    tx = sorted(k for k in pdo if len(k) == 4 and 0x1800 <= _index(k) < 0x1A00)
    maps = sorted(f"{_index(k) + 0x200:04X}" for k in rx + tx)
    optional = [k for k in sections["OptionalObjects"].values()][1:]
    optional = [v for v in optional if not 0x1400 <= int(v, 16) < 0x1C00] + [f"0x{k}" for k in rx + tx + maps]
    sections["OptionalObjects"] = {"SupportedObjects": str(len(optional)), **{str(i): v for i, v in enumerate(optional, 1)}}
    own = sorted(k for k in sections if len(k) == 4 and k[0] in "2345" and k.isalnum())
    sections["ManufacturerObjects"] = {"SupportedObjects": str(len(own)), **{str(i): f"0x{k}" for i, k in enumerate(own, 1)}}
    sections["FileInfo"] = {**sections["FileInfo"], "FileName": out_name,
                            "Description": f"{sections['FileInfo']['Description']} ({dbc.stem})"}
    sections["DeviceInfo"] = {**sections["DeviceInfo"], "ProductName": f"{sections['DeviceInfo']['ProductName']} ({dbc.stem})",
                              "ProductNumber": f"0x{product:08X}", "NrOfRXPDO": str(len(rx)), "NrOfTXPDO": str(len(tx))}
    sections["1018sub2"] = {**sections["1018sub2"], "DefaultValue": f"0x{product:08X}"}
    comment = text.splitlines()[0]
    buf = io.StringIO()
    buf.write(f"; {node} of {dbc.name}: derived from {template.name} by breaker.plants.can.eds_derive (do not edit)\n")
    buf.write(comment + "\n")
    head = ["FileInfo", "DeviceInfo", "DummyUsage", "MandatoryObjects"]
    order = head + [k for k in sections if k[:4] in ("1000", "1001", "1018")]
    order += ["OptionalObjects"] + [k for k in sections if k[:4].isalnum() and k[0] == "1" and k not in order]
    body = [k for k in pdo if k[:2] in ("14", "18")] + [k for k in pdo if k[:2] in ("16", "1A")]
    rest = ["ManufacturerObjects", *sorted((k for k in sections if k not in order and k != "ManufacturerObjects"),
                                           key=lambda k: (k[:4], int(k[7:], 16) if "sub" in k else -1))]
    all_sections = {**sections, **pdo}
    for k in order + body + rest:
        if k in all_sections:
            buf.write(f"[{k}]\n" + "".join(f"{a}={b}\n" for a, b in all_sections[k].items()) + "\n")
    return buf.getvalue()


def shipped(table: Path) -> list[tuple[Path, str]]:
    """Every derived EDS the table lists: (output path, its text)."""
    root = table.parent
    spec = tomllib.loads(table.read_text())
    out = []
    for e in spec["eds"]:
        text = derive_eds(root / e["dbc"], e["node"], root / e["template"], root / spec["template_dbc"], int(e["product"]))
        name = _read(text)["FileInfo"]["FileName"]
        out.append((root / name, text))
    return out


def main(argv: list[str] | None = None) -> int:
    """Write the derived EDS files a table lists (``python -m breaker.plants.can.eds_derive TABLE``)."""
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0] if __doc__ else None)
    p.add_argument("table", type=Path)
    p.add_argument("--check", action="store_true", help="only compare with the files on disk")
    a = p.parse_args(argv)
    stale = []
    for path, text in shipped(a.table):
        if a.check:
            if not path.exists() or path.read_text() != text:
                stale.append(path.name)
        else:
            path.write_text(text, newline="\r\n")  # DOS lines, as the shared EDS files
    if stale:
        print(f"error: derived EDS files differ from their derivation: {', '.join(stale)}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
