"""ROS 2 message definitions as rosbag2 stores them in MCAP, read from the installed interfaces.

The ROS wheels (and a sourced ROS install) put ``share/<pkg>/msg/<Type>.msg`` under
``sys.prefix`` or an ``AMENT_PREFIX_PATH`` entry: the verbatim text, comments included, which
the rosbags typestore does not keep (its type hashes are used as they are, in cdr.py). rosbag2_storage_mcap writes the schema of a topic as the root
``.msg`` text followed by every dependency (sorted, depth-first, each once) after a delimiter
``"\\n" + "=" * 80 + "\\nMSG: pkg/Type\\n"``; this module rebuilds exactly that text.
"""
from __future__ import annotations

import functools
import os
import re
import sys
from pathlib import Path

from skate_ros.core.errors import FormatError

DELIMITER = '=' * 80

# Field types that are not messages (rosidl primitives); anything else is a dependency.
PRIMITIVES = frozenset({
    'bool', 'byte', 'char', 'float32', 'float64', 'int8', 'uint8', 'int16', 'uint16',
    'int32', 'uint32', 'int64', 'uint64', 'string', 'wstring',
})

# Same rule as rosbag2's dependency parser: a line starting with a type token followed by an
# optional array suffix and whitespace. Bounded strings (``string<=5``) never match; they are
# primitives anyway. Comment lines start with '#' and never match.
_FIELD_TYPE = re.compile(r'(?:^|\n)\s*([a-zA-Z0-9_/]+)(?:\[[^\]]*\])?\s+')


def split_type(msg_type: str) -> tuple[str, str]:
    """``pkg/msg/Type`` or ``pkg/Type`` -> (``pkg``, ``Type``).

    Raises:
        FormatError: the name has neither form.
    """
    parts = msg_type.split('/')
    if len(parts) == 3 and parts[1] == 'msg' and all(parts):
        return parts[0], parts[2]
    if len(parts) == 2 and all(parts):
        return parts[0], parts[1]
    raise FormatError(f'message type {msg_type!r} is not of the form pkg/msg/Type')


def full_name(msg_type: str) -> str:
    """Normalise to the ``pkg/msg/Type`` form used for schema and topic type names."""
    pkg, name = split_type(msg_type)
    return f'{pkg}/msg/{name}'


def share_dirs() -> list[Path]:
    """Where interface files are looked for: ``sys.prefix`` then each AMENT_PREFIX_PATH entry."""
    prefixes = [sys.prefix, *os.environ.get('AMENT_PREFIX_PATH', '').split(os.pathsep)]
    out: list[Path] = []
    for prefix in prefixes:
        share = Path(prefix) / 'share'
        if prefix and share.is_dir() and share not in out:
            out.append(share)
    return out


def interface_file(msg_type: str, suffix: str) -> Path:
    """Path of ``share/<pkg>/msg/<Type><suffix>`` for ``msg_type``.

    Raises:
        FormatError: no installed package holds the file.
    """
    pkg, name = split_type(msg_type)
    dirs = share_dirs()
    for share in dirs:
        path = share / pkg / 'msg' / f'{name}{suffix}'
        if path.is_file():
            return path
    raise FormatError(f'no {pkg}/msg/{name}{suffix} under {[str(d) for d in dirs]} '
                      '(is the message package installed and AMENT_PREFIX_PATH set?)')


@functools.lru_cache(maxsize=None)
def msg_text(msg_type: str) -> str:
    """The installed ``.msg`` file of ``msg_type``, verbatim (comments included)."""
    return interface_file(msg_type, '.msg').read_text(encoding='utf-8')


def dependencies(msg_type: str, text: str | None = None) -> list[str]:
    """Direct message dependencies of ``msg_type`` as sorted ``pkg/Type`` names."""
    pkg, _ = split_type(msg_type)
    text = msg_text(msg_type) if text is None else text
    deps = set()
    for match in _FIELD_TYPE.finditer(text):
        token = match.group(1)
        if token in PRIMITIVES:
            continue
        if '/' in token:
            dep_pkg, dep_name = split_type(token)
            deps.add(f'{dep_pkg}/{dep_name}')
        else:
            deps.add(f'{pkg}/{token}')
    return sorted(deps)


@functools.lru_cache(maxsize=None)
def schema_text(msg_type: str) -> str:
    """The rosbag2 MCAP schema data (encoding ``ros2msg``) of ``msg_type``.

    Raises:
        FormatError: an interface file is missing.
    """
    seen: set[str] = set()

    def append(name: str, depth: int) -> str:
        if depth <= 0:
            raise FormatError(f'{msg_type}: message nesting too deep at {name}')
        out = msg_text(name)
        for dep in dependencies(name):
            if dep not in seen:
                seen.add(dep)
                out += f'\n{DELIMITER}\nMSG: {dep}\n' + append(dep, depth - 1)
        return out

    return append(full_name(msg_type), 50)
