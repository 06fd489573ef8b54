"""The head's sections: ``head.asset``, ``head.identity``, the strand hair
(``head.hair``, ``head.brows``, ``head.beard``) and ``zones``."""

from __future__ import annotations

import json
import zipfile
from pathlib import Path
from typing import Any

from pipeline.config.checker import Checker, is_file
from pipeline.config.messages import KeyPath, hint
from pipeline.config.person import ANCESTRIES, Grooming, Identity, is_macro_target
from pipeline.config.sections import BEARD, BROWS, CONFIG, HAIR, IDENTITY, ZONE
from pipeline.config.spec import keys_of
from pipeline.config.types import ZoneConfig, default_head
from pipeline.errors import excerpt
from pipeline.files import UnreadableText, read_text_bounded

HEAD = (CONFIG.fields or {})["head"]
MAX_LANDMARKS_BYTES = 1 << 20
"""``landmarks.json`` is at most 1 MiB (the packaged head's is a few kB)."""


def head(ck: Checker, value: Any, base_dir: Path) -> tuple[str, Identity, Grooming]:
    """``head``: the asset folder (the packaged head without ``asset``), the person and
    their hair. ``value`` is what the config wrote (``{}`` where it left ``head`` out)."""
    if value is None:  # it would silently swap a base's head for the packaged one
        ck.fail(
            ("head",),
            "expected a mapping (asset, identity), got nothing; leave 'head' out for the "
            "packaged head",
        )
    spec = ck.section(HEAD, value, ("head",))
    asset = _asset(ck, spec["asset"], base_dir) if "asset" in spec else str(default_head())
    person = identity(ck, spec.get("identity"), ("head", "identity"), asset)
    return asset, person, grooming(ck, spec)


def grooming(ck: Checker, head_spec: dict[str, Any]) -> Grooming:
    """``head.hair``, ``head.brows`` and ``head.beard``: each a style name or a mapping
    (``pipeline.config.person.Grooming``'s fields)."""
    fields: dict[str, Any] = {}
    for key, spec, names in (
        ("hair", HAIR, {"style": "hair", "seed": "seed", "length": "length", "density": "density"}),
        ("brows", BROWS, {"style": "brows", "density": "brow_density"}),
        ("beard", BEARD, {"style": "beard", "length": "beard_length", "density": "beard_density"}),
    ):
        if key not in head_spec:
            continue
        value, path = head_spec[key], ("head", key)
        name_form, mapping_form = spec.options
        if isinstance(value, str):
            style = ck.check(name_form, value, path)
            if style is not None:
                fields[names["style"]] = style
            continue
        written = ck.section(mapping_form, value, path)
        for field_key, attr in names.items():
            if field_key in written:
                checked = ck.get(mapping_form, written, field_key, path)
                if checked is not None:
                    fields[attr] = checked
    return Grooming(**fields)


def _asset(ck: Checker, value: Any, base_dir: Path) -> str:
    """``head.asset``: a folder holding ``asset.json`` ("" and a problem if not)."""
    path: KeyPath = ("head", "asset")
    resolved = ck.path(value, path, ck.folder(path, base_dir))
    if resolved is None:
        return ""
    if not is_file(resolved / "asset.json"):
        ck.fail(path, f"no head asset at {excerpt(str(resolved))} (asset.json missing)")
    return str(resolved)


def landmark_names(asset: str) -> frozenset[str] | None:
    """The named landmarks of the asset folder ``asset`` (its ``landmarks.json``, none
    without one, as the rig reads it), or None where they cannot be known: no asset, or
    a file that is not a small JSON mapping (the rig build reports that)."""
    if not asset or not is_file(Path(asset) / "asset.json"):
        return None
    path = Path(asset) / "landmarks.json"
    if not is_file(path):
        return frozenset()
    try:
        data = json.loads(read_text_bounded(path, MAX_LANDMARKS_BYTES))
    except (UnreadableText, ValueError, RecursionError):
        return None
    named = data.get("named", {}) if isinstance(data, dict) else None
    return frozenset(named) if isinstance(named, dict) else None


def identity(ck: Checker, value: Any, path: KeyPath, asset: str = "") -> Identity:
    """``head.identity``: a seed (None: the base head), the fields written explicitly (the
    ancestry weights scaled to sum 1) and the local targets, named as the asset's
    ``people.npz`` names them."""
    spec = ck.section(IDENTITY, value, path)
    seed = ck.get(IDENTITY, spec, "seed", path) if "seed" in spec else None
    fields = []
    for key in spec:
        if key not in ("seed", "ancestry", "targets") and key in keys_of(IDENTITY):
            number = ck.get(IDENTITY, spec, key, path)
            if number is not None:
                fields.append((key, number))
    if "ancestry" in spec:
        fields += _ancestry(ck, spec["ancestry"], path + ("ancestry",))
    targets = (
        _targets(ck, spec.get("targets"), path + ("targets",), asset) if "targets" in spec else ()
    )
    return Identity(seed, tuple(fields), targets)


