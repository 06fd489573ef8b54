"""The rig's disk cache: derived arrays computed once per input, read back as npz.

Entries are the records of ``pipeline.face.records`` (frozen dataclasses of arrays,
strings and numbers, nested), stored as one uncompressed ``.npz`` per entry: the arrays
under numbered names and a JSON tree ``__tree__`` that says which record holds which.
Only the record types of ``RECORDS`` are rebuilt from the tree, and ``np.load`` runs
without pickles, so a cache file can hold nothing but data.

An entry is named ``<kind>-<key>.npz``, where ``key`` is a hash of everything the entry
was derived from (``digest``), so a changed input is a new name and an old entry is
never read for it. Entries are written atomically (``pipeline.files.atomic_write``); one
that cannot be read or decoded is deleted and rebuilt.

Where: ``$MIMIKA_CACHE_DIR`` if set, else ``$XDG_CACHE_HOME/mimika``, else
``~/.cache/mimika``. ``MIMIKA_CACHE=0`` (or ``run-pipeline --no-cache``) turns the cache
off: every build computes everything and writes nothing. This folder is the one place
outside a job's output folder that a job writes to.
"""

from __future__ import annotations

import dataclasses
import hashlib
import io
import json
import os
import zipfile
from collections.abc import Callable, Iterable
from pathlib import Path
from typing import Any, TypeVar

import numpy as np

from pipeline import files
from pipeline.errors import OutputError
from pipeline.face import attach, records

DIR_VARIABLE = "MIMIKA_CACHE_DIR"
SWITCH_VARIABLE = "MIMIKA_CACHE"
OFF_VALUES = ("0", "false", "no", "off")
"""Values of ``MIMIKA_CACHE`` that turn the cache off (any case)."""
TREE = "__tree__"
"""The npz member holding the entry's JSON tree (arrays are ``a0``, ``a1``, ...)."""
RECORDS: dict[str, type] = {
    cls.__name__: cls
    for cls in (
        records.MeshPart,
        records.MuscleArrays,
        records.MovingPart,
        records.JawArrays,
        records.EyelidArrays,
        attach.SkinBinding,
    )
}
"""Record types an entry may hold, by class name."""

T = TypeVar("T")


def enabled() -> bool:
    """Whether the cache is on (``MIMIKA_CACHE`` is not one of ``OFF_VALUES``)."""
    return os.environ.get(SWITCH_VARIABLE, "1").strip().lower() not in OFF_VALUES


def directory() -> Path:
    """The cache folder (``MIMIKA_CACHE_DIR``, ``XDG_CACHE_HOME/mimika``, ``~/.cache/mimika``)."""
    chosen = os.environ.get(DIR_VARIABLE)
    if chosen:
        return Path(chosen).expanduser()
    xdg = os.environ.get("XDG_CACHE_HOME")
    return (Path(xdg).expanduser() if xdg else Path.home() / ".cache") / "mimika"


def digest(parts: Iterable[bytes | str]) -> str:
    """Hex SHA-256 of ``parts`` in order, each prefixed with its length (so no two
    different sequences of parts hash alike)."""
    h = hashlib.sha256()
    for part in parts:
        data = part.encode() if isinstance(part, str) else part
        h.update(len(data).to_bytes(8, "little"))
        h.update(data)
    return h.hexdigest()


def source_digest(paths: Iterable[Path], versions: Iterable[str] = ()) -> str:
    """The code version of a derivation: a ``digest`` of the source files that compute
    it and of the installed versions of ``versions`` (packages whose results it keeps),
    so an edit to the code or an upgrade makes new entries."""
    from importlib import metadata

    parts: list[bytes | str] = []
    for path in paths:
        parts += [Path(path).name, Path(path).read_bytes()]
    for package in versions:
        parts += [package, metadata.version(package)]
    return digest(parts)


def path_of(kind: str, key: str) -> Path:
    """Where the entry ``kind`` with ``key`` lives."""
    return directory() / f"{kind}-{key}.npz"


def _encode(value: Any, arrays: list[np.ndarray]) -> Any:
    if isinstance(value, np.ndarray):
        arrays.append(value)
        return {"array": len(arrays) - 1}
    name = type(value).__name__
    if RECORDS.get(name) is type(value):
        fields = dataclasses.fields(value)
        return {
            "record": name,
            "fields": {f.name: _encode(getattr(value, f.name), arrays) for f in fields},
        }
    if isinstance(value, tuple):
        return {"tuple": [_encode(v, arrays) for v in value]}
    if value is None or isinstance(value, bool | int | float | str):
        return {"value": value}
    raise TypeError(f"the rig cache cannot store a {type(value).__name__}")


def _decode(node: dict, arrays: dict[str, np.ndarray]) -> Any:
    if "array" in node:
        return records.frozen(arrays[f"a{int(node['array'])}"])
    if "record" in node:
        cls = RECORDS[node["record"]]
        return cls(**{name: _decode(v, arrays) for name, v in node["fields"].items()})
    if "tuple" in node:
        return tuple(_decode(v, arrays) for v in node["tuple"])
    return node["value"]


def encode(value: Any) -> bytes:
    """``value`` (records, tuples of them, arrays, plain values) as npz bytes."""
    arrays: list[np.ndarray] = []
    tree = json.dumps(_encode(value, arrays))
    buffer = io.BytesIO()
    members = {f"a{k}": np.ascontiguousarray(a) for k, a in enumerate(arrays)}
    np.savez(buffer, **members, **{TREE: np.frombuffer(tree.encode(), np.uint8)})
    return buffer.getvalue()


def decode(path: Path) -> Any:
    """The value ``encode`` stored in the file ``path``, every array read-only.

    Raises ``OSError``, ``ValueError``, ``KeyError``, ``TypeError`` or
    ``zipfile.BadZipFile`` for a file that is not a whole, valid entry (zip members
    carry a CRC, so a changed byte is found too).
    """
    with np.load(path, allow_pickle=False) as data:
        arrays = {name: data[name] for name in data.files}
    tree = json.loads(bytes(arrays.pop(TREE)).decode())
    return _decode(tree, arrays)


UNREADABLE = (OSError, ValueError, KeyError, TypeError, EOFError, zipfile.BadZipFile)
"""What reading a damaged entry raises (``decode``); such an entry is rebuilt."""


def cached(kind: str, key: str, build: Callable[[], T]) -> T:
    """The entry ``kind``/``key`` from the cache, or ``build()``, stored for next time.

    With the cache off, just ``build()``. A damaged entry is deleted and rebuilt; a
    failed write (read-only or full disk) leaves the result uncached, never fails the
    caller.
    """
    if not enabled():
        return build()
    path = path_of(kind, key)
    if path.is_file():
        try:
            return decode(path)
        except UNREADABLE:
            path.unlink(missing_ok=True)
    value = build()
    try:
        data = encode(value)
        files.atomic_write(path, lambda tmp: tmp.write_bytes(data))
    except (OSError, OutputError):  # a cache that cannot be written is only slower
        pass
    return value
