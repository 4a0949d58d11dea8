"""Full message definitions in rosbag2's ``ros2msg`` form, read from the installed packages.

A bag must be decodable by readers that do not have our packages installed (rosbags, Foxglove,
mcap_ros2), so each schema carries the complete definition the way rosbag2 writes it: the root
type's ``.msg`` text verbatim, then every type it uses, depth first with each level's types in
sorted order and each type once, as a line of 80 ``=``, a line ``MSG: pkg/Type`` and that type's
``.msg`` text. The RIHS01 type hash for the channel metadata comes from the package's ``.json``.
"""

from __future__ import annotations

import functools
import importlib.util
import json
import os
import sys
from pathlib import Path

from fwgp_ros.bag.errors import UnknownTypeError

SEPARATOR = "=" * 80
PRIMITIVES = frozenset({
    "bool", "byte", "char", "float32", "float64", "int8", "uint8", "int16", "uint16",
    "int32", "uint32", "int64", "uint64", "string", "wstring",
})


def split_type(type_name: str) -> tuple[str, str]:
    """(package, Type) of ``pkg/msg/Type`` or ``pkg/Type``; UnknownTypeError otherwise."""
    parts = type_name.split("/")
    if len(parts) == 3 and parts[1] == "msg" and all(parts):
        return parts[0], parts[2]
    if len(parts) == 2 and all(parts):
        return parts[0], parts[1]
    raise UnknownTypeError(f"{type_name!r} is not a message type name like 'pkg/msg/Type'")


def _share_dirs(package: str) -> list[Path]:
    """Where ``share/<package>`` may be: the ament prefixes, then the prefix the package's Python
    module is installed under (the PyPI wheels set no AMENT_PREFIX_PATH), then sys.prefix."""
    prefixes = [Path(p) for p in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep) if p]
    try:
        spec = importlib.util.find_spec(package)
    except (ImportError, ValueError):
        spec = None
    if spec is not None and spec.origin:
        # <prefix>/lib/pythonX.Y/site-packages/<package>/__init__.py
        prefixes.append(Path(spec.origin).resolve().parents[4])
    prefixes.append(Path(sys.prefix))
    return [prefix / "share" / package for prefix in prefixes]


def _interface_file(package: str, name: str, suffix: str) -> Path:
    for share in _share_dirs(package):
        path = share / "msg" / f"{name}{suffix}"
        if path.is_file():
            return path
    raise UnknownTypeError(f"no definition of {package}/msg/{name} installed ({name}{suffix} "
                           f"not found under share/{package}/msg)")


@functools.cache
def msg_text(package: str, name: str) -> str:
    """The ``.msg`` file of ``package/name``, verbatim."""
    return _interface_file(package, name, ".msg").read_text()


def dependencies(text: str, package: str) -> list[str]:
    """The non-primitive field types ``text`` uses, as sorted ``pkg/Type`` names."""
    found: set[str] = set()
    for line in text.splitlines():
        tokens = line.split("#", 1)[0].split()
        if len(tokens) < 2:
            continue
        base = tokens[0].split("[", 1)[0].split("<=", 1)[0]
        if base in PRIMITIVES:
            continue
        found.add(base if "/" in base else f"{package}/{base}")
    return sorted(found)


@functools.cache
def full_definition(type_name: str) -> str:
    """The complete ``ros2msg`` definition of ``type_name`` with all the types it uses."""
    seen: set[str] = set()

    def expand(package: str, name: str) -> str:
        text = msg_text(package, name)
        out = text
        for dep in dependencies(text, package):
            if dep not in seen:
                seen.add(dep)
                out += f"\n{SEPARATOR}\nMSG: {dep}\n" + expand(*split_type(dep))
        return out

    return expand(*split_type(type_name))


@functools.cache
def type_hash(type_name: str) -> str:
    """The RIHS01 hash of ``type_name`` from its package's type description ("" if absent)."""
    package, name = split_type(type_name)
    try:
        path = _interface_file(package, name, ".json")
        hashes = json.loads(path.read_text())["type_hashes"]
    except (UnknownTypeError, OSError, ValueError, KeyError, TypeError):
        return ""
    wanted = f"{package}/msg/{name}"
    return next((h["hash_string"] for h in hashes if h.get("type_name") == wanted), "")


def normalized(type_name: str) -> str:
    """``pkg/msg/Type`` for either spelling."""
    package, name = split_type(type_name)
    return f"{package}/msg/{name}"
