"""Write a camera calibration into a cell config file (``viper calibrate intrinsics --write-cell``).

The calibration goes into the cell file itself, as ``camera.calibration``: the cell file stays
the one record of the cell (its digest changes when its calibration does; a separate file
could be swapped or lost without the cell knowing). ruamel.yaml (a round-trip YAML library)
is not in the lock, so the section is written textually: the ``calibration:`` block under the
top-level ``camera:`` mapping is replaced, or appended to the camera block when there is none;
every other line, comments included, is kept byte for byte. The result is then checked twice
before anything is written: parsed, it must equal the old file's document with only
``camera.calibration`` replaced, and it must pass the cell schema (drivers/cell_schema.py).
Either failing, or a camera section in flow style (``camera: {...}``), refuses with the reason
and leaves the file as it was. The write is atomic (a temporary file renamed over the cell).
"""
from __future__ import annotations

import copy
import os
import re
import tempfile
from typing import Any

import yaml

from drivers.cell_config import check_cell_config_dict

_CAMERA = re.compile(r"^camera\s*:\s*(#.*)?$")


class CellWriteRefused(ValueError):
    """The calibration cannot be written into the cell file; the message says why."""


def _indent(line: str) -> int:
    return len(line) - len(line.lstrip(" "))


def _content(line: str) -> bool:
    """A line holding YAML content (not blank, not only a comment)."""
    s = line.strip()
    return bool(s) and not s.startswith("#")


def _camera_block(lines: list[str], file: str) -> tuple[int, int, int]:
    """(first line after ``camera:``, end of the camera block, its children's indent)."""
    starts = [i for i, ln in enumerate(lines) if _CAMERA.match(ln.rstrip("\r\n"))]
    if len(starts) != 1:
        raise CellWriteRefused(f"{file}: no block-style top-level 'camera:' section found (a camera written in "
                               "flow style, camera: {...}, cannot be edited here: add camera.calibration by hand "
                               "from the calibration file)")
    i = starts[0] + 1
    end = i
    while end < len(lines) and (not lines[end].strip() or lines[end][0] in " \t"):
        end += 1
    while end > i and not _content(lines[end - 1]):     # trailing blank / comment lines belong to what follows
        end -= 1
    children = [ln for ln in lines[i:end] if _content(ln)]
    if not children:
        raise CellWriteRefused(f"{file}: the camera section is empty")
    return i, end, _indent(children[0])


def section_text(record: dict, indent: int) -> str:
    """``calibration:`` and the record as block YAML at ``indent`` spaces (leaf lists in flow style)."""
    body = yaml.safe_dump(record, sort_keys=False, default_flow_style=None, width=110)
    pad = " " * indent
    return pad + "calibration:\n" + "".join(pad + "  " + ln + "\n" for ln in body.splitlines())


def with_calibration(text: str, record: dict, file: str) -> str:
    """The cell file's text with ``camera.calibration`` set to ``record`` (module doc)."""
    lines = text.splitlines(keepends=True)
    if lines and not lines[-1].endswith("\n"):
        lines[-1] += "\n"
    i, end, ind = _camera_block(lines, file)
    new = section_text(record, ind)
    start = next((k for k in range(i, end) if _indent(lines[k]) == ind
                  and re.match(r"calibration\s*:", lines[k].lstrip(" "))), None)
    if start is None:
        out = lines[:end] + [new] + lines[end:]
    else:
        stop = start + 1
        while stop < end and (not _content(lines[stop]) or _indent(lines[stop]) > ind):
            stop += 1
        while stop > start + 1 and not _content(lines[stop - 1]) and (not lines[stop - 1].strip()
                                                                         or _indent(lines[stop - 1]) <= ind):
            stop -= 1                   # blank lines, and comments at the next key's indent, stay
        out = lines[:start] + [new] + lines[stop:]
    return "".join(out)


def write_cell_calibration(path: str | os.PathLike, record: dict) -> None:
    """Set ``camera.calibration`` of the cell file ``path`` to ``record``; CellWriteRefused (the
    file untouched) when the file cannot be read, edited safely or would not be a valid cell."""
    file = os.fspath(path)
    try:
        with open(file, encoding="utf-8") as fh:
            text = fh.read()
        old = yaml.safe_load(text)
    except (OSError, yaml.YAMLError) as exc:
        raise CellWriteRefused(f"{file}: cannot read the cell file: {getattr(exc, 'strerror', None) or exc}") from None
    if not isinstance(old, dict) or not isinstance(old.get("camera"), dict):
        raise CellWriteRefused(f"{file}: not a cell config (no camera section)")
    new_text = with_calibration(text, record, file)
    expected: Any = copy.deepcopy(old)
    expected["camera"]["calibration"] = yaml.safe_load(yaml.safe_dump(record))
    try:
        got = yaml.safe_load(new_text)
    except yaml.YAMLError as exc:
        raise CellWriteRefused(f"{file}: the edited file would not parse ({exc}); nothing written") from None
    if got != expected:
        raise CellWriteRefused(f"{file}: the textual edit would change more than camera.calibration (unusual "
                               "indentation?); nothing written: add the section by hand from the calibration file")
    _, errors = check_cell_config_dict(got, file)
    if errors:
        raise CellWriteRefused(f"the calibrated cell would not be valid: {errors[0]}; nothing written")
    _atomic_write(file, new_text)


