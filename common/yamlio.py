"""The one way every config file (recipe, cell, plan, structured-light config) is read.

``load_config_file(path)`` returns the parsed document (YAML with PyYAML's SafeLoader, or
JSON for a ``.json`` file) or raises :class:`ConfigError` naming the file. Beyond
``yaml.safe_load`` it refuses:

- a file larger than ``max_bytes`` (default :data:`MAX_FILE_BYTES`), read no further
  than that bound (so ``/dev/zero`` or a runaway export cannot fill memory);
- text that is not UTF-8 (binary files, UTF-16/32 with or without a byte-order mark):
  the message says where the first bad byte is;
- a key given twice in one mapping (YAML and JSON would silently keep the last value):
  the field is the key's dotted path, the reason names both lines;
- alias expansion beyond ``max_nodes`` (default :data:`MAX_EXPANDED_NODES`) nodes, and
  recursive aliases: PyYAML shares an aliased node, but everything downstream that walks
  the document (digests, deep copies, validators) expands it, so a 1.6 KB "billion
  laughs" file would otherwise cost gigabytes;
- nesting deeper than the parser's recursion limit.
"""
from __future__ import annotations

import json
import os
import re
from pathlib import Path
from typing import Any

import yaml

from common.errors import ConfigError

MAX_FILE_BYTES = 32 * 1024 * 1024      # an inline mesh of ~200k triangles fits; a dump does not
MAX_EXPANDED_NODES = 2_000_000         # nodes of the document with every alias expanded
MAX_DEPTH = 200                        # nesting levels of mappings/sequences

_MERGE_TAG = "tag:yaml.org,2002:merge"


class _Refused(Exception):
    def __init__(self, field: str, reason: str):
        super().__init__(reason)
        self.field = field
        self.reason = reason


def read_text(path: str | os.PathLike[str], *, max_bytes: int = MAX_FILE_BYTES) -> str:
    """The file's text, decoded as UTF-8 (a UTF-8 byte-order mark is dropped).
    ConfigError naming the file when it is missing, unreadable, too large or not UTF-8."""
    name = os.fspath(path)
    try:
        with open(name, "rb") as fh:
            data = fh.read(max_bytes + 1)
    except FileNotFoundError:
        raise ConfigError(name, "(file)", "not found") from None
    except IsADirectoryError:
        raise ConfigError(name, "(file)", "is a directory, not a file") from None
    except OSError as exc:
        raise ConfigError(name, "(file)", f"cannot read: {exc.strerror or exc}") from None
    if len(data) > max_bytes:
        raise ConfigError(name, "(file)", f"larger than the limit of {max_bytes} bytes "
                                          f"({max_bytes / 2**20:g} MiB); not a config file?")
    for bom, enc in ((b"\xff\xfe\x00\x00", "UTF-32"), (b"\x00\x00\xfe\xff", "UTF-32"),
                     (b"\xff\xfe", "UTF-16"), (b"\xfe\xff", "UTF-16")):
        if data.startswith(bom):
            raise ConfigError(name, "(file)", f"encoded as {enc}; save it as UTF-8")
    if data.startswith(b"\xef\xbb\xbf"):
        data = data[3:]
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as exc:
        line = data.count(b"\n", 0, exc.start) + 1
        kind = "binary data" if b"\x00" in data[:4096] else "text in another encoding"
        raise ConfigError(name, f"line {line}", f"not UTF-8 (byte 0x{data[exc.start]:02x} at offset "
                                                f"{exc.start}); {kind}? save it as UTF-8") from None
    if "\x00" in text:
        line = text.count("\n", 0, text.index("\x00")) + 1
        raise ConfigError(name, f"line {line}", "contains NUL bytes: binary data, not a text config file")
    return text


def load_config_file(path: str | os.PathLike[str], *, max_bytes: int = MAX_FILE_BYTES,
                     max_nodes: int = MAX_EXPANDED_NODES, json_suffix: bool = True) -> Any:
    """Parse a config file (YAML, or JSON when it ends in ``.json`` and ``json_suffix``)."""
    name = os.fspath(path)
    text = read_text(name, max_bytes=max_bytes)
    if json_suffix and Path(name).suffix.lower() == ".json":
        return load_json_text(text, name)
    return load_yaml_text(text, name, max_nodes=max_nodes)


