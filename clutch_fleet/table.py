"""Result files of the fleet layer: one JSON file per finished item, then one Parquet table.

``DIR/<kind>/<key>.json`` is written atomically (:func:`clutch_fleet.tasks.atomic_write_text`)
as each item finishes; a rerun reads the keys already there and runs only the others.  The
table (:func:`write_parquet`) is assembled from those files, in design order, also atomically.
"""

from __future__ import annotations

import json
import os
import tempfile
from pathlib import Path

import pyarrow as pa
import pyarrow.parquet as pq

from clutch_fleet.tasks import atomic_write_text

__all__ = ["ResultStore", "write_parquet", "read_parquet_rows", "cell"]


class ResultStore:
    """``root/<key>.json`` files: one per finished item."""

    def __init__(self, root: Path):
        self.root = Path(root)

    def path(self, key: str) -> Path:
        return self.root / f"{key}.json"

    def load(self, keys) -> dict[str, dict]:
        """key -> stored JSON for the ``keys`` that are done (an unreadable file is not done)."""
        out = {}
        for k in keys:
            p = self.path(k)
            if p.is_file():
                try:
                    out[k] = json.loads(p.read_text())
                except (OSError, ValueError):
                    continue
        return out

    def save(self, key: str, obj: dict) -> None:
        self.root.mkdir(parents=True, exist_ok=True)
        atomic_write_text(self.path(key), json.dumps(obj, sort_keys=True) + "\n")


def cell(v):
    """A Parquet cell: scalars as they are, lists/tuples/mappings as their JSON text."""
    if isinstance(v, (list, tuple, dict)):
        return json.dumps(v, sort_keys=True)
    return v


def write_parquet(rows: list[dict], path: Path) -> None:
    """``rows`` (dicts with the same keys, in order) -> a Parquet table, atomically."""
    path = Path(path)
    cols = list(rows[0]) if rows else []
    table = pa.table({c: pa.array([r.get(c) for r in rows]) for c in cols}) if rows else pa.table({})
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    os.close(fd)
    try:
        pq.write_table(table, tmp)
        os.replace(tmp, path)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)


def read_parquet_rows(path: Path) -> list[dict]:
    return pq.read_table(path).to_pylist()
