"""A fingerprint of the source that decides an episode's outcome, for the manifest.

The study hash covers what a study asks for and package versions cover the libraries, but
neither sees an edit to the controller or the models: results stored before such an edit
and resumed after it would mix two codes in one table. Hashing the files that build,
control and judge an episode (not those that only plan, store or present results) lets a
resume say so, and a replay explain a mismatch.
"""
from __future__ import annotations

import hashlib
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("controller_jax", "models", "sweep")
SUFFIXES = (".py", ".xml", ".toml")
# sweep modules that plan (checked apart by Store.check_plan), execute, store or present
# results: editing them cannot change an outcome
NOT_OUTCOME = frozenset({"__init__.py", "bench.py", "cli.py", "cluster.py", "envelope.py",
                         "fingerprint.py", "recording.py", "replay.py", "report.py",
                         "storage.py", "toml_write.py", "paper_figures.toml"})


def source_files(root: Path = ROOT) -> list[Path]:
    files = []
    for package in PACKAGES:
        for path in sorted((root / package).rglob("*")):
            if path.suffix not in SUFFIXES or not path.is_file() or "__pycache__" in path.parts:
                continue
            if package == "sweep" and path.parent == root / "sweep" and path.name in NOT_OUTCOME:
                continue
            files.append(path)
    return files


def code_fingerprint(root: Path = ROOT) -> str:
    """16 hex digits of sha256 over the outcome-deciding files' paths and bytes."""
    h = hashlib.sha256()
    for path in source_files(root):
        h.update(path.relative_to(root).as_posix().encode() + b"\0")
        h.update(path.read_bytes() + b"\0")
    return h.hexdigest()[:16]
