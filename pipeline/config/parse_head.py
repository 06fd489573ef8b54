"""The head's sections: ``head.asset``, ``head.identity`` and ``zones``."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from pipeline.config.checker import Checker, is_file
from pipeline.config.messages import KeyPath
from pipeline.config.person import Identity
from pipeline.config.sections import CONFIG, IDENTITY, ZONE
from pipeline.config.spec import keys_of
from pipeline.config.types import ZoneConfig, default_head
from pipeline.errors import excerpt
from pipeline.files import UnreadableText, read_text_bounded

HEAD = (CONFIG.fields or {})["head"]
MAX_LANDMARKS_BYTES = 1 << 20
"""``landmarks.json`` is at most 1 MiB (the packaged head's is a few kB)."""


def head(ck: Checker, value: Any, base_dir: Path) -> tuple[str, Identity]:
    """``head``: the asset folder (the packaged head without ``asset``) and the person.
    ``value`` is what the config wrote (``{}`` where it left ``head`` out)."""
    if value is None:  # it would silently swap a base's head for the packaged one
        ck.fail(
            ("head",),
            "expected a mapping (asset, identity), got nothing; leave 'head' out for the "
            "packaged head",
        )
    spec = ck.section(HEAD, value, ("head",))
    asset = _asset(ck, spec["asset"], base_dir) if "asset" in spec else str(default_head())
    return asset, identity(ck, spec.get("identity"), ("head", "identity"))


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


def identity(ck: Checker, value: Any, path: KeyPath) -> Identity:
    """``head.identity``: a seed (None: the base head) and the fields written explicitly."""
    spec = ck.section(IDENTITY, value, path)
    seed = ck.get(IDENTITY, spec, "seed", path) if "seed" in spec else None
    fields = []
    for key in spec:
        if key != "seed" and key in keys_of(IDENTITY):
            number = ck.get(IDENTITY, spec, key, path)
            if number is not None:
                fields.append((key, number))
    return Identity(seed, tuple(fields))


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
