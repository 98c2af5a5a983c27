"""How the store encodes what SQLite has no type for: curves as blobs, genomes and state as JSON."""

from __future__ import annotations

import json
import zlib
from pathlib import Path
from typing import Any

import numpy as np

from gesp_evo.errors import StoreError


def blob(curve: Any) -> bytes | None:
    """A curve as a float32 blob (None stays None)."""
    return None if curve is None else np.asarray(curve, dtype=np.float32).tobytes()


def unblob(data: bytes | None) -> np.ndarray | None:
    """Decode a curve blob (float32)."""
    return None if data is None else np.frombuffer(data, dtype=np.float32)


def zblob(curve: Any) -> bytes:
    """A curve kept losslessly: float64, zlib-compressed (shadow runs)."""
    return zlib.compress(np.asarray(curve, dtype=np.float64).tobytes(), 6)


def loads(path: Path, text: Any, what: str) -> Any:
    """A JSON column's value; a row that is not JSON (a damaged or hand-edited store) is a
    ``StoreError`` naming the file and the row, not a decoder traceback."""
    try:
        return json.loads(text)
    except (TypeError, ValueError) as exc:
        detail = f"{exc.msg}, line {exc.lineno}" if isinstance(exc, json.JSONDecodeError) else exc
        raise StoreError(f"{path}: {what} is not JSON ({detail})") from None


def unzblob(data: bytes) -> np.ndarray:
    """Decode a lossless curve blob (float64, zlib)."""
    return np.frombuffer(zlib.decompress(data), dtype=np.float64)


def f64(data: bytes | None) -> np.ndarray | None:
    """Decode a float64 curve blob (a body's learning curve, an audit's)."""
    return None if data is None else np.frombuffer(data, dtype=np.float64)
