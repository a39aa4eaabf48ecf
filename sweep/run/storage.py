"""Result storage: Parquet chunks plus an append-only manifest, so a killed sweep resumes.

An output folder holds `chunk-<group-hash>-<index>.parquet` files and `_manifest.jsonl`:
a header line (schema version, study hash and spec, package versions, backend, device,
seed, chunk size), then one line per finished chunk. A chunk counts as done only once
its manifest line is on disk; its file is written first (temp file, fsync, os.replace),
so a kill at any point leaves either a finished chunk or one to redo, never half a one.

The folder is a Parquet dataset: `pd.read_parquet(folder)` reads its chunks (readers skip
names starting with '_' or '.': the manifest, temp files), the rows `load_results` gives
but after a kill between a chunk's file and its manifest line. A folder stored before the
rename holds `manifest.jsonl`, and is read and resumed under that name.
"""
from __future__ import annotations

import dataclasses
import datetime
import hashlib
import importlib.metadata
import json
import os
import re
import shutil
from pathlib import Path
from typing import Any, Iterable

import pandas as pd

from sweep.run.fingerprint import code_fingerprint, same_code

# 2: _manifest.jsonl, list columns, `reason`, randomised trials' ids carry their draw
SCHEMA_VERSION = 2
MANIFEST = "_manifest.jsonl"
LEGACY_MANIFEST = "manifest.jsonl"  # the name before the '_' that hides it from Parquet readers
_SAFE_ID = re.compile(r"[A-Za-z0-9_.-]+")
PACKAGES = ("mujoco", "mujoco-mjx", "jax", "jaxlib", "numpy", "pandas", "pyarrow", "scipy")


class StorageError(RuntimeError):
    """An output folder that cannot be used as asked; the message says why and what to do."""


@dataclasses.dataclass(frozen=True)
class Chunk:
    chunk_id: str  # f"{group_hash}-{index:04d}"
    group: str
    episodes: tuple  # tuple[sweep.instances.Episode, ...]

    @property
    def file_name(self) -> str:
        return f"chunk-{self.chunk_id}.parquet"


def group_hash(group: str) -> str:
    return hashlib.sha256(group.encode()).hexdigest()[:10]


def plan_chunks(episodes: Iterable[Any], chunk_size: int) -> list[Chunk]:
    """Split episodes by group (in order of first appearance), each group into runs of at
    most `chunk_size` in the given order. Same episodes and size -> same chunks and ids."""
    if not isinstance(chunk_size, int) or isinstance(chunk_size, bool) or chunk_size < 1:
        raise ValueError(f"chunk_size must be a positive integer, got {chunk_size!r}")
    by_group: dict[str, list] = {}
    for ep in episodes:
        by_group.setdefault(ep.group, []).append(ep)
    chunks = []
    for group, eps in by_group.items():
        gh = group_hash(group)
        for index, start in enumerate(range(0, len(eps), chunk_size)):
            chunks.append(Chunk(f"{gh}-{index:04d}", group, tuple(eps[start:start + chunk_size])))
    return chunks


def package_versions() -> dict[str, str | None]:
    out = {}
    for name in PACKAGES:
        try:
            out[name] = importlib.metadata.version(name)
        except importlib.metadata.PackageNotFoundError:
            out[name] = None
    return out


def _fsync_dir(path: Path) -> None:
    try:  # makes the rename durable; not possible on every platform
        fd = os.open(path, os.O_RDONLY)
        try:
            os.fsync(fd)
        finally:
            os.close(fd)
    except OSError:
        pass


def _atomic_write(path: Path, write: Any) -> None:
    """write(file) into a temp file next to `path`, fsync, then rename over `path`."""
    tmp = path.with_name(f".{path.name}.tmp-{os.getpid()}")
    try:
        with open(tmp, "wb") as f:
            write(f)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    finally:
        if tmp.exists():
            tmp.unlink()
    _fsync_dir(path.parent)


def manifest_file(out_dir: str | os.PathLike) -> Path | None:
    """The folder's manifest: `_manifest.jsonl`, or `manifest.jsonl` in a folder stored
    before the rename; None when it has neither."""
    out = Path(out_dir)
    names = [n for n in (MANIFEST, LEGACY_MANIFEST) if (out / n).is_file()]
    if len(names) == 2:
        raise StorageError(f"{out}: holds both {MANIFEST} and {LEGACY_MANIFEST}; keep the one "
                           f"that lists the chunks (rename it to {MANIFEST}), delete the other")
    return out / names[0] if names else None