def _ancestry(ck: Checker, value: Any, path: KeyPath) -> list[tuple[str, float]]:
    """``identity.ancestry``: every ancestry's weight, scaled to sum 1."""
    section = (IDENTITY.fields or {})["ancestry"]
    spec = ck.section(section, value, path)
    weights = {
        name: ck.get(section, spec, name, path) if name in spec else 0.0 for name in ANCESTRIES
    }
    if any(w is None for w in weights.values()):
        return []
    total = sum(weights.values())
    if total <= 0.0:
        ck.fail(path, "the ancestry weights sum to 0; give at least one a weight above 0")
        return []
    return [(name, w / total) for name, w in weights.items()]


def _targets(ck: Checker, value: Any, path: KeyPath, asset: str) -> tuple[tuple[str, float], ...]:
    """``identity.targets``: name -> weight, each name one of the asset's."""
    item = (IDENTITY.fields or {})["targets"].item
    known = people_targets(asset) if asset else None
    out = []
    for name, weight in ck.mapping(value, path).items():
        if known is not None and name not in known:
            extra = hint(str(name), sorted(known)) or ""
            where = "has no people.npz" if not known else "has no such target"
            ck.fail(
                path + (name,), f"unknown target {excerpt(str(name))}: the asset {where}{extra}"
            )
            continue
        checked = ck.check(item, weight, path + (name,))
        if checked is not None:
            out.append((str(name), float(checked)))
    return tuple(sorted(out))


def people_targets(asset: str) -> frozenset[str] | None:
    """The local target names of the asset folder's ``people.npz`` (empty without one),
    or None where they cannot be known (no asset, an unreadable file)."""
    path = Path(asset) / "people.npz"
    if not is_file(Path(asset) / "asset.json"):
        return None
    if not is_file(path):
        return frozenset()
    try:
        with zipfile.ZipFile(path) as archive:
            member = archive.read("targets.npy")
    except (OSError, KeyError, zipfile.BadZipFile):
        return None
    # A 1-D uint8 .npy (version 1): 10 bytes, then the header, then the raw bytes.
    if not member.startswith(b"\x93NUMPY\x01") or len(member) < 10:
        return None
    start = 10 + int.from_bytes(member[8:10], "little")
    names = member[start:].decode(errors="replace").split("\n")
    return frozenset(n for n in names if not is_macro_target(n))


def zones(ck: Checker, value: Any) -> tuple[ZoneConfig, ...]:
    """``zones``: named deformation zones, each a rectangle or a triangle (or a group)."""
    out = []
    for name, raw in ck.mapping(value, ("zones",)).items():
        path: KeyPath = ("zones", name)
        if ck.name(name, path) is None:
            continue
        spec = ck.section(ZONE, raw, path)
        zone = _zone(ck, spec, path)
        if zone is not None:
            out.append(ZoneConfig(name, **zone, where=ck.where(path)))
    return tuple(out)


def _zone(ck: Checker, spec: dict[str, Any], path: KeyPath) -> dict[str, Any] | None:
    """A zone's fields (None: no valid shape); a rectangle needs x, up and depth, a
    triangle three corners that are not collinear, unless a group picks the vertices."""
    feather = ck.get(ZONE, spec, "feather", path)
    shape = ck.get(ZONE, spec, "shape", path)
    group = ck.get(ZONE, spec, "group", path) if "group" in spec else None
    fields: dict[str, Any] = {"shape": shape, "group": group}
    if feather is not None:
        fields["feather"] = feather
    if shape == "rectangle" and group is None:
        for key in ("x", "up", "depth"):
            if key not in spec:
                ck.fail(path, f"a rectangle zone needs '{key}' (or a 'group')")
        for key in ("x", "up"):
            fields[key] = ck.get(ZONE, spec, key, path) if key in spec else None
    if shape == "triangle":
        corners = ck.get(ZONE, spec, "points", path)
        if corners is not None:
            (ax, ay), (bx, by), (cx, cy) = corners
            if abs((bx - ax) * (cy - ay) - (by - ay) * (cx - ax)) < 1e-12:
                ck.fail(path + ("points",), "the triangle's corners are collinear")
            else:
                fields["points"] = corners
    if "depth" in spec:
        fields["depth"] = ck.get(ZONE, spec, "depth", path)
    elif group is None and shape is not None:
        ck.fail(path, "a zone needs a 'depth' range [z_min, z_max] (or a 'group')")
    return fields if shape is not None else None
