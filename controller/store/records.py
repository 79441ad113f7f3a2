"""The results store's records and image files, shared by both backends."""
from __future__ import annotations

import math
import os
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np


class StoreError(RuntimeError):
    """The store could not write; the part must be treated as rejected."""


class CommitUnknown(StoreError):
    """The connection was lost while COMMIT was under way: the transaction may or may not have
    been committed. The writer looks on a new connection (ResultsStore._outcome) before it
    says anything."""


class StoreOpenError(StoreError):
    """The store could not be opened: a bad URL, an unreachable server, refused
    credentials, a schema newer than this code. Bad input for the command line (exit 2),
    raised before anything moves; the message never holds a password."""


@dataclass
class MeasurementRecord:
    entity: str
    setting_index: int
    attempt: int
    ok: bool
    length_px: float
    length_mm: float
    quality: dict
    p_conform: float
    decision: str                 # accept | reject | undecided | failed
    nominal_mm: float
    tolerance_mm: float
    threshold: float
    planned_mean_mm: float | None = None
    planned_sd_mm: float | None = None
    reason: str = ""
    final: bool = False
    final_decision: str | None = None     # accept | reject on the record that decided
    frame_key: Any = None                 # key into the frames handed to finalise_part
    measured_at: float = field(default_factory=time.time)


def _num(x) -> float | None:
    if x is None:
        return None
    x = float(x)
    return x if math.isfinite(x) else None


def _json_safe(obj):
    if isinstance(obj, dict):
        return {str(k): _json_safe(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_json_safe(v) for v in obj]
    if isinstance(obj, (np.integer,)):
        return int(obj)
    if isinstance(obj, (float, np.floating)):
        v = float(obj)
        return v if math.isfinite(v) else None
    if isinstance(obj, (str, int, bool)) or obj is None:
        return obj
    if isinstance(obj, np.ndarray):
        return _json_safe(obj.tolist())
    return str(obj)


def write_pnm(path: Path, image: np.ndarray) -> None:
    """Binary PGM (H, W) or PPM (H, W, 3), 8- or 16-bit (big-endian), fsynced."""
    img = np.asarray(image)
    if img.dtype == np.uint8:
        maxval, data = 255, img
    else:
        if img.dtype.kind == "f":
            img = np.clip(np.nan_to_num(img), 0, None)
            img = np.rint(img * (255.0 if img.max(initial=0) <= 1.0 else 1.0))
        data = np.clip(img, 0, 65535).astype(">u2")
        maxval = 65535
    if data.ndim == 2:
        magic = b"P5"
    elif data.ndim == 3 and data.shape[2] == 3:
        magic = b"P6"
    else:
        raise ValueError(f"cannot write an image of shape {data.shape}")
    h, w = data.shape[:2]
    write_durable(path, magic + b"\n%d %d\n%d\n" % (w, h, maxval) + np.ascontiguousarray(data).tobytes())


def write_durable(path: Path, data: bytes) -> None:
    """``data`` into ``path`` through a temporary file, fsynced, then renamed into place."""
    tmp = path.with_suffix(path.suffix + ".tmp")
    with open(tmp, "wb") as fh:
        fh.write(data)
        fh.flush()
        os.fsync(fh.fileno())
    os.replace(tmp, path)


def frame_acquisition(frame) -> dict:
    """What the camera reported for a frame (exposure_us, gain_db, timestamp, frame_id; the keys a
    ReplayCamera sidecar carries back into a frame), for an image kept with its part."""
    out = {}
    for key in ("exposure_us", "gain_db", "timestamp", "frame_id"):
        v = getattr(frame, key, None)
        if isinstance(v, (int, float)) and np.isfinite(v):
            out[key] = float(v) if key != "frame_id" else int(v)
    return out