def read_manifest(out_dir: str | os.PathLike) -> tuple[dict, dict[str, dict], int]:
    """(header, chunk entries by id, byte length of the intact lines). The last line is
    dropped if it is torn (unparseable, or without its newline: a kill mid-append); a bad
    line before it is corruption."""
    path = manifest_file(out_dir) or Path(out_dir) / MANIFEST
    try:
        data = path.read_bytes()
    except OSError as e:
        raise StorageError(f"{path}: cannot read the manifest ({e.strerror or e})") from None
    pieces = data.split(b"\n")  # the last piece is what follows the final newline
    last_text = max((i for i, p in enumerate(pieces) if p.strip()), default=-1)
    entries, good, offset = [], 0, 0
    for i, line in enumerate(pieces):
        end = offset + len(line) + 1
        if line.strip():
            try:
                if i == len(pieces) - 1:
                    raise ValueError("no newline")
                entry = json.loads(line)
                if not isinstance(entry, dict):
                    raise ValueError("not an object")
            except ValueError:
                if i < last_text:
                    raise StorageError(f"{path}: line {i + 1} is corrupt") from None
                break  # torn last line
            entries.append(entry)
        if i < len(pieces) - 1:
            good = end
        offset = end
    if not entries or entries[0].get("kind") != "header":
        raise StorageError(f"{path}: no header line; not a sweep output folder "
                           f"(use --force to overwrite it)")
    chunks = {e["chunk"]: e for e in entries[1:] if e.get("kind") == "chunk"}
    return entries[0], chunks, good


def _append_line(path: Path, entry: dict) -> None:
    with open(path, "ab") as f:
        f.write(json.dumps(entry, sort_keys=True).encode() + b"\n")
        f.flush()
        os.fsync(f.fileno())


def _spec_diff(old: dict, new: dict) -> list[str]:
    """'[table] key' for every value that differs between two specs."""
    changed = []
    for table in sorted(set(old) | set(new)):
        a, b = old.get(table, {}), new.get(table, {})
        for key in sorted(set(a) | set(b)):
            if a.get(key) != b.get(key):
                changed.append(f"[{table}] {key}")
    return changed


class Store:
    """An open output folder. `done` holds the ids of chunks already on disk."""

    def __init__(self, out_dir: Path, header: dict, done: dict[str, dict],
                 resume_note: dict | None = None, code_changed: tuple | None = None,
                 manifest: Path | None = None):
        self.out_dir, self.header = out_dir, header
        self.manifest_path = manifest or out_dir / MANIFEST  # a legacy folder keeps its name
        self.entries = dict(done)
        self._ids: dict[str, set[str]] = {}
        self._resume_note = resume_note  # written before this session's first chunk
        # (stored, now) when this resume runs other outcome-deciding code than the header's
        self.code_changed = code_changed

    @property
    def done(self) -> set[str]:
        return set(self.entries)

    def check_plan(self, whole: list[Chunk]) -> None:
        """Refuse a folder whose stored chunks are not those of this study's whole plan (no
        --limit): a chunk id or stored episode the plan lacks means the study's episodes
        changed since (a changed default, say), and would mix another study's rows in."""
        planned = {c.chunk_id: c for c in whole}
        for chunk_id in sorted(self.entries):
            if chunk_id not in planned:
                raise StorageError(
                    f"{self.out_dir}: stored chunk {chunk_id} is not in this study's plan: "
                    f"{_CHANGED}")
            foreign = self._stored(chunk_id) - {ep.episode_id for ep in planned[chunk_id].episodes}
            if foreign:
                raise StorageError(
                    f"{self.out_dir}: stored chunk {chunk_id} holds {len(foreign)} episodes the "
                    f"study no longer plans (e.g. {sorted(foreign)[0]}): {_CHANGED}")

    def missing(self, plan: list[Chunk]) -> list[Chunk]:
        """The chunks of `plan` not stored, or stored short: what a run of it has to do."""
        return [c for c in plan if c.chunk_id not in self.entries or self.short(c)]

    def short(self, chunk: Chunk) -> bool:
        """Whether stored chunk `chunk` lacks episodes this run plans for it (a run cut
        short by a smaller --limit, which stores a prefix of each chunk): then it is run
        again and replaces the stored one."""
        stored = self._stored(chunk.chunk_id)
        return not {ep.episode_id for ep in chunk.episodes} <= stored

    def _stored(self, chunk_id: str) -> set[str]:
        """The episode ids of a stored chunk (read once: a resume asks twice)."""
        if chunk_id not in self._ids:
            path = self.out_dir / self.entries[chunk_id]["file"]
            self._ids[chunk_id] = set(_read_chunk(path, ["episode_id"])["episode_id"])
        return self._ids[chunk_id]

    def write_chunk(self, chunk_id: str, frame: pd.DataFrame, replace: bool = False) -> None:
        """Write the chunk's rows (file first, then its manifest line, both fsynced).
        `replace`: the chunk is stored short (see `short`) and these rows replace it: the
        file is swapped atomically and the new manifest line, read last, wins."""
        if not _SAFE_ID.fullmatch(chunk_id):
            raise StorageError(f"chunk id {chunk_id!r} is not a plain name")
        if chunk_id in self.entries and not replace:
            raise StorageError(f"chunk {chunk_id} is already stored in {self.out_dir}")
        if "episode_id" not in frame.columns:
            raise StorageError(f"chunk {chunk_id}: results need an 'episode_id' column")
        name = f"chunk-{chunk_id}.parquet"
        try:
            _atomic_write(self.out_dir / name, lambda f: frame.to_parquet(f, index=False))
            entry = {"kind": "chunk", "chunk": chunk_id, "file": name, "rows": len(frame),
                     "episodes": int(frame["episode_id"].nunique())}
            if self._resume_note is not None:
                _append_line(self.manifest_path, self._resume_note)
                self._resume_note = None
            _append_line(self.manifest_path, entry)
        except OSError as e:
            raise StorageError(f"{self.out_dir}: cannot write chunk {chunk_id} "
                               f"({e.strerror or e})") from None
        self.entries[chunk_id] = entry
        self._ids.pop(chunk_id, None)

    def results(self) -> pd.DataFrame:
        return load_results(self.out_dir)


