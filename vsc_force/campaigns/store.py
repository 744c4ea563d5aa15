"""A campaign's folder: the manifest, one file per finished run, and the compacted table.

Each finished run is written as it finishes to ``parts/<tag>-<index>.json`` (written to a
temporary name, then renamed: a part is complete or absent), so that Ctrl-C or a killed
worker loses no finished run and ``--resume`` skips them. :meth:`CampaignStore.compact`
gathers the parts into ``runs.parquet`` (pyarrow) or, without pyarrow, ``runs.csv``.
"""

from __future__ import annotations

import csv
import json
import math
import os
from collections.abc import Sequence
from pathlib import Path

from ..exceptions import CampaignError
from .runner import METRICS
from .sampling import Parameter

MANIFEST = "campaign.json"
"""The campaign's identity: scenario, overrides, seed, method, box (checked by --resume)."""

_IDENTITY = ("scenario", "overrides", "seed", "method", "parameters", "samples")


class CampaignStore:
    """The files of one campaign in a folder.

    Args:
        root: The campaign folder (created).
        params: The box's parameters (column names of the table).
    """

    def __init__(self, root: str | os.PathLike, params: Sequence[Parameter]):
        self.root = Path(root)
        self.parts = self.root / "parts"
        self.params = tuple(params)
        self.parts.mkdir(parents=True, exist_ok=True)

    # ------------------------------------------------------------------ manifest
    def open(self, manifest: dict, resume: bool) -> None:
        """Write the manifest, or on resume check that it describes the same campaign.

        Raises:
            CampaignError: The folder holds another campaign's runs (names the differing
                key), or holds runs and ``resume`` is false.
        """
        path = self.root / MANIFEST
        if path.is_file():
            old = json.loads(path.read_text())
            if resume:
                for key in _IDENTITY:
                    if key == "samples":
                        continue
                    if old.get(key) != manifest.get(key):
                        raise CampaignError(
                            f"--resume: {self.root} holds a campaign with another {key} "
                            f"({old.get(key)!r}, now {manifest.get(key)!r}); use another "
                            "--out or the same arguments")
                if manifest.get("method") == "lhs" and old.get("samples") != \
                        manifest.get("samples"):
                    raise CampaignError(
                        f"--resume: a Latin hypercube depends on --samples; {self.root} was "
                        f"started with {old.get('samples')}, now {manifest.get('samples')}")
            elif any(self.parts.iterdir()):
                raise CampaignError(f"{self.root} already holds runs of a campaign; pass "
                                    "--resume to continue it or choose another --out")
        elif not resume and any(self.parts.iterdir()):
            raise CampaignError(f"{self.root}/parts holds runs but no {MANIFEST}; choose "
                                "another --out")
        tmp = path.with_suffix(".tmp")
        tmp.write_text(json.dumps(manifest, indent=2) + "\n")
        os.replace(tmp, path)

    # ------------------------------------------------------------------ parts
    def _part(self, tag: str, index: int) -> Path:
        return self.parts / f"{tag}-{index:07d}.json"

    def finished(self, tag: str = "sample") -> set[int]:
        """Indices of the finished runs with this tag."""
        out = set()
        for p in self.parts.glob(f"{tag}-*.json"):
            try:
                out.add(int(p.stem.split("-", 1)[1]))
            except ValueError:
                continue
        return out

    def append(self, row: dict) -> None:
        """Write one finished run atomically (temporary file, fsync, rename)."""
        path = self._part(row["tag"], int(row["index"]))
        tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
        with open(tmp, "w") as fh:
            json.dump(row, fh)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)

    def rows(self, tag: str | None = "sample") -> list[dict]:
        """The finished runs (with this tag, or all), sorted by tag and index."""
        pattern = "*.json" if tag is None else f"{tag}-*.json"
        out = []
        for p in sorted(self.parts.glob(pattern)):
            try:
                out.append(json.loads(p.read_text()))
            except (OSError, ValueError):  # pragma: no cover - a part is renamed whole
                continue
        return out

    # ------------------------------------------------------------------ table
    def columns(self) -> list[str]:
        """Columns of the flat table: identity, parameters, metrics, status."""
        return ["tag", "index", *[p.path for p in self.params], "status", *METRICS,
                "worker", "message"]

    def flat(self, row: dict) -> dict:
        """One row of the flat table (a column per parameter)."""
        out = {"tag": row["tag"], "index": int(row["index"])}
        for p, x in zip(self.params, row["values"], strict=True):
            out[p.path] = float(x)
        for key in ("status", *METRICS, "worker", "message"):
            out[key] = row.get(key)
        return out

    def compact(self) -> Path:
        """Gather the parts into ``runs.parquet`` (or ``runs.csv`` without pyarrow)."""
        table = [self.flat(r) for r in self.rows(tag=None)]
        cols = self.columns()
        try:
            import pyarrow as pa
            import pyarrow.parquet as pq
        except ImportError:
            path = self.root / "runs.csv"
            tmp = path.with_suffix(".tmp")
            with open(tmp, "w", newline="") as fh:
                writer = csv.DictWriter(fh, fieldnames=cols)
                writer.writeheader()
                writer.writerows(table)
            os.replace(tmp, path)
            return path
        data = {c: [r[c] for r in table] for c in cols}
        for c in cols:
            if c not in ("tag", "status", "worker", "message", "contact_lost", "diverged",
                         "index"):
                data[c] = [math.nan if v is None else float(v) for v in data[c]]
        path = self.root / "runs.parquet"
        tmp = path.with_suffix(".tmp")
        pq.write_table(pa.table(data), tmp)
        os.replace(tmp, path)
        return path