def _set_top_level(lines: list[str], key: str, value: list[float], file: str) -> list[str]:
    """The one top-level ``key: [...]`` line's value replaced (its trailing comment kept)."""
    pat = re.compile(rf"^{re.escape(key)}\s*:\s*\[[^\]#]*\]\s*(#.*)?$")
    hits = [i for i, ln in enumerate(lines) if pat.match(ln.rstrip("\r\n"))]
    if len(hits) != 1:
        raise CellWriteRefused(f"{file}: no one-line top-level '{key}: [x, y, z, rx, ry, rz]' found: set it by hand "
                               "from the calibration file")
    m = pat.match(lines[hits[0]].rstrip("\r\n"))
    assert m is not None
    comment = f"   {m.group(1)}" if m.group(1) else ""
    out = list(lines)
    out[hits[0]] = f"{key}: [{', '.join(f'{v:.6g}' for v in value)}]{comment}\n"
    return out


def _set_top_block(lines: list[str], key: str, record: dict) -> list[str]:
    """The top-level block ``key:`` replaced by ``record``, or appended at the end of the file."""
    body = yaml.safe_dump({key: record}, sort_keys=False, default_flow_style=None, width=110)
    new = [ln + "\n" for ln in body.splitlines()]
    start = next((i for i, ln in enumerate(lines) if re.match(rf"{re.escape(key)}\s*:", ln)), None)
    if start is None:
        return lines + new
    stop = start + 1
    while stop < len(lines) and (not lines[stop].strip() or lines[stop][0] in " \t"):
        stop += 1
    while stop > start + 1 and not _content(lines[stop - 1]):
        stop -= 1
    return lines[:start] + new + lines[stop:]


def write_cell_hand_eye(path: str | os.PathLike, tcp_T_cam: list[float], base_T_part: list[float],
                        record: dict) -> None:
    """Set the cell file's ``tcp_T_cam`` and ``base_T_part`` (pose6) and its ``hand_eye_calibration``
    block (sd, provenance), each edited textually and checked as :func:`write_cell_calibration` does."""
    file = os.fspath(path)
    try:
        with open(file, encoding="utf-8") as fh:
            text = fh.read()
        old = yaml.safe_load(text)
    except (OSError, yaml.YAMLError) as exc:
        raise CellWriteRefused(f"{file}: cannot read the cell file: {getattr(exc, 'strerror', None) or exc}") from None
    if not isinstance(old, dict) or "tcp_T_cam" not in old or "base_T_part" not in old:
        raise CellWriteRefused(f"{file}: not a cell config (no tcp_T_cam / base_T_part)")
    lines = text.splitlines(keepends=True)
    if lines and not lines[-1].endswith("\n"):
        lines[-1] += "\n"
    lines = _set_top_level(lines, "tcp_T_cam", tcp_T_cam, file)
    lines = _set_top_level(lines, "base_T_part", base_T_part, file)
    lines = _set_top_block(lines, "hand_eye_calibration", record)
    new_text = "".join(lines)
    expected: Any = copy.deepcopy(old)
    for key in ("tcp_T_cam", "base_T_part"):
        expected[key] = yaml.safe_load(lines[next(i for i, ln in enumerate(lines) if ln.startswith(key))])[key]
    expected["hand_eye_calibration"] = yaml.safe_load(yaml.safe_dump(record))
    try:
        got = yaml.safe_load(new_text)
    except yaml.YAMLError as exc:
        raise CellWriteRefused(f"{file}: the edited file would not parse ({exc}); nothing written") from None
    if got != expected:
        raise CellWriteRefused(f"{file}: the textual edit would change more than the hand-eye keys; nothing written: "
                               "set them by hand from the calibration file")
    _, errors = check_cell_config_dict(got, file)
    if errors:
        raise CellWriteRefused(f"the calibrated cell would not be valid: {errors[0]}; nothing written")
    _atomic_write(file, new_text)


def _atomic_write(file: str, text: str) -> None:
    d = os.path.dirname(os.path.abspath(file))
    fd, tmp = tempfile.mkstemp(prefix=".viper-cell-", suffix=".yaml", dir=d)
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as fh:
            fh.write(text)
        os.chmod(tmp, os.stat(file).st_mode & 0o7777)
        os.replace(tmp, file)
    except OSError as exc:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise CellWriteRefused(f"{file}: cannot write: {exc.strerror or exc}") from None


__all__ = ["CellWriteRefused", "section_text", "with_calibration", "write_cell_calibration", "write_cell_hand_eye"]
