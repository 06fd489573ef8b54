"""Fuzzing: mutants of the shipped configs and of the importer test files.

Every mutant either validates or fails with one ``file:line:col: ...`` line per
problem (exit 2 through the CLI): never another exception, never a hang (a per-case
alarm), never an echo of a huge value. Configs go through ``config.load``, the whole
validation a ``--dry-run`` does before the rig is built; a few go through the real CLI.
Where the validator accepts a mutant, the JSON Schema must accept it too, and a
mutation the schema can express (an unknown key, a number out of its declared range,
a wrong type for a number) must be refused by both.
"""

from __future__ import annotations

import copy
import json
import math
import re
import signal
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import jsonschema
import pytest
import yaml
from helpers import HEAD_ASSET, REPO
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from pipeline import config
from pipeline.errors import ConfigError
from pipeline.motion import importers, tracks

SHIPPED = sorted((REPO / "configs").glob("*.yaml")) + sorted(
    (REPO / "configs" / "examples").glob("*.yaml")
)
PROBLEM = re.compile(r"^[^\n]+?:\d+:\d+: [^\n]+$")
CASE_SECONDS = 10
"""A case that runs this long has hung (one takes about 20 ms)."""
SCHEMA = jsonschema.Draft202012Validator(config.json_schema())
FUZZ = settings(
    deadline=None,
    derandomize=True,
    database=None,
    suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow],
)


def _seed(path: Path, out: Path) -> dict[str, Any]:
    """A shipped config merged through its ``extends``, with paths made absolute."""
    data, _ = config.load_file(path)
    data["head"] = {"asset": str(HEAD_ASSET)}
    data["outputs"] = {**(data.get("outputs") or {}), "root": str(out)}
    return data


SEEDS = {p.name: _seed(p, Path("/nonexistent-fuzz-out")) for p in SHIPPED}


def _paths(value: Any, prefix: tuple = ()) -> Iterator[tuple]:
    yield prefix
    if isinstance(value, dict):
        for key, child in value.items():
            yield from _paths(child, prefix + (key,))
    elif isinstance(value, list):
        for i, child in enumerate(value):
            yield from _paths(child, prefix + (i,))


def _get(data: Any, path: tuple) -> Any:
    for part in path:
        data = data[part]
    return data


def _spec_at(path: tuple) -> config.Spec | None:
    """The declared spec of a config path (through sections, entries and lists)."""
    spec: config.Spec | None = config.CONFIG
    for part in path:
        if spec is None:
            return None
        if spec.kind == "any_of":
            spec = next((o for o in spec.options if o.kind in ("section", "list")), None)
            if spec is None:
                return None
        if spec.kind == "section":
            spec = (spec.fields or {}).get(str(part))
        elif spec.kind in ("entries", "list"):
            spec = spec.item
        else:
            return None
    return spec


class Hang(Exception):
    pass


def _alarm(signum, frame):
    raise Hang(f"a case ran over {CASE_SECONDS} s")


def _check(path: Path) -> config.JobConfig | None:
    """``config.load(path)`` under an alarm; the problems must be one short line each."""
    previous = signal.signal(signal.SIGALRM, _alarm)
    signal.alarm(CASE_SECONDS)
    try:
        return config.load(path)
    except ConfigError as exc:
        assert exc.problems
        for problem in exc.problems:
            assert PROBLEM.match(problem), problem[:300]
            assert len(problem) < 600 and "Traceback" not in problem, problem[:300]
        return None
    finally:
        signal.alarm(0)
        signal.signal(signal.SIGALRM, previous)


HOSTILE_NUMBERS = st.sampled_from(
    [0, -1, 1, 2, 10**400, -(10**400), 2**63, 0.5, -0.0, 1e308, -1e308, math.nan, math.inf]
)
HOSTILE_TEXT = st.sampled_from(
    [
        "",
        "x" * 100_000,
        "../../../../etc/passwd",
        "/dev/zero",
        "a\0b",
        "ibug:99",
        "landmark:nope",
        "group:nope",
        "naïve",
        ".hidden",
        "neutral",
        "A",
        "F",
        "L12",
        "R99",
        "AU46",
        "1-3",
    ]
)
HOSTILE = st.one_of(
    HOSTILE_NUMBERS,
    HOSTILE_TEXT,
    st.none(),
    st.booleans(),
    st.just([]),
    st.just({}),
    st.just([[[[[[]]]]]]),
    st.lists(st.floats(allow_nan=True, allow_infinity=True), max_size=4),
    st.dictionaries(st.sampled_from(["time", "pose", "x", "at", "zz"]), HOSTILE_NUMBERS),
)
KINDS = ("delete", "replace", "swap", "unknown key", "out of range", "misspell", "wrap")


