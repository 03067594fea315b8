"""`breaker check` on mutated copies of the shipped booms: every mutation gives the project's own
exception in one line naming the element, or passes; never a traceback, never a parser's
multi-line complaint on stderr (urdfdom prints one and carries on with a default).

Mutations as a boom maker's slips: a number made non-finite, absurd or text, an attribute or an
element deleted, an element given twice, a reference to a name that does not exist, a length
scaled a thousand times; drawn by hypothesis over every element of the file, plus the cases
found that way, named.
"""

from __future__ import annotations

import copy
import shutil
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import breaker
from breaker.errors import BreakerError
from breaker.model.xml_reader import NAMESPACE
from breaker.runs.audit import audit
from tests.conftest import BOOMS, urdf_file

ET.register_namespace("breaker", NAMESPACE)

#: Elements no layer reads (looks only): a change there may pass.
_LOOKS = ("material", "color", "texture")

_OPS = ("nan", "inf", "-inf", "abc", "", "x1000", "x0.001", "neg", "zero", "delattr", "delelem", "dup", "ref")


def _mutate(root: ET.Element, index: int, op: str, pick: int) -> str:
    """Apply ``op`` to the ``index``-th element (document order, the root excluded); describe it."""
    elements = [e for e in root.iter() if e is not root and e.tag not in _LOOKS]
    el = elements[index % len(elements)]
    parent = next(p for p in root.iter() if el in list(p))
    attrs = sorted(el.attrib)
    tag = el.tag.replace(f"{{{NAMESPACE}}}", "breaker:")
    if op in ("delelem", "dup") or not attrs:
        if op == "dup":
            parent.insert(list(parent).index(el), copy.deepcopy(el))
            return f"<{tag}> twice"
        parent.remove(el)
        return f"<{tag}> deleted"
    attr = attrs[pick % len(attrs)]
    raw = el.attrib[attr]
    if op == "delattr":
        del el.attrib[attr]
        return f"<{tag}> {attr} deleted"
    if op == "ref":
        el.attrib[attr] = "no_such_name"
        return f"<{tag}> {attr}='no_such_name'"
    parts = raw.split()

    def change(p: str) -> str:
        try:
            x = float(p)
        except ValueError:
            return "abc" if op != "abc" else "1"
        return {"x1000": repr(1000 * x), "x0.001": repr(0.001 * x), "neg": repr(-x), "zero": "0"}.get(op, op)

    k = pick % max(1, len(parts))
    el.attrib[attr] = " ".join(change(p) if i == k else p for i, p in enumerate(parts)) if parts else change("1")
    return f"<{tag}> {attr}: {raw!r} -> {el.attrib[attr]!r}"


def _copy_dir(name: str, tmp: Path) -> None:
    for f in urdf_file(name).parent.iterdir():
        if f.suffix in (".dbc", ".eds"):
            shutil.copy(f, tmp)


def _check(path: Path, capfd: pytest.CaptureFixture[str], what: str) -> str | None:
    """Load and audit; the error's text (one line) or None when it passes."""
    capfd.readouterr()
    try:
        audit(breaker.Boom.from_urdf(str(path)))
        result = None
    except BreakerError as err:
        result = str(err)
        assert "\n" not in result, f"{what}: a multi-line error: {result!r}"
    out = capfd.readouterr()
    assert not out.err.strip(), f"{what}: the parser printed on stderr: {out.err[:300]!r}"
    return result


@pytest.mark.parametrize("name", BOOMS)
@settings(max_examples=8, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(index=st.integers(0, 10_000), op=st.sampled_from(_OPS), pick=st.integers(0, 10))
def test_a_mutated_boom_is_refused_in_one_line_or_passes(
    name: str, index: int, op: str, pick: int, tmp_path_factory: pytest.TempPathFactory, capfd: pytest.CaptureFixture[str]
) -> None:
    tmp = tmp_path_factory.mktemp("mut")
    _copy_dir(name, tmp)
    tree = ET.parse(urdf_file(name))
    what = _mutate(tree.getroot(), index, op, pick)
    path = tmp / f"{name}.urdf"
    tree.write(path)
    _check(path, capfd, f"{name}: {what}")


#: Mutations that must be refused (found by the search above and by hand), each with the words
#: the one line must hold.
REFUSED = {
    "joint origin not numbers": ('<origin xyz="0 0 0.6" rpy="0 0 0"/>', '<origin xyz="0 abc 0.6" rpy="0 0 0"/>', "three finite numbers"),
    "inertia missing a product": ('ixy="0"', "", "missing"),
    "two inertials": ("<inertial>", "<inertial><mass value=\"1\"/><inertia ixx=\"1\" iyy=\"1\" izz=\"1\" ixy=\"0\" ixz=\"0\" iyz=\"0\"/></inertial><inertial>", "more than once"),
    "two strokes": ('<breaker:stroke min="1.30" max="2.10"/>', '<breaker:stroke min="1.30" max="2.10"/><breaker:stroke min="1.30" max="2.10"/>', "more than once"),
    "stroke in millimetres": ('<breaker:stroke min="1.30" max="2.10"/>', '<breaker:stroke min="1.30" max="2100"/>', "implausible"),
    "shape of 200 m": ('<box size="0.35 0.3 2.8"/>', '<box size="0.35 300 2.8"/>', "implausibly large"),
    "empty geometry": ('<geometry><box size="0.35 0.3 2.8"/></geometry>', "<geometry></geometry>", "exactly one shape"),
    "gain a thousand times the design": ('gain="', 'gain="1000', "gain margin"),
    "leakage in l/min/bar": ('leakage="1e-13"', 'leakage="1e-9"', "leakage"),
    "joint velocity a thousand times too small": ('velocity="0.2"', 'velocity="0.0002"', "slowest posture"),
}


@pytest.mark.parametrize("case", sorted(REFUSED))
def test_named_bad_inputs_are_refused_in_one_line(case: str, tmp_path: Path, capfd: pytest.CaptureFixture[str]) -> None:
    old, new, words = REFUSED[case]
    name = "x88_540r"
    text = urdf_file(name).read_text()
    if old not in text:
        pytest.fail(f"{case}: {old!r} not in {name}")
    if old == 'gain="':  # the first actuator's gain, made 1000 x (digits typed twice)
        i = text.index('<breaker:position_control gain="') + len('<breaker:position_control gain="')
        text = text[:i] + "1000" + text[i:]
    else:
        text = text.replace(old, new, 1)
    _copy_dir(name, tmp_path)
    path = tmp_path / f"{name}.urdf"
    path.write_text(text)
    err = _check(path, capfd, case)
    assert err is not None, f"{case}: passed"
    assert words in err
