"""YAML documents at the edge: read a file's top-level mapping, write a document.

Models validate the mapping they are handed (`packtherm.models.document.Fields`); this
module only reads and writes files, and turns what can go wrong with the file itself
(unreadable, not text, not YAML, not a mapping) into the caller's error type, one line
naming the file (and the line of a YAML syntax error).

A file handed over may be hostile, so reading is bounded: PyYAML's safe loader (no tags
that build Python objects: `!!python/...` is a YAML error), at most `MAX_BYTES` read (so
neither /dev/zero nor a file of millions of numbers hangs the parser), at most
`MAX_NODES` nodes once aliases are expanded (a "billion laughs" of nested aliases is
refused before anything walks it), and nesting deeper than Python's recursion allows is
refused rather than raised.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import yaml

MAX_BYTES = 1 << 20  # a service config is a few kB, a cell file under 100 kB
MAX_NODES = 1_000_000


def read_yaml_mapping(path: str | Path, error: type[Exception]) -> dict[str, Any]:
    """The top-level mapping of a YAML file; unreadable, invalid or non-mapping -> `error`.

    The message names the file (and the line of a YAML syntax error) on one line.
    """
    path = Path(path)
    try:
        with path.open("rb") as f:
            raw = f.read(MAX_BYTES + 1)
        text = raw.decode()
    except OSError as exc:
        raise error(f"{path}: cannot read ({exc.strerror})") from None
    except UnicodeDecodeError:
        raise error(f"{path}: not a text file") from None
    if len(raw) > MAX_BYTES:
        raise error(f"{path}: larger than {MAX_BYTES >> 20} MiB, not a packtherm YAML document")
    loader = yaml.SafeLoader(text)
    try:
        node = loader.get_single_node()
        if node is not None and _expanded_size(node) > MAX_NODES:
            raise error(
                f"{path}: expands to more than {MAX_NODES:,} YAML nodes (aliases of aliases?)"
            )
        doc = loader.construct_document(node) if node is not None else None
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f" line {mark.line + 1}:" if mark is not None else ""
        raise error(f"{path}:{where} not valid YAML") from None
    except RecursionError:
        raise error(f"{path}: nested too deeply to be a packtherm YAML document") from None
    finally:
        loader.dispose()
    if not isinstance(doc, dict):
        raise error(f"{path}: expected a mapping at top level")
    return doc


def _expanded_size(root: yaml.Node) -> int:
    """Nodes in the document once every alias is expanded (each distinct node counted once
    per place it appears, computed without expanding: sizes are memoised per node)."""
    sizes: dict[int, int] = {}
    stack: list[tuple[yaml.Node, bool]] = [(root, False)]
    while stack:
        node, done = stack.pop()
        if id(node) in sizes:
            continue
        children = _children(node)
        if done or not children:
            sizes[id(node)] = 1 + sum(sizes.get(id(c), 0) for c in children)
            continue
        stack.append((node, True))
        stack.extend((c, False) for c in children if id(c) not in sizes)
    return sizes[id(root)]


def _children(node: yaml.Node) -> list[yaml.Node]:
    if isinstance(node, yaml.SequenceNode):
        return list(node.value)
    if isinstance(node, yaml.MappingNode):
        return [n for pair in node.value for n in pair]
    return []


def write_yaml(doc: dict[str, Any], path: str | Path) -> None:
    """Write `doc` as YAML, numeric lists in flow style (so tables stay readable)."""

    class _Dumper(yaml.SafeDumper):
        pass

    def _list(dumper: yaml.SafeDumper, data: list) -> yaml.Node:
        flow = all(not isinstance(x, dict) for x in data)
        return dumper.represent_sequence("tag:yaml.org,2002:seq", data, flow_style=flow)

    _Dumper.add_representer(list, _list)
    Path(path).write_text(yaml.dump(doc, Dumper=_Dumper, sort_keys=False, width=100))