def _mutate(data: dict, draw) -> tuple[dict, str | None]:
    """One to three mutations; returns the mutant and, if the schema can express the
    last one's rule, why it must be refused."""
    data = copy.deepcopy(data)
    must_fail = None
    for _ in range(draw(st.integers(1, 3))):
        if not data:  # a part of a config whose only section was deleted
            break
        # A section first, then a place in it: the zones alone hold half of all places.
        top = draw(st.sampled_from(sorted(data) or ["job"]))
        paths = [p for p in _paths(data) if p and p[0] == top] or [("job",)]
        path = draw(st.sampled_from(paths))
        parent, key = _get(data, path[:-1]), path[-1]
        value = parent[key]
        kind = draw(st.sampled_from(KINDS))
        must_fail = None
        if kind == "delete":
            del parent[key]
        elif kind == "replace":
            parent[key] = copy.deepcopy(draw(HOSTILE))  # st.just values are shared
        elif kind == "swap":
            if isinstance(value, dict):
                parent[key] = list(value.values())
            elif isinstance(value, list):
                parent[key] = {str(i): v for i, v in enumerate(value)}
            else:
                parent[key] = {"value": value}
        elif kind == "wrap":
            parent[key] = [value]
        elif kind == "unknown key" and isinstance(value, dict):
            value["zz_unknown"] = 1
            spec = _spec_at(path)
            if spec is not None and spec.kind == "section":
                must_fail = f"unknown key at {path}"
        elif kind == "out of range" and isinstance(value, int | float):
            spec = _spec_at(path)
            if spec is not None and spec.kind in ("number", "integer") and spec.hi is not None:
                parent[key] = spec.hi + draw(st.sampled_from([1, 1e6, 10**30]))
                must_fail = f"{path} above {spec.hi}"
            else:
                parent[key] = value * -1e6 - 1
        elif kind == "misspell" and isinstance(value, str) and value:
            i = draw(st.integers(0, len(value) - 1))
            parent[key] = value[:i] + draw(st.sampled_from(["", "x", "."])) + value[i + 1 :]
    return data, must_fail


def _write(tmp_path: Path, data: Any) -> Path:
    path = tmp_path / "mutant.yaml"
    dumper = getattr(yaml, "CSafeDumper", yaml.SafeDumper)  # libyaml: 5x faster
    path.write_text(yaml.dump(data, Dumper=dumper, allow_unicode=True, width=1_000_000))
    return path


@settings(FUZZ, max_examples=1000)
@given(st.data())
def test_fuzz_mutated_configs_validate_or_fail_in_one_line(tmp_path_factory, data):
    tmp_path = tmp_path_factory.mktemp("fuzz")
    seed = SEEDS[data.draw(st.sampled_from(sorted(SEEDS)))]
    mutant, must_fail = _mutate(seed, data.draw)
    path = _write(tmp_path, mutant)
    cfg = _check(path)
    if cfg is not None:
        parsed, _ = config.load_file(path)
        errors = [e.message[:200] for e in SCHEMA.iter_errors(parsed)]
        assert not errors, f"the validator accepts what the schema refuses: {errors}"
        assert must_fail is None, f"accepted although {must_fail}"
    elif must_fail is not None:
        parsed, _ = config.load_file(path)
        assert not SCHEMA.is_valid(parsed), f"the schema accepts {must_fail}"


@settings(FUZZ, max_examples=150)
@given(st.data())
def test_fuzz_truncated_and_corrupted_files(tmp_path_factory, data):
    tmp_path = tmp_path_factory.mktemp("fuzz")
    source = data.draw(st.sampled_from(SHIPPED))
    raw = source.read_bytes().replace(b"../assets/head", str(HEAD_ASSET).encode())
    raw = raw.replace(b"extends: ../base.yaml", f"extends: {REPO}/configs/base.yaml".encode())
    raw = raw.replace(b"extends: base.yaml", f"extends: {REPO}/configs/base.yaml".encode())
    cut = data.draw(st.integers(0, len(raw)))
    raw = raw[:cut]
    for _ in range(data.draw(st.integers(0, 3))):
        at = data.draw(st.integers(0, len(raw)))
        junk = data.draw(st.sampled_from([b"\t", b"\0", b"\xff", b":", b"[", b"{", b"&a", b"*a"]))
        raw = raw[:at] + junk + raw[at:]
    path = tmp_path / "mutant.yaml"
    path.write_bytes(raw)
    if _check(path) is not None:
        parsed, _ = config.load_file(path)
        assert SCHEMA.is_valid(parsed), "the validator accepts what the schema refuses"


