"""SQLite storage of a Monte Carlo campaign: ``DIR/campaign.sqlite``.

One database per campaign directory, written by the campaign's driver process only (workers
return their results; the driver commits them), in WAL mode with ``synchronous=FULL``, so a
finished trial is on disk once its transaction commits and survives a SIGKILL of the driver.

Tables
------
``meta(key TEXT PRIMARY KEY, value TEXT)``
    ``schema`` (``STORE_SCHEMA``), ``config_hash`` (sha256 of the canonical config JSON),
    ``config`` (that JSON), ``created_utc``.
``trials(idx INTEGER PRIMARY KEY, seed TEXT, status TEXT, scalars TEXT, arrays BLOB,
traceback TEXT, elapsed_s REAL, worker TEXT, finished_utc TEXT)``
    One row per *finished* trial, inserted in one transaction; the primary key (trial index)
    makes a duplicate impossible. ``status`` is ``'ok'`` or ``'error'``; ``scalars`` is a JSON
    object; ``arrays`` a compressed ``.npz`` blob of the per-frame arrays (``None`` for errors);
    ``traceback`` the formatted exception of an error trial. ``seed`` is text (a 64-bit
    unsigned integer does not fit SQLite's signed INTEGER).
"""
from __future__ import annotations

import io
import json
import sqlite3
import time
from pathlib import Path
from typing import Any, Iterator, Mapping

import numpy as np

__all__ = ["STORE_SCHEMA", "DB_NAME", "ConfigMismatch", "CampaignStore", "pack_arrays", "unpack_arrays"]

STORE_SCHEMA = "stereonav.montecarlo.store/1"
DB_NAME = "campaign.sqlite"


class ConfigMismatch(RuntimeError):
    """The campaign directory holds a campaign made with different settings."""


def pack_arrays(arrays: Mapping[str, np.ndarray]) -> bytes:
    """Compressed npz bytes of a dict of arrays (no pickles: object arrays are refused)."""
    buf = io.BytesIO()
    clean = {}
    for k, v in arrays.items():
        a = np.asarray(v)
        if a.dtype == object:
            raise TypeError(f"array {k!r} has dtype object; store numeric or bool arrays only")
        clean[k] = a
    np.savez_compressed(buf, **clean)
    return buf.getvalue()


def unpack_arrays(blob: bytes | None) -> dict[str, np.ndarray]:
    """Inverse of :func:`pack_arrays` (empty dict for ``None``)."""
    if blob is None:
        return {}
    with np.load(io.BytesIO(blob), allow_pickle=False) as z:
        return {k: z[k] for k in z.files}


def _utc() -> str:
    return time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())


def _diff_keys(a: Any, b: Any, prefix: str = "") -> list[str]:
    """Dotted keys where two JSON-like values differ."""
    if isinstance(a, dict) and isinstance(b, dict):
        out = []
        for k in sorted(set(a) | set(b)):
            key = f"{prefix}.{k}" if prefix else str(k)
            if k not in a or k not in b:
                out.append(key)
            else:
                out.extend(_diff_keys(a[k], b[k], key))
        return out
    return [] if a == b else [prefix or "(root)"]


