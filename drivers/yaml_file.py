"""YAML documents at the edge: read a file's top-level mapping, write a document.

Models validate the mapping they are handed (`packtherm.models.document.Fields`); this
module only reads and writes files, and turns what can go wrong with the file itself
(unreadable, not text, not YAML, not a mapping) into the caller's error type, one line
naming the file (and the line of a YAML syntax error).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import yaml


def read_yaml_mapping(path: str | Path, error: type[Exception]) -> dict[str, Any]:
    """The top-level mapping of a YAML file; unreadable, invalid or non-mapping -> `error`.

    The message names the file (and the line of a YAML syntax error) on one line.
    """
    path = Path(path)
    try:
        text = path.read_text()
    except OSError as exc:
        raise error(f"{path}: cannot read ({exc.strerror})") from None
    except UnicodeDecodeError:
        raise error(f"{path}: not a text file") from None
    try:
        doc = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f" line {mark.line + 1}:" if mark is not None else ""
        raise error(f"{path}:{where} not valid YAML") from None
    if not isinstance(doc, dict):
        raise error(f"{path}: expected a mapping at top level")
    return doc


def write_yaml(doc: dict[str, Any], path: str | Path) -> None:
    """Write `doc` as YAML, numeric lists in flow style (so tables stay readable)."""

    class _Dumper(yaml.SafeDumper):
        pass

    def _list(dumper: yaml.SafeDumper, data: list) -> yaml.Node:
        flow = all(not isinstance(x, dict) for x in data)
        return dumper.represent_sequence("tag:yaml.org,2002:seq", data, flow_style=flow)

    _Dumper.add_representer(list, _list)
    Path(path).write_text(yaml.dump(doc, Dumper=_Dumper, sort_keys=False, width=100))
