"""ros2msg schema texts with dependency definitions, as rosbag2 writes them into MCAP."""

from __future__ import annotations

import re
from functools import cache
from pathlib import Path

from ament_index_python.packages import get_package_share_directory

PRIMITIVES = {"bool", "byte", "char", "float32", "float64", "int8", "uint8", "int16", "uint16",
              "int32", "uint32", "int64", "uint64", "string", "wstring"}
SEPARATOR = "=" * 80


def _msg_text(pkg: str, name: str) -> str:
    return (Path(get_package_share_directory(pkg)) / "msg" / f"{name}.msg").read_text()


def _deps(pkg: str, text: str) -> list[tuple[str, str]]:
    out = []
    for raw in text.splitlines():
        tokens = raw.split("#", 1)[0].split()
        if len(tokens) < 2 or "=" in tokens[1] or (len(tokens) > 2 and tokens[2].startswith("=")):
            continue  # blank, comment or constant
        base = re.sub(r"(\[.*\]|<=\d+)$", "", tokens[0])
        if base in PRIMITIVES or base.startswith(("string<", "wstring<")):
            continue
        parts = base.split("/")
        out.append((parts[0], parts[-1]) if len(parts) > 1 else (pkg, base))
    return out


@cache
def schema_text(type_name: str) -> str:
    """type_name like 'rsw_msgs/msg/PlantState' -> the .msg text plus every dependency."""
    pkg, _, name = type_name.split("/")
    text = _msg_text(pkg, name)
    parts = [text.rstrip("\n")]
    seen: set[tuple[str, str]] = set()
    queue = _deps(pkg, text)
    while queue:
        dep = queue.pop(0)
        if dep in seen:
            continue
        seen.add(dep)
        dtext = _msg_text(*dep)
        parts.append(f"{SEPARATOR}\nMSG: {dep[0]}/{dep[1]}\n{dtext.rstrip(chr(10))}")
        queue.extend(_deps(dep[0], dtext))
    return "\n".join(parts) + "\n"
