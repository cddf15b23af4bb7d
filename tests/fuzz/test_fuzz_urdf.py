"""URDF mutations: every mutated file loads, or is refused with one FFSpaceError line naming the file."""

from __future__ import annotations

import warnings
import xml.etree.ElementTree as ET

from hypothesis import given, strategies as st

from ffspace.errors import FFSpaceError
from ffspace.model import load_servicer
import pytest as _pytest

from _fuzz import PAPER_URDF, budget, record

pytestmark = _pytest.mark.fuzz

_BASE = PAPER_URDF.read_text()
_ROOT = ET.fromstring(_BASE)
_ELEMENTS = [e for e in _ROOT.iter()]
_ATTRS = [(i, k) for i, e in enumerate(_ELEMENTS) for k in e.attrib]

_values = st.one_of(
    st.sampled_from(["nan", "inf", "-inf", "-1", "0", "1e308", "1e-320", "", " ", "abc", "1 2",
                     "1 2 3 4", "nan 1 1", "-0", "0x10", "1e999", "../../../../etc/passwd",
                     "package://../../x.stl", "file:///etc/shadow", "world", "base", "link1",
                     "shoulder", "fixed", "continuous", "floating", "planar", "prismatic",
                     "\n", "é", "a\nb"]),
    st.floats(allow_nan=True, allow_infinity=True).map(repr),
    st.text(max_size=12),
)


def _mutate(data) -> str:
    root = ET.fromstring(_BASE)
    elements = list(root.iter())
    for _ in range(data.draw(st.integers(1, 4))):
        kind = data.draw(st.sampled_from(["attr", "attr", "delete", "duplicate", "mimic", "truncate"]))
        if kind == "attr":
            i, key = data.draw(st.sampled_from(_ATTRS))
            elements[i].set(key, data.draw(_values))
        elif kind == "delete":
            parents = [(p, c) for p in root.iter() for c in p]
            parent, child = data.draw(st.sampled_from(parents))
            parent.remove(child)
            elements = list(root.iter())
        elif kind == "duplicate":
            children = list(root)
            root.append(data.draw(st.sampled_from(children)))
            elements = list(root.iter())
        elif kind == "mimic":
            joints = root.findall("joint")
            if joints:
                ET.SubElement(data.draw(st.sampled_from(joints)), "mimic", joint=data.draw(_values))
    text = ET.tostring(root, encoding="unicode")
    if data.draw(st.booleans()) and data.draw(st.booleans()):
        text = text[: data.draw(st.integers(0, len(text)))]
    return text


@budget(120)
@given(st.data())
def test_mutated_urdf_loads_or_is_refused_cleanly(tmp_path_factory, data):
    path = tmp_path_factory.mktemp("urdf") / "robot.urdf"
    path.write_text(_mutate(data), encoding="utf-8")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        try:
            load_servicer(path, yourdfpy_check=data.draw(st.booleans()))
        except FFSpaceError as exc:
            message = str(exc)
            assert str(path) in message, message
            record("urdf mutations", "clean error")
            return
    record("urdf mutations", "loaded")
