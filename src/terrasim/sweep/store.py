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

    def prepare(self, digest: str, resume: bool, scene: dict | None = None, spec: dict | None = None,
                chunk_field: str = "sweep.chunk_size") -> dict:
        """Check the folder fits this sweep (``digest``, of ``scene`` {name, hash} and ``spec``, the sweep table as
        JSON); returns the manifest to continue (new or resumed). A resume of another sweep says what differs."""
        io.check_folder_kind(self.folder, "sweep")
        io.remove_partials(self.folder)
        io.remove_partials(self.parts)
        existing = self.read_manifest()
        if existing is not None and not resume:
            raise InputError("--out", str(self.folder), "an empty folder, or --resume to continue the sweep in it")
        if existing is not None and existing.get("digest") != digest:
            _refuse_another_sweep(self.folder, existing, scene or {}, spec or {}, chunk_field)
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


def _refuse_another_sweep(folder: Path, existing: dict, scene: dict, spec: dict, chunk_field: str) -> None:
    """The InputError for a resume into a folder of another sweep, naming what differs. A chunk size alone is
    refused on its own field: chunks are the unit a resume continues (each finished one is a part file), and the
    grid's numbers depend on a chunk's batch in their last float32 bits, so other chunks would not give the same
    table."""
    old_spec = existing.get("spec", {})
    changed = sorted(key for key in set(old_spec) | set(spec) if old_spec.get(key) != spec.get(key))
    old_scene = existing.get("scene", {})
    # the scene apart from its [sweep] table, whose changes are the spec's (a manifest before it: the whole scene)
    key = "hash_without_sweep" if "hash_without_sweep" in old_scene else "hash"
    same_scene = old_scene.get(key) == scene.get(key)
    if changed == ["chunk_size"] and same_scene:
        raise InputError(chunk_field, spec["chunk_size"], f"{old_spec['chunk_size']}, the chunk size of the sweep in "
                         f"{folder} (a resume continues its chunks), or a new --out for chunks of {spec['chunk_size']}")
    differences = [f"sweep.{key}" for key in changed]
    if not same_scene:
        there, here = old_scene.get("name"), scene.get("name")
        differences.insert(0, f"the scene ({there!r} there, {here!r} here)" if there != here else
                           f"the scene ({here!r}: its file or its --set overrides)")
    raise InputError("--resume", str(folder), "a folder of the same sweep (this one holds a sweep that differs in "
                     f"{', '.join(differences) or 'its digest'}; without --resume, a new --out)")


def now() -> str:
    return datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds")