class CampaignStore:
    """The campaign database of one output directory (see the module docstring)."""

    def __init__(self, out_dir: str | Path):
        self.dir = Path(out_dir)
        self.dir.mkdir(parents=True, exist_ok=True)
        self.path = self.dir / DB_NAME
        self.con = sqlite3.connect(str(self.path), timeout=60.0, isolation_level=None)
        self.con.execute("PRAGMA journal_mode=WAL")
        self.con.execute("PRAGMA synchronous=FULL")
        self.con.execute("BEGIN IMMEDIATE")
        self.con.execute("CREATE TABLE IF NOT EXISTS meta (key TEXT PRIMARY KEY, value TEXT NOT NULL)")
        self.con.execute(
            "CREATE TABLE IF NOT EXISTS trials (idx INTEGER PRIMARY KEY, seed TEXT NOT NULL, "
            "status TEXT NOT NULL CHECK (status IN ('ok', 'error')), scalars TEXT, arrays BLOB, "
            "traceback TEXT, elapsed_s REAL, worker TEXT, finished_utc TEXT)")
        self.con.execute("COMMIT")

    # -- configuration -------------------------------------------------------------------
    def meta(self, key: str) -> str | None:
        row = self.con.execute("SELECT value FROM meta WHERE key = ?", (key,)).fetchone()
        return None if row is None else row[0]

    def bind_config(self, config: Mapping[str, Any], config_hash: str) -> bool:
        """Record the campaign's config, or check it against the stored one.

        Returns True for a new campaign, False when resuming; raises :class:`ConfigMismatch`
        naming the differing keys when the directory holds a campaign with other settings.
        """
        self.con.execute("BEGIN IMMEDIATE")
        try:
            stored = self.meta("config_hash")
            if stored is None:
                rows = [("schema", STORE_SCHEMA), ("config_hash", config_hash),
                        ("config", json.dumps(config, sort_keys=True)), ("created_utc", _utc())]
                self.con.executemany("INSERT OR REPLACE INTO meta (key, value) VALUES (?, ?)", rows)
                self.con.execute("COMMIT")
                return True
            self.con.execute("COMMIT")
        except BaseException:
            self.con.execute("ROLLBACK")
            raise
        schema = self.meta("schema")
        if schema != STORE_SCHEMA:
            raise ConfigMismatch(f"{self.path}: store schema {schema!r}, this version writes {STORE_SCHEMA!r}; "
                                 "use a new --out directory")
        if stored != config_hash:
            try:
                diff = _diff_keys(json.loads(self.meta("config") or "{}"), json.loads(json.dumps(config)))
            except ValueError:
                diff = []
            what = ", ".join(diff[:12]) + (" ..." if len(diff) > 12 else "") if diff else "unknown keys"
            raise ConfigMismatch(
                f"refusing to resume: {self.path} holds a campaign made with different settings "
                f"(config hash {stored[:12]} there, {config_hash[:12]} now; differing: {what}). "
                "Re-run with the original settings to resume it, or choose another --out directory "
                "(or delete this one) to start a new campaign.")
        return False

    def stored_config(self) -> dict | None:
        text = self.meta("config")
        return None if text is None else json.loads(text)

    # -- trials --------------------------------------------------------------------------
    def done_indices(self, statuses: tuple[str, ...] = ("ok", "error")) -> set[int]:
        q = f"SELECT idx FROM trials WHERE status IN ({','.join('?' * len(statuses))})"
        return {r[0] for r in self.con.execute(q, statuses)}

    def count(self) -> int:
        return int(self.con.execute("SELECT COUNT(*) FROM trials").fetchone()[0])

    def commit_trial(self, idx: int, seed: int, status: str, *, scalars: Mapping | None = None,
                     arrays: Mapping[str, np.ndarray] | None = None, traceback: str | None = None,
                     elapsed_s: float | None = None, worker: str | None = None, replace: bool = False) -> bool:
        """Insert one finished trial in its own transaction; False if the index was already stored."""
        blob = None if arrays is None else sqlite3.Binary(pack_arrays(arrays))
        sj = None if scalars is None else json.dumps(scalars, sort_keys=True)
        verb = "INSERT OR REPLACE" if replace else "INSERT OR IGNORE"
        self.con.execute("BEGIN IMMEDIATE")
        try:
            cur = self.con.execute(
                f"{verb} INTO trials (idx, seed, status, scalars, arrays, traceback, elapsed_s, worker, "
                "finished_utc) VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?)",
                (int(idx), str(int(seed)), status, sj, blob, traceback, elapsed_s, worker, _utc()))
            self.con.execute("COMMIT")
        except BaseException:
            self.con.execute("ROLLBACK")
            raise
        return cur.rowcount > 0

    def delete_errors(self, below: int | None = None) -> int:
        """Remove error rows (to re-run them); returns how many."""
        q, args = "DELETE FROM trials WHERE status = 'error'", ()
        if below is not None:
            q, args = q + " AND idx < ?", (int(below),)
        cur = self.con.execute(q, args)
        return cur.rowcount

    def iter_trials(self, below: int | None = None, with_arrays: bool = True) -> Iterator[dict]:
        """Stored trials in index order (optionally only idx < ``below``)."""
        cols = "idx, seed, status, scalars, traceback, elapsed_s, worker" + (", arrays" if with_arrays else "")
        q = f"SELECT {cols} FROM trials" + (" WHERE idx < ?" if below is not None else "") + " ORDER BY idx"
        args = (int(below),) if below is not None else ()
        for row in self.con.execute(q, args).fetchall():
            rec = {"idx": row[0], "seed": int(row[1]), "status": row[2],
                   "scalars": json.loads(row[3]) if row[3] else {}, "traceback": row[4],
                   "elapsed_s": row[5], "worker": row[6]}
            if with_arrays:
                rec["arrays"] = unpack_arrays(row[7])
            yield rec

    def close(self) -> None:
        try:
            self.con.close()
        except sqlite3.Error:  # pragma: no cover
            pass

    def __enter__(self) -> "CampaignStore":
        return self

    def __exit__(self, *exc) -> None:
        self.close()
