"""The roles of a boom's DBC signals (attribute ``BreakerRole``), read and checked against the boom.

The roles are listed in :mod:`breaker.plants.can.database`. :func:`read_bindings` reads them,
:func:`check_bindings` checks them against the boom's joints and actuators (every one carried
once, CRC and counter shapes) and :func:`check_ranges` that each signal can carry its joint's
range, its chamber's tank-to-relief pressures and its spool's travel.
"""

from __future__ import annotations

from dataclasses import dataclass

from cantools.database.can import Database, Signal

from breaker.errors import ModelError
from breaker.model import Boom

#: Name of the signal attribute carrying the role.
ROLE_ATTRIBUTE = "BreakerRole"

_PLAIN_ROLES = frozenset(
    {
        "enable",
        "hammer",
        "valve_enabled",
        "hammer_actual",
        "valve_fault",
        "error_code",
        "device_status",
        "sync_counter",
        "counter",
        "crc",
        "nmt_state",
        "emcy_code",
        "emcy_register",
        "emcy_data",
        "nmt_command",
        "nmt_node",
        "session",
        "controller_id",
    }
)
_TARGET_ROLES = frozenset({"q", "p1", "p2", "spool", "extra"})


@dataclass(frozen=True)
class Binding:
    """One signal and what it carries.

    Attributes:
        message: The message name.
        signal: The signal name.
        role: The role (the table in :mod:`breaker.plants.can.database`).
        target: The joint, actuator or extra key, for roles that name one.
    """

    message: str
    signal: str
    role: str
    target: str | None


def raw_range(signal: Signal) -> tuple[int, int]:
    """The raw integers a signal's bits can hold."""
    if signal.is_signed:
        return -(1 << (signal.length - 1)), (1 << (signal.length - 1)) - 1
    return 0, (1 << signal.length) - 1


def physical_range(signal: Signal) -> tuple[float, float]:
    """The physical values a signal's bits can represent (lowest, highest)."""
    lo, hi = raw_range(signal)
    a = lo * signal.scale + signal.offset
    b = hi * signal.scale + signal.offset
    return (min(a, b), max(a, b))


def plausible_range(signal: Signal) -> tuple[float, float]:
    """The DBC's [minimum, maximum] of a signal, or its representable range where unset."""
    lo, hi = physical_range(signal)
    mn = lo if signal.minimum is None else float(signal.minimum)
    mx = hi if signal.maximum is None else float(signal.maximum)
    return mn, mx


def read_bindings(db: Database, path: str | None) -> list[Binding]:
    """Every signal's ``BreakerRole`` attribute as a binding.

    Raises:
        ModelError: An unknown role, or a role that needs a name without one.
    """
    out = []
    for m in db.messages:
        for s in m.signals:
            attr = s.dbc.attributes.get(ROLE_ATTRIBUTE) if s.dbc is not None else None
            text = "" if attr is None else str(attr.value)
            if not text:
                continue
            role, _, target = text.partition(":")
            where = f"message '{m.name}' signal '{s.name}'"
            if role in _TARGET_ROLES:
                if not target:
                    raise ModelError(where, text, f"role '{role}' needs a name, '{role}:<name>'", path)
                out.append(Binding(m.name, s.name, role, target))
            elif role in _PLAIN_ROLES and not target:
                out.append(Binding(m.name, s.name, role, None))
            else:
                allowed = ", ".join(sorted(_PLAIN_ROLES | {f"{r}:<name>" for r in _TARGET_ROLES}))
                raise ModelError(where, text, f"unknown {ROLE_ATTRIBUTE}; allowed: {allowed}", path)
    return out

