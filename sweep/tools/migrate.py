"""Bring stored output folders to the current storage schema, outcomes untouched.

    python -m sweep.tools.migrate results/        (every folder below holding a manifest)

Schema 1 -> 2, per folder: the manifest is renamed `_manifest.jsonl` (hidden from Parquet
readers); a randomised trial's episode id gains the hash of its draw and seed (the id
scheme of sweep.study.instances.episode_id, computed from the header's seed and the
row's own randomisation columns); `terrain.*` sequences stored as tuple text become list
columns; rows get a `reason` from the columns they hold (no joint, window or axle: those
exist only for episodes run since). Each chunk file is rewritten atomically, then the
header says schema 2 and a `migrated` line records it. Running it again changes nothing.
"""
from __future__ import annotations

import argparse
import datetime
import json
import os
import sys
from pathlib import Path

import pandas as pd

from sweep.analysis.columns import sequence
from sweep.run.storage import (LEGACY_MANIFEST, MANIFEST, SCHEMA_VERSION, _atomic_write,
                               manifest_file, read_manifest)
from sweep.sim.reasons import stored_reason
from sweep.study.instances import derive_seed, episode_id


def _new_ids(df: pd.DataFrame, study_seed: int) -> pd.Series:
    def one(r) -> str:
        if r.trial == 0 or r.episode_id.count("-") == 2:  # nominal, or migrated already
            return r.episode_id
        seed = derive_seed(derive_seed(study_seed, r.instance_id), r.trial)
        return episode_id(r.instance_id, int(r.trial), seed, float(r.friction_scale),
                          float(r.sensor_noise), float(r.start_yaw))
    return pd.Series([one(r) for r in df.itertuples(index=False)], index=df.index)


def migrate_rows(df: pd.DataFrame, study_seed: int) -> pd.DataFrame:
    """One chunk's rows in schema 2."""
    df = df.copy()
    df["episode_id"] = _new_ids(df, study_seed)
    for col in [c for c in df.columns if c.startswith("terrain.")]:
        if df[col].map(lambda v: isinstance(v, str) and v[:1] in "([").any():
            df[col] = df[col].map(lambda v: list(sequence(v)))
    if "reason" not in df:
        reason = [stored_reason(o, float(t), float(p))
                  for o, t, p in zip(df["outcome"], df["t_end"], df["progress"])]
        df.insert(df.columns.get_loc("outcome") + 1, "reason", reason)
    return df


def migrate_folder(folder: Path) -> bool:
    """Migrate one output folder; False if it was current already."""
    path = manifest_file(folder)
    header, chunks, good = read_manifest(folder)
    if header.get("schema") == SCHEMA_VERSION and path.name == MANIFEST:
        return False
    for entry in chunks.values():
        file = folder / entry["file"]
        rows = migrate_rows(pd.read_parquet(file), int(header["seed"]))
        _atomic_write(file, lambda f, rows=rows: rows.to_parquet(f, index=False))
    lines = path.read_bytes()[:good].decode().splitlines()
    old_schema = header.get("schema")
    header["schema"] = SCHEMA_VERSION
    note = {"kind": "migrated", "from_schema": old_schema, "to_schema": SCHEMA_VERSION,
            "created": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds")}
    text = "\n".join([json.dumps(header, sort_keys=True)] + lines[1:]
                     + [json.dumps(note, sort_keys=True)]) + "\n"
    _atomic_write(folder / MANIFEST, lambda f: f.write(text.encode()))
    if path.name == LEGACY_MANIFEST:
        path.unlink()
    return True


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m sweep.tools.migrate", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("root", help="a folder: every output folder at or below it")
    args = parser.parse_args(argv)
    if not os.path.isdir(args.root):
        print(f"{args.root}: no such folder", file=sys.stderr)
        return 2
    done = total = 0
    for root, _, files in sorted(os.walk(args.root)):
        if MANIFEST in files or LEGACY_MANIFEST in files:
            total += 1
            done += migrate_folder(Path(root))
    print(f"{done} of {total} output folders migrated to schema {SCHEMA_VERSION}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
