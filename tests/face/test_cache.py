"""The rig's disk cache (pipeline.face.cache): a hit is the uncached build bit for bit,
a damaged entry is rebuilt, and every input is part of the key."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import numpy as np
import pytest
from face_helpers import face_config, make_face_asset
from helpers import REPO

from pipeline import config
from pipeline.face import cache, rig
from pipeline.face.records import Rig

MUSCLES = "{defaults: true, muscles: {zygomatic_major_left: {pull: 0.02}}}"
"""The default muscles, jaw and lids on the toy face: every record kind the cache stores."""


def assert_identical(a, b, where: str = "rig") -> None:
    """``a`` and ``b`` equal field by field; arrays in dtype, shape and every byte."""
    if isinstance(a, np.ndarray):
        assert isinstance(b, np.ndarray), where
        assert a.dtype == b.dtype and a.shape == b.shape, where
        assert a.tobytes() == b.tobytes(), f"{where}: arrays differ"
        assert not b.flags.writeable, f"{where}: a cached array is writable"
    elif dataclasses.is_dataclass(a):
        assert type(a) is type(b), where
        for f in dataclasses.fields(a):
            assert_identical(getattr(a, f.name), getattr(b, f.name), f"{where}.{f.name}")
    elif isinstance(a, tuple | list):
        assert len(a) == len(b), where
        for k, (x, y) in enumerate(zip(a, b, strict=True)):
            assert_identical(x, y, f"{where}[{k}]")
    elif isinstance(a, dict):
        assert a.keys() == b.keys(), where
        for k in a:
            assert_identical(a[k], b[k], f"{where}[{k!r}]")
    else:
        assert type(a) is type(b) and a == b, f"{where}: {a!r} != {b!r}"


def entries(folder: Path) -> dict[str, Path]:
    """The cache folder's entries by kind (``rig``, ``meshes``)."""
    return {p.name.split("-")[0]: p for p in sorted(folder.glob("*.npz"))}


@pytest.fixture
def store(tmp_path, monkeypatch) -> Path:
    """A cache folder of this test only."""
    folder = tmp_path / "cache"
    monkeypatch.setenv(cache.DIR_VARIABLE, str(folder))
    monkeypatch.delenv(cache.SWITCH_VARIABLE, raising=False)
    return folder


@pytest.fixture
def face(tmp_path) -> Path:
    """A job on the toy face with a muscle, the jaw and the lids."""
    asset = make_face_asset(tmp_path / "face")
    path = tmp_path / "job.yaml"
    path.write_text(face_config(asset, tmp_path / "out", MUSCLES))
    return path


def test_cache_folder_follows_the_variables(monkeypatch, tmp_path):
    monkeypatch.delenv(cache.DIR_VARIABLE, raising=False)
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    assert cache.directory() == tmp_path / "xdg" / "mimika"
    monkeypatch.delenv("XDG_CACHE_HOME")
    monkeypatch.setenv("HOME", str(tmp_path / "home"))
    assert cache.directory() == tmp_path / "home" / ".cache" / "mimika"
    monkeypatch.setenv(cache.DIR_VARIABLE, str(tmp_path / "mine"))
    assert cache.directory() == tmp_path / "mine"
    for value, on in (("0", False), ("off", False), ("FALSE", False), ("1", True), ("", True)):
        monkeypatch.setenv(cache.SWITCH_VARIABLE, value)
        assert cache.enabled() is on


def test_real_head_from_the_cache_is_the_uncached_build_bit_for_bit(head, monkeypatch):
    """The session's cache holds the demo rig (the ``head`` fixture wrote or read it);
    a build now reads it back, and a build with the cache off derives it again."""
    cfg = config.load(REPO / "configs" / "happiness.yaml")
    folder, whole = rig.asset_digests(cfg)
    entry = cache.path_of("rig", cache.digest([rig.derivation_version(), whole]))
    assert entry.is_file()
    cached = rig.build(cfg)
    monkeypatch.setenv(cache.SWITCH_VARIABLE, "0")
    uncached = rig.build(cfg)
    assert isinstance(cached, Rig) and cached.muscles is not None and cached.eyelids is not None
    assert_identical(uncached, cached)
    assert_identical(uncached, head)


def test_toy_face_round_trip_writes_both_entries_and_reads_them_back(store, face):
    cfg = config.load(face)
    first = rig.build(cfg)
    found = entries(store)
    assert set(found) == {"meshes", "rig"}
    stamps = {kind: path.stat().st_mtime_ns for kind, path in found.items()}
    again = rig.build(cfg)
    assert {kind: p.stat().st_mtime_ns for kind, p in entries(store).items()} == stamps
    assert_identical(first, again)
    assert "zygomatic_major_left" in again.muscles.names and again.jaw is not None
    assert [p.name for p in again.parts] == [p.name for p in first.parts]


