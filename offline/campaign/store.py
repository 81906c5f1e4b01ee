"""A campaign's results on disk: one small Parquet part-file per finished case, compacted.

``OUT/parts/case-<id>.parquet`` is written to a temporary name and renamed, so a part is whole or
absent whatever kills the run (the next run removes a killed writer's temporary); ``compact``
merges the parts into ``OUT/results.parquet`` (written the same way, then the parts removed),
keeping one row per case id. A rerun reads both and runs only the cases in neither: an
interrupted campaign resumes where it stopped. ``OUT/campaign.json`` holds the campaign file's
digest: results of another campaign are never mixed in.
"""

from __future__ import annotations

import hashlib
import json
import os
from pathlib import Path

import pyarrow as pa
import pyarrow.parquet as pq

from fwid.offline.campaign.case import Row

RESULTS = "results.parquet"


class StoreMismatch(ValueError):
    """OUT holds results of a different campaign file."""


class ResultStore:
    def __init__(self, out: Path, campaign_text: str) -> None:
        self.out = out
        self.parts = out / "parts"
        self.results = out / RESULTS
        self.parts.mkdir(parents=True, exist_ok=True)
        _remove_orphaned_temporaries(self.parts)
        stamp = out / "campaign.json"
        digest = hashlib.sha256(campaign_text.encode("utf-8")).hexdigest()
        if stamp.exists():
            if json.loads(stamp.read_text(encoding="utf-8"))["sha256"] != digest:
                raise StoreMismatch(f"{out} holds the results of another campaign file "
                                    "(choose another --out)")
        else:
            _atomic(stamp, lambda p: p.write_text(json.dumps({"sha256": digest}) + "\n",
                                                  encoding="utf-8"))

    def write(self, row: Row) -> None:
        table = pa.Table.from_pylist([row])
        _atomic(self.parts / f"case-{row['case_id']}.parquet",
                lambda p: pq.write_table(table, p))

    def _tables(self) -> list[pa.Table]:
        files = ([self.results] if self.results.exists() else []) + \
            sorted(self.parts.glob("case-*.parquet"))
        return [pq.read_table(f) for f in files]

    def done(self) -> set[int]:
        return {int(i) for t in self._tables() for i in t.column("case_id").to_pylist()}

    def compact(self) -> pa.Table:
        """Merge the parts into results.parquet, one row per case id, sorted by id."""
        parts = sorted(self.parts.glob("case-*.parquet"))
        tables = self._tables()
        if not tables:
            return pa.table({"case_id": pa.array([], pa.int64())})
        merged = pa.concat_tables(tables, promote_options="default")
        ids = merged.column("case_id").to_pylist()
        last = {case_id: i for i, case_id in enumerate(ids)}     # a part overrides the file
        merged = merged.take(sorted(last.values(), key=lambda i: ids[i]))
        if parts:
            _atomic(self.results, lambda p: pq.write_table(merged, p))
            for part in parts:
                part.unlink()
        return merged


def _remove_orphaned_temporaries(folder: Path) -> None:
    """Delete the ``_atomic`` temporaries of writers that no longer run (a run SIGKILLed while
    it wrote a part leaves ``.case-<id>.parquet.<pid>.tmp``; its case is run again)."""
    for temporary in folder.glob(".*.tmp"):
        pid = temporary.suffixes[-2].lstrip(".") if len(temporary.suffixes) >= 2 else ""
        if pid.isdigit() and not _running(int(pid)):
            temporary.unlink(missing_ok=True)


def _running(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def _atomic(path: Path, write) -> None:
    temporary = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    write(temporary)
    os.replace(temporary, path)
