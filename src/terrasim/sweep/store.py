"""A sweep's folder: one Parquet part per finished chunk (written atomically), the manifest, and the final tables.

A chunk is done exactly when its part file exists: a sweep killed at any moment leaves only complete parts, and a
resumed sweep computes only the chunks without one, so nothing is lost or duplicated. ``results.parquet`` is the
concatenation of the parts, in chunk order, rebuilt at the end.
"""

from __future__ import annotations

import datetime
import json
from pathlib import Path

import pandas as pd

from terrasim import __version__, io
from terrasim.errors import InputError

MANIFEST_VERSION = 1


class SweepStore:
    def __init__(self, folder: str | Path):
        self.folder = Path(folder)
        self.parts = self.folder / "parts"

    @property
    def manifest_path(self) -> Path:
        return self.folder / "manifest.json"

    def part_path(self, key: str) -> Path:
        return self.parts / f"chunk-{key}.parquet"

    def done(self) -> set[str]:
        """Keys of the chunks whose part file is complete."""
        if not self.parts.is_dir():
            return set()
        return {path.stem.removeprefix("chunk-") for path in self.parts.glob("chunk-*.parquet")}

    def prepare(self, digest: str, resume: bool) -> dict:
        """Check the folder fits this sweep; returns the manifest to continue (new or resumed)."""
        io.check_folder_kind(self.folder, "sweep")
        io.remove_partials(self.folder)
        io.remove_partials(self.parts)
        existing = self.read_manifest()
        if existing is not None and not resume:
            raise InputError("--out", str(self.folder), "an empty folder, or --resume to continue the sweep in it")
        if existing is not None and existing.get("digest") != digest:
            raise InputError("--resume", str(self.folder), "a folder of the same sweep (this one holds a sweep of "
                             f"another scene or spec: {existing.get('scene', {}).get('name')})")
        if existing is None and resume and self.done():
            raise InputError("--resume", str(self.folder), "a folder with a manifest.json")
        return existing or {}

    def read_manifest(self) -> dict | None:
        if not self.manifest_path.is_file():
            return None
        try:
            return json.loads(self.manifest_path.read_text())
        except json.JSONDecodeError as error:
            raise InputError("--out", str(self.manifest_path), f"a readable manifest ({error})") from None

    def write_part(self, key: str, table: pd.DataFrame) -> None:
        io.write_parquet(self.part_path(key), table)

    def write_manifest(self, manifest: dict) -> None:
        manifest["format_version"] = MANIFEST_VERSION
        manifest["version"] = __version__
        manifest["updated"] = now()
        io.write_json(self.manifest_path, manifest)

    def collect(self) -> pd.DataFrame:
        """All parts in chunk order."""
        paths = sorted(self.parts.glob("chunk-*.parquet"))
        if not paths:
            return pd.DataFrame()
        return pd.concat([io.read_checked(path, pd.read_parquet, "--resume", "a chunk of this sweep (Parquet)")
                          for path in paths], ignore_index=True)


def now() -> str:
    return datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds")