_CHANGED = ("its designs or terrains resolve differently now than when it was stored; "
            "--force to start over, or another folder")


def _prepare_dir(out: Path) -> None:
    if out.exists() and not out.is_dir():
        raise StorageError(f"{out}: exists and is not a folder")
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        raise StorageError(f"{out}: cannot create the output folder ({e.strerror or e})") \
            from None
    if not os.access(out, os.W_OK | os.X_OK):
        raise StorageError(f"{out}: the output folder is read-only")


def _wipe(out: Path) -> None:
    """Remove what a sweep wrote (manifest, chunks, temp files), nothing else."""
    for p in out.iterdir():
        ours = p.name in (MANIFEST, LEGACY_MANIFEST) or p.name.startswith(
            ("chunk-", ".chunk-", f".{MANIFEST}", f".{LEGACY_MANIFEST}"))
        if ours and p.is_file():
            p.unlink()
        elif ours and p.is_dir():
            shutil.rmtree(p)


def open_store(out_dir: str | os.PathLike, study: Any, backend: str, device: str,
               chunk_size: int, resume: bool = False, force: bool = False,
               plan: list[Chunk] | None = None) -> Store:
    """Open `out_dir` for `study` (a validated sweep.study.Study). A folder that already
    holds a manifest is refused unless `resume` (same study, chunk size and backend: the
    finished chunks are kept) or `force` (the old results are deleted). With `plan` (the
    chunks this run asks for), one that holds all of them whole for the same study, chunk
    size and backend is opened as a resume with nothing to run, not refused."""
    if not isinstance(chunk_size, int) or isinstance(chunk_size, bool) or chunk_size < 1:
        raise StorageError(f"chunk size must be a positive integer, got {chunk_size!r}")
    out = Path(out_dir)
    _prepare_dir(out)
    now = datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds")
    header = {"kind": "header", "schema": SCHEMA_VERSION, "study_hash": study.study_hash,
              "study_name": study.name, "seed": study.seed, "chunk_size": chunk_size,
              "backend": backend, "device": device, "versions": package_versions(),
              "code": code_fingerprint(), "created": now, "spec": study.spec_dict}
    try:
        if manifest_file(out) and not force:
            if not resume:
                _refuse_or_finished(out, header, plan)
            return _resume(out, header)
        _wipe(out)
        _atomic_write(out / MANIFEST,
                      lambda f: f.write(json.dumps(header, sort_keys=True).encode() + b"\n"))
    except OSError as e:
        raise StorageError(f"{out}: cannot write the output folder ({e.strerror or e})") \
            from None
    return Store(out, header, {})