def load_yaml_text(text: str, name: str, *, max_nodes: int = MAX_EXPANDED_NODES) -> Any:
    """Parse YAML text with the checks above; ``name`` is the file named in errors."""
    loader = yaml.SafeLoader(text)
    try:
        node = loader.get_single_node()
        if node is None:
            return None
        _check_tree(node, max_nodes, loader)
        return loader.construct_document(node)
    except _Refused as exc:
        raise ConfigError(name, exc.field, exc.reason) from None
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f"line {mark.line + 1}, column {mark.column + 1}" if mark is not None else "(yaml)"
        problem = getattr(exc, "problem", None) or str(exc)
        raise ConfigError(name, where, f"invalid YAML: {problem}") from None
    except RecursionError:
        raise ConfigError(name, "(yaml)", "nested too deeply") from None
    finally:
        loader.dispose()


def _key_text(node: yaml.ScalarNode | yaml.SequenceNode | yaml.MappingNode) -> str:
    return str(node.value) if isinstance(node, yaml.ScalarNode) else f"<{node.id} key>"


def _join(path: str, key: str) -> str:
    return f"{path}.{key}" if path else key


def _check_tree(root: yaml.Node, max_nodes: int, loader: yaml.SafeLoader) -> None:
    """Duplicate keys, nesting depth and the expanded size, visiting each node once
    (aliases share nodes; their expanded size is memoised). Keys are compared as the
    constructed mapping would compare them (``yes`` and ``true``, ``1`` and ``0x1``, are one key)."""
    size: dict[int, int] = {}
    active: set[int] = set()

    def visit(node: yaml.Node, path: str, depth: int) -> int:
        nid = id(node)
        if nid in size:
            return size[nid]
        if nid in active:
            raise _Refused(path or "(top level)", "recursive alias (a node that contains itself)")
        if depth > MAX_DEPTH:
            raise _Refused(path or "(top level)", f"nested deeper than {MAX_DEPTH} levels")
        total = 1
        if isinstance(node, yaml.MappingNode):
            active.add(nid)
            seen: dict[Any, int] = {}
            for k, v in node.value:
                if k.tag == _MERGE_TAG:
                    total += visit(v, path, depth + 1)
                    continue
                if isinstance(k, yaml.ScalarNode):
                    ident = loader.construct_object(k)      # a scalar: cached, reused later
                    line = k.start_mark.line + 1
                    try:
                        hash(ident)
                    except TypeError:
                        ident = (k.tag, k.value)
                    if ident in seen:
                        raise _Refused(_join(path, k.value),
                                       f"duplicate key {k.value!r} (lines {seen[ident]} and {line}); "
                                       f"YAML would silently keep the last value")
                    seen[ident] = line
                total += 1 + visit(v, _join(path, _key_text(k)), depth + 1)
            active.discard(nid)
        elif isinstance(node, yaml.SequenceNode):
            active.add(nid)
            for i, v in enumerate(node.value):
                total += visit(v, f"{path}[{i}]", depth + 1)
            active.discard(nid)
        if total > max_nodes:
            raise _Refused(path or "(top level)",
                           f"the document expands to more than {max_nodes} nodes (aliases expanded): "
                           f"refused (an alias bomb?)")
        size[nid] = total
        return total

    visit(root, "", 0)


def load_json_text(text: str, name: str) -> Any:
    """Parse JSON, refusing a key given twice in one object (the field names the key)."""
    def pairs(items: list[tuple[str, Any]]) -> dict[str, Any]:
        out: dict[str, Any] = {}
        for k, v in items:
            if k in out:
                lines = [text.count("\n", 0, m.start()) + 1
                         for m in re.finditer(r'"%s"\s*:' % re.escape(json.dumps(k)[1:-1]), text)]
                where = f" (lines {lines[0]} and {lines[1]})" if len(lines) >= 2 else ""
                raise _Refused(k, f"duplicate key {k!r}{where}; JSON would silently keep the last value")
            out[k] = v
        return out

    try:
        return json.loads(text, object_pairs_hook=pairs)
    except _Refused as exc:
        raise ConfigError(name, exc.field, exc.reason) from None
    except json.JSONDecodeError as exc:
        raise ConfigError(name, f"line {exc.lineno}, column {exc.colno}", f"invalid JSON: {exc.msg}") from None
    except RecursionError:
        raise ConfigError(name, "(json)", "nested too deeply") from None