@settings(FUZZ, max_examples=60)
@given(
    st.sampled_from(["extends", "head.asset", "outputs.root", "expression.from"]),
    st.sampled_from(
        [
            "../../../../../../etc/passwd",
            "/dev/zero",
            "/dev/stdin",
            "loop/x.yaml",
            "a" * 300,
            "a\0b",
            "",
            ".",
            "/",
            "b.yaml",
            "a.yaml",
            "fifo.facs",
            "x.facs",
        ]
    ),
)
def test_fuzz_paths_cycles_and_traversal(tmp_path_factory, key, target):
    tmp_path = tmp_path_factory.mktemp("fuzz")
    (tmp_path / "loop").symlink_to(tmp_path / "loop2")
    (tmp_path / "loop2").symlink_to(tmp_path / "loop")
    __import__("os").mkfifo(tmp_path / "fifo.facs")
    (tmp_path / "x.facs").write_text('{"12": 0.5}')
    seed = copy.deepcopy(SEEDS["happiness.yaml"])
    (tmp_path / "b.yaml").write_text("extends: a.yaml\n")  # a -> b -> a
    section, _, leaf = key.partition(".")
    if leaf:
        seed.setdefault(section, {})[leaf] = target
    else:
        seed["extends"] = target
    _write(tmp_path, seed).rename(tmp_path / "a.yaml")
    _check(tmp_path / "a.yaml")


# --------------------------------------------------------------------------- issue 36's findings

BASE_TEXT = (REPO / "configs" / "base.yaml").read_text().replace("../assets/head", str(HEAD_ASSET))
KEYS = "expression: {keyframes: [{time: 0, pose: neutral}]}\n"
ON_BASE = "extends: base.yaml\njob: x\n"
"""A job on ``base.yaml`` (the shipped base with the head made absolute, or a mutant)."""
OVERRIDE = ON_BASE + KEYS + "timeline: {fps: 10, frames: 29}\n"
"""A job that replaces the base's whole timeline, as examples/blend.yaml does."""
SEED_ZONES = (
    ON_BASE
    + (REPO / "configs" / "examples" / "seed_zones.yaml").read_text().split("job: seed_zones\n")[1]
)


def _base(old: str, new: str) -> str:
    assert old in BASE_TEXT
    return BASE_TEXT.replace(old, new)