@pytest.mark.parametrize(
    "damage",
    [
        lambda data: data[: len(data) // 2],  # cut short
        lambda data: data[:200] + bytes([data[200] ^ 0xFF]) + data[201:],  # one byte flipped
        lambda data: b"not a zip file at all",
        lambda data: b"",
    ],
    ids=["truncated", "flipped-byte", "garbage", "empty"],
)
def test_damaged_entry_is_rebuilt(store, face, damage, monkeypatch):
    cfg = config.load(face)
    monkeypatch.setenv(cache.SWITCH_VARIABLE, "0")
    reference = rig.build(cfg)
    monkeypatch.delenv(cache.SWITCH_VARIABLE)
    rig.build(cfg)
    for kind, path in entries(store).items():
        path.write_bytes(damage(path.read_bytes()))
        rebuilt = rig.build(cfg)
        assert_identical(reference, rebuilt, kind)
        assert cache.decode(path) is not None  # rewritten whole
    assert len(list(store.iterdir())) == 2  # no temporaries left beside the entries


def test_entry_with_a_foreign_tree_is_rebuilt(store, face):
    """A readable npz whose tree names an unknown record, or that lacks an array, is no
    entry: it is rebuilt, never half-used."""
    cfg = config.load(face)
    reference = rig.build(cfg)
    path = entries(store)["rig"]
    with np.load(path) as data:
        arrays = {k: data[k] for k in data.files}
    tree = json.loads(bytes(arrays[cache.TREE]).decode())
    foreign = json.loads(json.dumps(tree))
    foreign["tuple"][3]["record"] = "Popen"
    np.savez(path, **{**arrays, cache.TREE: np.frombuffer(json.dumps(foreign).encode(), np.uint8)})
    with pytest.raises(KeyError):
        cache.decode(path)
    assert_identical(reference, rig.build(cfg))
    np.savez(path, **{k: v for k, v in arrays.items() if k != "a0"})
    with pytest.raises(KeyError):
        cache.decode(path)
    assert_identical(reference, rig.build(cfg))


def keys(cfg) -> tuple[str, str]:
    """The (meshes, rig) entry keys ``rig.build`` uses for ``cfg``."""
    folder, whole = rig.asset_digests(cfg)
    version = rig.derivation_version()
    return cache.digest([version, folder]), cache.digest([version, whole])


def test_every_input_changes_the_key(face, monkeypatch):
    base = config.load(face)
    meshes, derived = keys(base)
    text = face.read_text()
    # A mechanism's value: a new rig entry, the same meshes.
    face.write_text(text.replace("pull: 0.02", "pull: 0.021"))
    moved = keys(config.load(face))
    assert moved[0] == meshes and moved[1] != derived
    # A zone: likewise.
    face.write_text(
        text.replace(
            "mechanisms:",
            "zones: {z: {shape: rectangle, x: [-0.03, 0.03], up: [0.0, 0.05], depth: [0.0, 0.2]}}\n"
            "mechanisms:",
        )
    )
    assert keys(config.load(face))[1] != derived
    # The same config with its lines moved (only positions change): the same entries.
    face.write_text("# a comment moves every line\n" + text)
    assert keys(config.load(face)) == (meshes, derived)
    face.write_text(text)
    # One byte of one asset file: new meshes and a new rig.
    landmarks = Path(base.asset) / "landmarks.json"
    landmarks.write_text(landmarks.read_text() + " ")
    changed = keys(config.load(face))
    assert changed[0] != meshes and changed[1] != derived
    # The code that derives them: both new.
    monkeypatch.setattr(rig, "derivation_version", lambda: "another version")
    assert set(keys(config.load(face))).isdisjoint({meshes, derived, *changed})


def test_code_version_covers_the_derivation_sources(tmp_path):
    source = tmp_path / "rule.py"
    source.write_text("X = 1\n")
    before = cache.source_digest([source], ("numpy",))
    source.write_text("X = 2\n")
    assert cache.source_digest([source], ("numpy",)) != before
    assert cache.source_digest([source]) != cache.source_digest([source], ("numpy",))
    assert Path(rig.__file__) in rig.DERIVATION_SOURCES
    assert Path(cache.__file__) in rig.DERIVATION_SOURCES


def test_switched_off_writes_nothing(store, face, monkeypatch):
    monkeypatch.setenv(cache.SWITCH_VARIABLE, "0")
    built = rig.build(config.load(face))
    assert built.muscles is not None and not store.exists()


def test_unwritable_cache_only_costs_time(tmp_path, face, monkeypatch):
    blocker = tmp_path / "file"
    blocker.write_text("a file where the cache folder would be")
    monkeypatch.setenv(cache.DIR_VARIABLE, str(blocker / "cache"))
    monkeypatch.delenv(cache.SWITCH_VARIABLE, raising=False)
    cfg = config.load(face)
    monkeypatch.setenv(cache.SWITCH_VARIABLE, "0")
    reference = rig.build(cfg)
    monkeypatch.delenv(cache.SWITCH_VARIABLE)
    assert_identical(reference, rig.build(cfg))


def test_encode_refuses_what_it_could_not_read_back():
    with pytest.raises(TypeError, match="cannot store a dict"):
        cache.encode(({"a": 1},))
    with pytest.raises(TypeError, match="cannot store a (Posix|Windows)?Path"):
        cache.encode(Path("x"))
