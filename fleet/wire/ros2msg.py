"""ROS 2 message definitions for the recording's ros2msg schemas (pure text, no ROS import).

A channel of a ROS 2 world's traffic is written as ROS 2 records it (rosbag2's MCAP storage):
schema encoding ``ros2msg``, the schema's data the type's .msg text followed by each type it
uses, every one headed by a line of 80 '=' and ``MSG: pkg/Type``; message encoding ``cdr``,
the bytes as they crossed DDS. Foxglove's ROS 2 decoders and the rosbag2-family readers
decode them from that alone. The .msg files come from the ROS 2 install (the [ros2] extra puts
them under <prefix>/share/<pkg>/msg/).
"""

from __future__ import annotations

import os
import re
import sys
from functools import lru_cache
from pathlib import Path

PRIMITIVES = {"bool", "byte", "char", "float32", "float64", "int8", "uint8", "int16", "uint16", "int32", "uint32",
              "int64", "uint64", "string", "wstring"}
SEPARATOR = "=" * 80


def _share_dirs() -> list[Path]:
    dirs = [Path(sys.prefix) / "share"]
    for prefix in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep):
        if prefix:
            dirs.append(Path(prefix) / "share")
    return dirs


@lru_cache(maxsize=None)
def msg_text(type_name: str) -> str:
    """The .msg text of pkg/msg/Type (FileNotFoundError when no ROS 2 install has it)."""
    pkg, _, name = type_name.split("/")
    for share in _share_dirs():
        f = share / pkg / "msg" / f"{name}.msg"
        if f.is_file():
            return f.read_text()
    raise FileNotFoundError(f"no definition of {type_name} under {[str(d) for d in _share_dirs()]}")


def _used_types(type_name: str, text: str) -> list[str]:
    pkg = type_name.split("/")[0]
    out = []
    for line in text.splitlines():
        line = line.split("#", 1)[0].strip()
        if not line or "=" in line.split()[0]:
            continue
        field_type = re.sub(r"\[.*?\]$", "", line.split()[0])
        field_type = re.sub(r"<=\d+$", "", field_type)
        if field_type in PRIMITIVES or field_type.startswith(("string<", "wstring<")):
            continue
        if field_type == "Header":
            field_type = "std_msgs/Header"
        parts = field_type.split("/")
        full = f"{parts[0]}/msg/{parts[1]}" if len(parts) == 2 else f"{pkg}/msg/{parts[0]}"
        if len(parts) == 3:
            full = field_type
        if len(line.split()) >= 2 and "=" in " ".join(line.split()[1:2]):
            continue  # a constant
        out.append(full)
    return out


@lru_cache(maxsize=None)
def definition(type_name: str) -> str:
    """The ros2msg schema text of pkg/msg/Type with every type it uses, depth first, each once."""
    text = msg_text(type_name)
    seen = {type_name}
    parts = [text.rstrip("\n")]
    stack = list(reversed(_used_types(type_name, text)))
    while stack:
        t = stack.pop()
        if t in seen:
            continue
        seen.add(t)
        sub = msg_text(t)
        pkg, _, name = t.split("/")
        parts.append(f"{SEPARATOR}\nMSG: {pkg}/{name}\n{sub.rstrip(chr(10))}")
        stack.extend(reversed(_used_types(t, sub)))
    return "\n".join(parts) + "\n"