FINDINGS = {
    # name: (job.yaml, base.yaml or None, file and text of the line the problem is at, problem)
    "ibug with 5000 digits": (
        ON_BASE
        + KEYS
        + f"mechanisms: {{muscles: {{mentalis: {{insertion: 'ibug:{'9' * 5000}'}}}}}}\n",
        BASE_TEXT,
        ("job.yaml", "mechanisms:"),
        "mechanisms.muscles.mentalis.insertion: 'ibug:99",
    ),
    "a .facs import with atlas and a CSV option": (
        ON_BASE + "expression: {from: x.facs, atlas: true, options: {head_pose: true}}\n",
        BASE_TEXT,
        ("job.yaml", "expression:"),
        "expression.options.head_pose: unknown key 'head_pose' (allowed: none)",
    ),
    "an unknown option of a .facs import": (
        ON_BASE + "expression: {from: x.facs, options: {bogus: 1}}\ntimeline: {frames: 2}\n",
        BASE_TEXT,
        ("job.yaml", "expression:"),
        "expression.options.bogus: unknown key 'bogus'",
    ),
    "a 100 kB key": (
        ON_BASE + KEYS + f"camera:\n  ? {'k' * 100_000}\n  : 1\n",
        BASE_TEXT,
        ("job.yaml", "  : 1"),
        "camera.'kkkkkkkkkk",
    ),
    "a key with a line break": (
        ON_BASE + KEYS + 'camera: {"a\\nb": 1}\n',
        BASE_TEXT,
        ("job.yaml", "camera:"),
        "camera.'a\\nb': unknown key 'a\\nb'",
    ),
    "timeline.frames -5 in a base": (
        OVERRIDE,
        _base("frames: 24", "frames: -5"),
        ("base.yaml", "timeline:"),
        "timeline.frames: -5 is out of range [1, 50000]",
    ),
    "timeline.frames 1.5 in a base": (
        OVERRIDE,
        _base("frames: 24", "frames: 1.5"),
        ("base.yaml", "timeline:"),
        "timeline.frames: expected an integer, got 1.5",
    ),
    "timeline.frames 10**30 in a base": (
        OVERRIDE,
        _base("frames: 24", f"frames: {10**30}"),
        ("base.yaml", "timeline:"),
        "timeline.frames: expected a finite number within +-1e15",
    ),
    "timeline '24fps' in a base": (
        OVERRIDE,
        _base("timeline: {fps: 10, frames: 24}", "timeline: '24fps'"),
        ("base.yaml", "timeline:"),
        "timeline: expected a mapping, got a string",
    ),
    "head: null": (
        ON_BASE + KEYS + "head: null\n",
        BASE_TEXT,
        ("job.yaml", "head:"),
        "head: expected a mapping (asset, identity), got nothing",
    ),
    "atlas aus null": (
        ON_BASE + "expression: {atlas: {aus: null}}\n",
        BASE_TEXT,
        ("job.yaml", "expression:"),
        "expression.atlas.aus: expected a list of AU keys",
    ),
    "an AU key with a line break": (
        ON_BASE
        + 'expression: {poses: {p: {aus: {"AU12\\n": 0.5}}}, keyframes: [{time: 0, pose: p}]}\n',
        BASE_TEXT,
        ("job.yaml", "expression:"),
        "expression.poses.p.aus.'AU12\\n': 'AU12\\n' is not an AU key",
    ),
    "a zone an AU still moves, deleted": (
        SEED_ZONES,
        "\n".join(
            line for line in BASE_TEXT.splitlines() if "mouth_corner_right" not in line
        ).replace("\n    {shape: triangle, points: [[-0.004", "\n  # ")
        + "\n",
        ("job.yaml", "    smile:"),
        "expression.poses.smile: AU12 moves zone 'mouth_corner_left' (no muscle of it here) "
        "and would move 'mouth_corner_right', which is not a zone",
    ),
    "zone group null": (
        ON_BASE + KEYS + "zones: {brow_left: {group: null}}\n",
        BASE_TEXT,
        ("job.yaml", "zones:"),
        "zones.brow_left.group: expected a name",
    ),
    "an unknown landmark": (
        ON_BASE + KEYS + "mechanisms: {muscles: {mentalis: {insertion: 'landmark:nope'}}}\n",
        BASE_TEXT,
        ("job.yaml", "mechanisms:"),
        "mechanisms.muscles.mentalis.insertion: the asset has no landmark 'nope'",
    ),
}


@pytest.mark.parametrize("name", list(FINDINGS))
def test_fuzz_findings_are_one_line_errors_at_validation(tmp_path, name):
    """Each is refused by ``config.load`` (before any rig is built), at the line that
    wrote it, one short line."""
    job, base, (file, line_text), needle = FINDINGS[name]
    (tmp_path / "base.yaml").write_text(base)
    (tmp_path / "job.yaml").write_text(job)
    (tmp_path / "x.facs").write_text('{"12": 0.5}')
    written = (tmp_path / file).read_text().splitlines()
    line = next(i for i, text in enumerate(written, 1) if text.startswith(line_text))
    with pytest.raises(ConfigError) as info:
        _check_raising(tmp_path / "job.yaml")
    found = info.value.problems
    assert any(p.startswith(f"{tmp_path / file}:{line}:") and needle in p for p in found), found
    assert all(PROBLEM.match(p) and len(p) < 600 for p in found), [p[:300] for p in found]


def _check_raising(path: Path) -> None:
    assert _check(path) is None, "accepted"
    config.load(path)


def test_fuzz_a_base_of_a_base_is_checked_where_a_job_overrides_it(tmp_path):
    (tmp_path / "base.yaml").write_text(_base("frames: 24", "frames: -5"))
    (tmp_path / "middle.yaml").write_text("extends: base.yaml\ntimeline: {fps: 12}\n")
    (tmp_path / "job.yaml").write_text(
        "extends: middle.yaml\njob: x\n" + KEYS + "timeline: {frames: 29}\n"
    )
    with pytest.raises(ConfigError) as info:
        config.load(tmp_path / "job.yaml")
    (problem,) = info.value.problems
    assert problem.startswith(f"{tmp_path / 'base.yaml'}:") and "timeline.frames: -5" in problem