def check_bindings(db: Database, bindings: tuple[Binding, ...], boom: Boom, path: str | None) -> None:
    """Each role carried once, every joint and actuator carried, names known, CRC and counter
    shapes right, ranges wide enough.

    Raises:
        ModelError: What is wrong, naming message and signal.
    """
    seen: dict[tuple[str, str | None], Binding] = {}
    for b in bindings:
        key = (b.role, b.target)
        unique = b.role in _TARGET_ROLES or b.role in {"sync_counter", "enable", "hammer"}
        if unique and key in seen:
            raise ModelError(
                f"message '{b.message}' signal '{b.signal}'",
                f"{b.role}:{b.target}",
                f"role already carried by message '{seen[key].message}' signal '{seen[key].signal}'",
                path,
            )
        seen[key] = b
    names = {"q": boom.joint_names, "p1": boom.actuator_names,
             "p2": boom.actuator_names, "spool": boom.actuator_names}
    for b in bindings:
        if b.role in names and b.target not in names[b.role]:
            kind = "joint" if b.role == "q" else "actuator"
            raise ModelError(
                f"message '{b.message}' signal '{b.signal}'",
                f"{b.role}:{b.target}",
                f"no {kind} of that name in boom '{boom.name}'; valid: {', '.join(names[b.role])}",
                path,
            )
    for role, valid in names.items():
        for name in valid:
            if (role, name) not in seen:
                raise ModelError("DBC", f"{role}:{name}", f"no signal has this {ROLE_ATTRIBUTE}", path)
    for role in ("sync_counter", "enable", "hammer"):
        if (role, None) not in seen:
            raise ModelError("DBC", role, f"no signal has this {ROLE_ATTRIBUTE}", path)
    check_ranges(db, bindings, boom, path)
    roles = {(b.message, b.signal): b.role for b in bindings}
    for m in db.messages:
        for s in m.signals:
            srole = roles.get((m.name, s.name))
            if srole == "crc" and not (s.length == 8 and s.start % 8 == 0 and not s.is_signed):
                raise ModelError(f"message '{m.name}' signal '{s.name}'", f"{s.start}|{s.length}",
                                 "a crc signal must be one whole unsigned byte", path)
            if srole == "counter" and (s.length != 4 or s.is_signed):
                raise ModelError(f"message '{m.name}' signal '{s.name}'", f"{s.start}|{s.length}",
                                 "a counter signal must be 4 unsigned bits", path)

def check_ranges(db: Database, bindings: tuple[Binding, ...], boom: Boom, path: str | None) -> None:
    """Every joint's range, every chamber's pressure range and the spool's travel fit the
    signal carrying it (both what its bits can hold and the plausible minimum/maximum)."""
    needed: dict[tuple[str, str], tuple[float, float, str]] = {}
    for j, name in enumerate(boom.joint_names):
        needed[("q", name)] = (float(boom.q_lower[j]), float(boom.q_upper[j]), f"joint '{name}' range (rad)")
    try:
        hyd = boom.hydraulics
    except ModelError:  # a boom without hydraulics: only the joints are checked here
        hyd = None
    for name in boom.actuator_names:
        needed[("spool", name)] = (-1.0, 1.0, f"actuator '{name}' spool travel")
        if hyd is not None:
            for role in ("p1", "p2"):
                needed[(role, name)] = (
                    hyd.tank_pressure, hyd.relief_pressure, f"actuator '{name}' pressure range tank..relief (Pa)"
                )
    for b in bindings:
        need = needed.get((b.role, str(b.target)))
        if need is None:
            continue
        sig = db.get_message_by_name(b.message).get_signal_by_name(b.signal)
        rep, plaus = physical_range(sig), plausible_range(sig)
        lo, hi = max(rep[0], plaus[0]), min(rep[1], plaus[1])
        tol = 1e-9 * max(1.0, abs(need[0]), abs(need[1])) + abs(float(sig.scale))
        if need[0] < lo - tol or need[1] > hi + tol:
            raise ModelError(
                f"message '{b.message}' signal '{b.signal}'",
                f"[{lo:.6g}, {hi:.6g}]",
                f"cannot carry the {need[2]} [{need[0]:.6g}, {need[1]:.6g}]: widen the signal "
                "(offset, scale, minimum/maximum) or narrow the limit",
                path,
            )