def _refuse_or_finished(out: Path, new: dict, plan: list[Chunk] | None) -> None:
    """Return (open it as a resume: nothing to run) if the folder holds all of `plan` for
    the same study, chunk size and backend; otherwise refuse, saying what it holds."""
    old, chunks, _ = read_manifest(out)
    if old.get("study_hash") != new["study_hash"]:
        held = f"results of study {old.get('study_name')!r}"
    elif any(old.get(k) != new[k] for k in ("schema", "chunk_size", "backend")):
        held = (f"results of the same study stored with backend {old.get('backend')!r}, "
                f"chunk size {old.get('chunk_size')}")
    else:
        missing = None if plan is None else Store(out, old, chunks).missing(plan)
        if missing == []:
            return
        raise StorageError(f"{out}: already holds " + (
            "results of the same study" if missing is None else f"an unfinished run of the "
            f"same study ({len(plan) - len(missing)} of {len(plan)} chunks done)") +
            "; resume it (--resume), overwrite it (--force) or choose another folder")
    raise StorageError(f"{out}: already holds {held}; overwrite them (--force) or choose "
                       f"another folder")


def _resume(out: Path, new: dict) -> Store:
    old, chunks, good = read_manifest(out)
    problems = []
    if old.get("schema") != SCHEMA_VERSION:
        problems.append(f"storage schema {old.get('schema')} -> {SCHEMA_VERSION}")
    if old.get("study_hash") != new["study_hash"]:
        diff = _spec_diff(old.get("spec", {}), new["spec"]) or ["the study"]
        problems.append("the study changed: " + ", ".join(diff))
    for key in ("chunk_size", "backend"):
        if old.get(key) != new[key]:
            problems.append(f"{key} {old.get(key)!r} -> {new[key]!r}")
    if problems:
        raise StorageError(f"{out}: cannot resume: {'; '.join(problems)}; run with the "
                           f"original settings, or --force to start over")
    for cid, entry in chunks.items():
        if not (out / entry["file"]).is_file():
            raise StorageError(f"{out}: chunk file {entry['file']} listed in the manifest is "
                               f"missing; --force to start over")
    for stale in out.glob(".*.tmp-*"):  # left by a process killed mid-write: never data
        stale.unlink(missing_ok=True)
    # Cut a torn last line so the next append starts on a line of its own; who resumed
    # (device, versions) is noted with its first chunk: a resume with nothing to run
    # leaves the manifest as it was.
    manifest = manifest_file(out)
    if manifest.stat().st_size != good:
        with open(manifest, "r+b") as f:
            f.truncate(good)
            os.fsync(f.fileno())
    note = {"kind": "resume", "created": new["created"], "device": new["device"],
            "versions": new["versions"], "code": new["code"]}
    stored = old.get("code")
    changed = None if same_code(stored, new["code"]) else (stored, new["code"])
    return Store(out, old, chunks, note, changed, manifest)


def _read_chunk(path: Path, columns: list[str] | None) -> pd.DataFrame:
    """A listed chunk's rows. Chunks are written whole, so one that is gone or will not
    parse was lost or damaged afterwards: say which file, not pyarrow's traceback."""
    import pyarrow  # pandas' Parquet engine; imported here to name its error type

    if not path.is_file():
        raise StorageError(f"{path.parent}: chunk file {path.name} listed in the manifest is "
                           f"missing")
    try:
        return pd.read_parquet(path, columns=columns)
    except (pyarrow.ArrowException, OSError) as e:
        raise StorageError(f"{path.parent}: chunk file {path.name} listed in the manifest is "
                           f"unreadable ({type(e).__name__}: {e}); restore it from a copy, or "
                           f"delete it and its manifest line to run that chunk again") from None


def load_results(out_dir: str | os.PathLike, columns: list[str] | None = None) -> pd.DataFrame:
    """All rows of the chunks the manifest lists (stray and temp files are ignored); with
    `columns`, only those columns are read."""
    out = Path(out_dir)
    _, chunks, _ = read_manifest(out)
    frames = [_read_chunk(out / entry["file"], columns) for entry in chunks.values()]
    return pd.concat(frames, ignore_index=True) if frames else pd.DataFrame()


def load_tree(out_dir: str | os.PathLike) -> pd.DataFrame:
    """The rows of every run stored under `out_dir` (itself or any folder below holding a
    manifest: an envelope's pass folders); empty when there is none."""
    frames = [load_results(root) for root, _, files in sorted(os.walk(out_dir))
              if {MANIFEST, LEGACY_MANIFEST} & set(files)]
    return pd.concat(frames, ignore_index=True) if frames else pd.DataFrame()