def test_fuzz_a_valid_base_overridden_is_still_valid(tmp_path):
    (tmp_path / "base.yaml").write_text(BASE_TEXT)
    (tmp_path / "job.yaml").write_text(
        OVERRIDE + "camera: {fov: 30}\nzones: {brow_left: {feather: 0.01}}\n"
    )
    cfg = config.load(tmp_path / "job.yaml")
    assert cfg.n_frames == 29 and cfg.camera.fov == 30.0


# --------------------------------------------------------------------------- imports

DATA = Path(__file__).resolve().parents[1] / "data"
IMPORT_SEEDS = sorted(p for p in DATA.iterdir() if p.suffix in importers.IMPORTERS)


def _load_import(path: Path) -> None:
    previous = signal.signal(signal.SIGALRM, _alarm)
    signal.alarm(CASE_SECONDS)
    try:
        options = {"clip_seconds": 2.0} if path.suffix == ".fani" else {}
        importers.load_track(path, **options)
    except tracks.TrackFileError as exc:
        message = str(exc)
        assert message.startswith(f"{path}:") and "\n" not in message, message[:300]
        assert len(message) < 600, message[:300]
    finally:
        signal.alarm(0)
        signal.signal(signal.SIGALRM, previous)


def _mutate_json(value: Any, draw) -> Any:
    if isinstance(value, dict) and value and draw(st.booleans()):
        key = draw(st.sampled_from(sorted(value)))
        return {**value, key: _mutate_json(value[key], draw)}
    return copy.deepcopy(draw(HOSTILE))


@settings(FUZZ, max_examples=300)
@given(st.data())
def test_fuzz_imported_files(tmp_path_factory, data):
    tmp_path = tmp_path_factory.mktemp("fuzz")
    source = data.draw(st.sampled_from(IMPORT_SEEDS))
    raw = source.read_bytes()
    path = tmp_path / f"mutant{source.suffix}"
    if source.suffix in (".facs", ".fani") and data.draw(st.booleans()):
        tree = json.loads(raw)
        for _ in range(data.draw(st.integers(1, 3))):
            tree = _mutate_json(tree, data.draw)
        raw = json.dumps(tree).encode()
    else:
        raw = raw[: data.draw(st.integers(0, len(raw)))]
        for _ in range(data.draw(st.integers(0, 4))):
            at = data.draw(st.integers(0, len(raw)))
            junk = data.draw(
                st.sampled_from([b"\0", b"\xff", b",", b"\n", b"nan", b"-1e999", b"9" * 400, b"{"])
            )
            raw = raw[:at] + junk + raw[at:]
    path.write_bytes(raw)
    _load_import(path)


# --------------------------------------------------------------------------- the real CLI

JOB = "extends: {base}\njob: x\nexpression: {{keyframes: [{{time: 0, pose: neutral}}]}}\n"
CLI_CASES = {
    "alias bomb": 'a: &a ["x", "x", "x", "x", "x", "x", "x", "x", "x"]\n'
    + "".join(
        f"{c}: &{c} [{', '.join([f'*{p}'] * 9)}]\n"
        for p, c in zip("abcdefgh", "bcdefghi", strict=True)
    ),
    "deep": "job: " + "[" * 1000 + "]" * 1000 + "\n",
    "custom tag": "extends: {base}\njob: !custom 5\n",
    "huge frames": JOB + "timeline: {{frames: 1000000}}\n",
    "unknown group": JOB + "mechanisms: {{muscles: {{mentalis: {{exclude: [nope]}}}}}}\n",
    "hinge landmark": JOB + "mechanisms: {{jaw: {{hinge: 'landmark:nope'}}}}\n",
    "deep import": "extends: {base}\njob: x\nexpression: {{from: deep.facs}}\n"
    "timeline: {{frames: 2}}\n",
    "ibug digits": JOB
    + f"mechanisms: {{{{muscles: {{{{mentalis: {{{{insertion: 'ibug:{'9' * 5000}'}}}}}}}}}}}}\n",
    "facs option": "extends: {base}\njob: x\nexpression: {{from: x.facs, options: {{bogus: 1}}}}\n"
    "timeline: {{frames: 2}}\n",
}


