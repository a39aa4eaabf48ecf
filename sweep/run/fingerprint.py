"""A fingerprint of the source that decides an episode's outcome, for the manifest.

The study hash covers what a study asks for and package versions cover the libraries, but
neither sees an edit to the controller or the models: results stored before such an edit
and resumed after it would mix two codes in one table. Hashing the packages that build,
control and judge an episode (`controller_jax`, `models`, `sweep/sim`: nothing else lives
there) lets a resume say so, and a replay explain a mismatch.

What is hashed is each file's meaning, not its bytes: Python as its syntax tree without
docstrings, MJCF without XML comments, TOML as parsed. So a comment, a docstring or a line
break does not flag a resume; any change to a statement, a literal or an attribute does.
The tree is written out here, in the form Python 3.11's `ast.dump` gives, not by the
running Python's `ast.dump`: that form changes between versions (3.12 adds `type_params=[]`
to every function, 3.13 drops empty fields), so the device host's Python 3.12 had given
the same code another fingerprint.
"""
from __future__ import annotations

import ast
import hashlib
import json
import tomllib
import xml.etree.ElementTree as ET
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
# every file that builds, controls or judges an episode, and nothing else
PACKAGES = ("controller_jax", "models", "sweep/sim")
SUFFIXES = (".py", ".xml", ".toml")


def source_files(root: Path = ROOT) -> list[Path]:
    files = []
    for package in PACKAGES:
        for path in sorted((root / package).rglob("*")):
            if path.suffix not in SUFFIXES or not path.is_file() or "__pycache__" in path.parts:
                continue
            files.append(path)
    return files


def _without_docstrings(tree: ast.AST) -> ast.AST:
    for node in ast.walk(tree):
        body = getattr(node, "body", None)
        if (isinstance(node, (ast.Module, ast.ClassDef, ast.FunctionDef, ast.AsyncFunctionDef))
                and body and isinstance(body[0], ast.Expr)
                and isinstance(body[0].value, ast.Constant) and isinstance(body[0].value.value, str)):
            node.body = body[1:]
    return tree


# Python 3.12 gave these a last field, `type_params`, which its ast.dump writes even empty
TYPE_PARAMS = (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)
_MISSING = object()  # a field a hand-built node lacks: ast.dump leaves it out


def dump_tree(node, as_312: bool = False) -> str:
    """`ast.dump(node)` as Python 3.11 writes it, on any Python; `as_312`: as Python 3.12
    writes it (what the device host's fingerprint hashed before this function)."""
    if isinstance(node, list):
        return "[" + ", ".join(dump_tree(x, as_312) for x in node) + "]"
    if not isinstance(node, ast.AST):
        return repr(node)
    fields = []
    for name in node._fields:
        value = getattr(node, name, _MISSING)
        if value is _MISSING or (name == "type_params" and not value):
            continue
        if value is None and getattr(type(node), name, ...) is None:
            continue  # an optional field left out, as 3.11 leaves it out
        fields.append(f"{name}={dump_tree(value, as_312)}")
    if as_312 and isinstance(node, TYPE_PARAMS) and not getattr(node, "type_params", None):
        fields.append("type_params=[]")
    return f"{type(node).__name__}({', '.join(fields)})"


def _meaning(path: Path, as_312: bool = False) -> bytes:
    """What of a file can change an outcome; a file that does not parse counts by its bytes
    (it fails the run anyway)."""
    data = path.read_bytes()
    try:
        if path.suffix == ".py":
            return dump_tree(_without_docstrings(ast.parse(data)), as_312).encode()
        if path.suffix == ".xml":
            return ET.canonicalize(data.decode(), with_comments=False).encode()
        if path.suffix == ".toml":
            return json.dumps(tomllib.loads(data.decode()), sort_keys=True, default=str).encode()
    except (SyntaxError, ValueError, ET.ParseError, tomllib.TOMLDecodeError):
        pass
    return data


def _digest(root: Path, content) -> str:
    h = hashlib.sha256()
    for path in source_files(root):
        h.update(path.relative_to(root).as_posix().encode() + b"\0")
        h.update(content(path) + b"\0")
    return h.hexdigest()[:16]


def code_fingerprint(root: Path = ROOT) -> str:
    """16 hex digits of sha256 over the outcome-deciding files' paths and meanings."""
    return _digest(root, _meaning)


def byte_fingerprint(root: Path = ROOT) -> str:
    """The fingerprint folders stored before it hashed meaning carry: over the bytes."""
    return _digest(root, Path.read_bytes)


def python312_fingerprint(root: Path = ROOT) -> str:
    """The fingerprint Python 3.12 (the device host's) gave before `dump_tree`: over its
    `ast.dump`."""
    return _digest(root, lambda path: _meaning(path, as_312=True))


def legacy_fingerprints(root: Path = ROOT) -> set[str]:
    """What earlier fingerprinting wrote for this code: over the bytes, and under Python
    3.12's `ast.dump`."""
    return {byte_fingerprint(root), python312_fingerprint(root)}


def same_code(stored: str | None, now: str, root: Path = ROOT) -> bool:
    """Whether a stored fingerprint is this code's (`now`, its code_fingerprint), or what
    earlier fingerprinting wrote for this code (`legacy_fingerprints`)."""
    return stored is not None and (stored == now or stored in legacy_fingerprints(root))
