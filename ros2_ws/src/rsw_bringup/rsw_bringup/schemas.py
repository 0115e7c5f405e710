"""The .msg files as the one source of the recorded types: schema texts and field layouts.

`schema_text` gives the ros2msg schema with dependency definitions byte for byte as rosbag2 Jazzy
writes it into MCAP: rosbag2 (rosbag2_cpp LocalMessageDefinitionSource::get_full_text) takes the
.msg file as it is, finds field types with one regular expression, and appends every dependency
not seen before, depth first, in sorted order (a std::set), each as "\\n", a line of 80 '=',
"MSG: pkg/Type" and that type's file; the same algorithm here. `fields` gives a type's own
fields in CDR order, which the columnar reader decodes, so a field added to a .msg reaches the
recording, the reader and inspect without a second list.
"""

from __future__ import annotations

import json
import re
from collections.abc import Callable
from functools import cache
from pathlib import Path

from ament_index_python.packages import get_package_share_directory

# rosbag2_cpp's MSG_FIELD_TYPE_REGEX and PRIMITIVE_TYPES (std::regex ECMAScript: '^' is the text start).
FIELD_TYPE = re.compile(r"(?:\A|\n)\s*([a-zA-Z0-9_/]+)(?:\[[^\]]*\])?\s+")
PRIMITIVES = {"bool", "byte", "char", "float32", "float64", "int8", "uint8", "int16", "uint16",
              "int32", "uint32", "int64", "uint64", "string"}
SEPARATOR = "=" * 80


def _msg_file(type_name: str, suffix: str) -> Path:
    pkg, _, name = type_name.replace("/msg/", "/").partition("/")
    return Path(get_package_share_directory(pkg)) / "msg" / f"{name}{suffix}"


def _msg_text(type_name: str) -> str:
    return _msg_file(type_name, ".msg").read_text()


@cache
def type_hash(type_name: str) -> str:
    """The type's RIHS01 hash from the type description rosidl installed beside its .msg (what rcl reports)."""
    data = json.loads(_msg_file(type_name, ".json").read_text())
    return next(str(h["hash_string"]) for h in data["type_hashes"] if h["type_name"] == type_name)


def dependencies(text: str, package: str) -> list[str]:
    """Dependency type names of a .msg text, sorted as rosbag2's std::set orders them."""
    deps = set()
    for match in FIELD_TYPE.finditer(text):
        typ = match.group(1)
        if typ in PRIMITIVES:
            continue
        deps.add(typ if "/" in typ else f"{package}/{typ}")
    return sorted(deps)


def full_text(type_name: str, read: Callable[[str], str]) -> str:
    """rosbag2's get_full_text for a .msg type, with `read` giving each type's file text."""
    seen: set[str] = set()

    def append(name: str) -> str:
        text = read(name)
        out = text
        for dep in dependencies(text, name.partition("/")[0]):
            if dep not in seen:
                seen.add(dep)
                out += f"\n{SEPARATOR}\nMSG: {dep}\n" + append(dep)
        return out

    return append(type_name)


@cache
def schema_text(type_name: str) -> str:
    """type_name like 'rsw_msgs/msg/PlantState' -> the installed .msg text plus every dependency."""
    return full_text(type_name, _msg_text)


CDR_KINDS = {"uint64": "u64", "uint8": "u8", "bool": "bool", "float64": "f64", "float64[]": "f64[]"}
"""The field types the columnar reader decodes without rclpy, by the kind name it uses."""


@cache
def fields(type_name: str) -> tuple[tuple[str, str], ...]:
    """The type's fields after its std_msgs/Header, in CDR order, as (name, kind) with kinds of CDR_KINDS.

    Raises:
        ValueError: the .msg has a field type the columnar reader cannot decode, or no leading Header.
    """
    out: list[tuple[str, str]] = []
    for raw in _msg_text(type_name).splitlines():
        tokens = raw.split("#", 1)[0].split()
        if len(tokens) < 2 or "=" in tokens[1] or (len(tokens) > 2 and tokens[2].startswith("=")):
            continue  # blank, comment or constant
        ftype, fname = tokens[0], tokens[1]
        if not out and fname == "header" and ftype in ("std_msgs/Header", "Header"):
            out.append(("header", "header"))
            continue
        if not out:
            raise ValueError(f"{type_name}: the first field must be std_msgs/Header header, got {ftype} {fname}")
        if ftype not in CDR_KINDS:
            raise ValueError(f"{type_name}: field {fname} has type {ftype}; the reader decodes {sorted(CDR_KINDS)}")
        out.append((fname, CDR_KINDS[ftype]))
    return tuple(out[1:])