@pytest.mark.parametrize("name", list(CLI_CASES))
def test_cli_refuses_hostile_configs_with_exit_2(tmp_path, name):
    path = tmp_path / "job.yaml"
    path.write_text(CLI_CASES[name].format(base=REPO / "configs" / "base.yaml"))
    (tmp_path / "deep.facs").write_text("[" * 100_000 + "]" * 100_000)
    (tmp_path / "x.facs").write_text('{"12": 0.5}')
    done = subprocess.run(
        [sys.executable, "-m", "pipeline.app.cli", str(path), "--dry-run", "--quiet"],
        capture_output=True,
        text=True,
        timeout=120,
        cwd=tmp_path,
    )
    lines = done.stderr.strip().splitlines()
    assert done.returncode == 2, done.stderr[-2000:]
    assert lines and all(PROBLEM.match(line.removeprefix("run-pipeline: ")) for line in lines)
    assert "unexpected" not in done.stderr and "Traceback" not in done.stderr


# --------------------------------------------------------------------------- bases, references

BASE_DATA = yaml.safe_load(BASE_TEXT)
JOBS_ON_BASE = {
    p.name: p.read_text()
    for p in SHIPPED
    if p.parent.name == "configs" and p.read_text().count("extends: base.yaml") == 1
} | {"override": OVERRIDE}
"""Shipped jobs that extend ``base.yaml`` directly, and one that replaces the base's
timeline: the base mutants are tried under each."""


@settings(FUZZ, max_examples=200)
@given(st.data())
def test_fuzz_mutated_bases_are_checked_under_every_job(tmp_path_factory, data):
    """A mutated ``base.yaml`` under a shipped job: refused in one line with its place,
    and refused whenever the mutation breaks a declared rule, even where the job
    replaces the mutated value (the base is checked before the merge hides it)."""
    tmp_path = tmp_path_factory.mktemp("base")
    # Half the cases under the overriding job, the rest spread over the shipped ones.
    shipped = sorted(set(JOBS_ON_BASE) - {"override"})
    name = "override" if data.draw(st.booleans()) else data.draw(st.sampled_from(shipped))
    # Under the overriding job, mutate what it replaces: the case a merge would hide.
    mutated = ("timeline",) if name == "override" else tuple(BASE_DATA)
    part, must_fail = _mutate({k: BASE_DATA[k] for k in mutated}, data.draw)
    mutant = {k: v for k, v in BASE_DATA.items() if k not in mutated} | part
    job = JOBS_ON_BASE[name]
    dumper = getattr(yaml, "CSafeDumper", yaml.SafeDumper)
    (tmp_path / "base.yaml").write_text(yaml.dump(mutant, Dumper=dumper, width=1_000_000))
    (tmp_path / "job.yaml").write_text(job)
    cfg = _check(tmp_path / "job.yaml")
    if cfg is not None:
        assert must_fail is None, f"accepted although the base has {must_fail}"


def _references(data: dict) -> list[tuple[tuple, str]]:
    """``(path, why)`` of every definition that another key of ``data`` names: poses a
    keyframe uses, zones a pose's channels set."""
    expression = data.get("expression") or {}
    used_poses = {k.get("pose") for k in expression.get("keyframes") or [] if isinstance(k, dict)}
    found = [
        (("expression", "poses", name), f"keyframes use pose {name!r}")
        for name in expression.get("poses") or {}
        if name in used_poses and name != "neutral"
    ]
    for pose, spec in (expression.get("poses") or {}).items():
        for channel in (spec or {}).get("channels") or {}:
            if channel in (data.get("zones") or {}):
                found.append((("zones", channel), f"pose {pose!r} sets zone {channel!r}"))
    return found


REFERENCES = [(name, *ref) for name, seed in sorted(SEEDS.items()) for ref in _references(seed)]


def test_fuzz_the_shipped_configs_hold_cross_references():
    assert REFERENCES, "no shipped config names a pose or zone defined elsewhere in it"


@pytest.mark.parametrize(("name", "path", "why"), REFERENCES)
def test_fuzz_deleting_what_another_key_names_is_refused(tmp_path, name, path, why):
    """Deleting a definition that something else names is an error at the place of the
    name: a keyframe's pose, a pose's zone channel."""
    mutant = copy.deepcopy(SEEDS[name])
    del _get(mutant, path[:-1])[path[-1]]
    with pytest.raises(ConfigError) as caught:
        config.load(_write(tmp_path, mutant))
    problems = caught.value.problems
    assert all(PROBLEM.match(p) for p in problems), problems
    assert any(repr(path[-1]) in p or path[-1] in p for p in problems), (why, problems)
