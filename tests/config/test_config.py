"""Config validation: every problem found in one pass, each with file:line:col and key path."""

from __future__ import annotations

import re
from pathlib import Path

import helpers
import pytest
from helpers import TOY_CONFIG, make_toy_asset, write_config

from pipeline import config
from pipeline.errors import ConfigError


@pytest.fixture
def toy(tmp_path: Path) -> dict[str, str]:
    return {"asset": str(make_toy_asset(tmp_path / "asset")), "root": str(tmp_path / "out")}


def problems_of(tmp_path: Path, text: str) -> list[str]:
    with pytest.raises(ConfigError) as info:
        config.load(write_config(tmp_path, text))
    return info.value.problems


def test_config_toy_loads(tmp_path, toy):
    cfg = config.load(write_config(tmp_path, **toy))
    assert cfg.job == "toy"
    assert [z.name for z in cfg.zones] == ["brow", "corner"]
    assert cfg.n_frames == 5 and cfg.frame_indices == (0, 1, 2, 3, 4)
    assert cfg.keyframes[1].pose.channels == {"brow": 0.5, "corner": 0.4}
    assert cfg.keyframes[0].curve == "quadratic"
    assert cfg.render.resolution == (32, 32)


def test_config_unknown_key_names_line_and_hint(tmp_path, toy):
    text = TOY_CONFIG.format(**toy).replace("render: {resolution", "render: {resolutoin")
    (problem,) = problems_of(tmp_path, text)
    line = next(i for i, ln in enumerate(text.splitlines(), 1) if "resolutoin" in ln)
    assert problem.startswith(f"{tmp_path / 'job.yaml'}:{line}:")
    assert "render.resolutoin" in problem and "did you mean 'resolution'" in problem


def test_config_reports_every_problem_in_one_pass(tmp_path, toy):
    text = (
        TOY_CONFIG.format(**toy)
        .replace("brow: 0.5", "brow: 1.5")
        .replace("curve: linear", "curve: bouncy")
        .replace("spp: 4", "spp: -1")
    )
    found = problems_of(tmp_path, text)
    assert len(found) == 3
    assert any(
        "expression.poses.apex.channels.brow: 1.5 is out of range [0.0, 1.0]" in p for p in found
    )
    assert any("expression.keyframes[1].curve: 'bouncy' is not one of" in p for p in found)
    assert any("render.spp: -1 is out of range" in p for p in found)


def test_config_unknown_channel_in_pose(tmp_path, toy):
    text = TOY_CONFIG.format(**toy).replace("brow: 0.5", "brwo: 0.5")
    (problem,) = problems_of(tmp_path, text)
    assert (
        "expression.poses.apex.channels.brwo: unknown key 'brwo' (did you mean 'brow'?)" in problem
    )


def test_config_malformed_yaml_gives_position(tmp_path):
    found = problems_of(tmp_path, "job: x\nhead: {asset: [unclosed\n")
    assert len(found) == 1 and "malformed YAML" in found[0]
    assert found[0].startswith(f"{tmp_path / 'job.yaml'}:")


def test_config_missing_asset_is_reported(tmp_path, toy):
    text = TOY_CONFIG.format(asset=str(tmp_path / "nowhere"), root=toy["root"])
    (problem,) = problems_of(tmp_path, text)
    assert ":2:" in problem and "head.asset" in problem and "no head asset" in problem


def test_config_duplicate_key_is_an_error(tmp_path, toy):
    text = TOY_CONFIG.format(**toy) + "job: again\n"
    (problem,) = problems_of(tmp_path, text)
    assert "job: duplicate key" in problem


def test_config_key_times_must_increase(tmp_path, toy):
    text = TOY_CONFIG.format(**toy).replace("time: 1.0", "time: 0.25")
    (problem,) = problems_of(tmp_path, text)
    assert "expression.keyframes[2].time: times must increase" in problem


def test_config_overrides_replace_values(tmp_path, toy):
    cfg = config.load(
        write_config(tmp_path, **toy),
        {"resolution": (48, 40), "spp": 9, "frames": "2-3", "output": str(tmp_path / "o")},
    )
    assert cfg.render.resolution == (48, 40) and cfg.render.spp == 9
    assert cfg.frame_indices == (1, 2)
    assert cfg.output.root == str((tmp_path / "o").resolve())


@pytest.mark.parametrize(
    "spec, expected",
    [
        ("1-3", (0, 1, 2)),
        ("1,5,9", (0, 4, 8)),
        ("8-", (7, 8, 9)),
        ("-2", (0, 1)),
        ("2,2,1-2", (0, 1)),
    ],
)
def test_frame_spec_parses(spec, expected):
    assert config.parse_frame_spec(spec, 10) == expected


@pytest.mark.parametrize("spec", ["0", "11", "3-2", "a", "1,,2"])
def test_frame_spec_rejects(spec):
    with pytest.raises(ValueError):
        config.parse_frame_spec(spec, 10)


AU_CONFIG = """\
job: au
head: {{asset: {asset}}}
zones:
  brow_inner: {{shape: rectangle, x: [-0.02, 0.02], up: [0.02, 0.06], depth: [0.05, 0.11]}}
  mouth_corner_left: {{shape: rectangle, x: [0.02, 0.06], up: [-0.06, -0.02], depth: [0.03, 0.11]}}
  mouth_corner_right:
    {{shape: rectangle, x: [-0.06, -0.02], up: [-0.06, -0.02], depth: [0.03, 0.11]}}
expression:
  mapping: {mapping}
  poses:
    smile: {{emotion: happiness, intensity: 0.5}}
    smirk: {{aus: {{L12: C, R14: 0.3}}}}
    mix: {{emotion: happiness, blend: {{with: surprise, weight: 0.25}}, aus: {{AU6: E}}}}
  keyframes:
    - {{time: 0.0, pose: neutral}}
    - {{time: 0.5, pose: smile}}
    - {{time: 1.0, pose: smirk, channels: {{brow_inner: 0.2}}}}
    - {{time: 1.5, pose: mix}}
"""


def test_config_emotion_and_au_poses(tmp_path, toy):
    cfg = config.load(
        write_config(tmp_path, AU_CONFIG.format(asset=toy["asset"], mapping="thesis"))
    )
    smile = cfg.poses["smile"]
    assert smile.emotion == "happiness"
    assert set(smile.aus) == {"AU1", "AU6", "AU12", "AU14"}  # seed table 1.2
    assert smile.aus["AU12"] == pytest.approx(0.5 * facs_value("happiness", "thesis", "AU12"))
    assert cfg.poses["smirk"].aus == {"L12": 0.5, "R14": 0.3}  # C = 0.5
    key = cfg.keyframes[2]
    assert key.pose.aus == {"L12": 0.5, "R14": 0.3} and key.pose.channels == {"brow_inner": 0.2}
    mix = cfg.poses["mix"]
    assert mix.emotion == "happiness+surprise" and mix.aus["AU6"] == 1.0
    assert "AU26" in mix.aus  # from surprise


def test_config_emfacs_mapping_changes_presets(tmp_path, toy):
    cfg = config.load(
        write_config(tmp_path, AU_CONFIG.format(asset=toy["asset"], mapping="emfacs"))
    )
    assert set(cfg.poses["smile"].aus) == {"AU6", "AU12"}


def test_config_unknown_au_lists_valid_ones_with_position(tmp_path, toy):
    text = AU_CONFIG.format(asset=toy["asset"], mapping="thesis").replace("L12: C", "L99: C")
    (problem,) = problems_of(tmp_path, text)
    line = next(i for i, ln in enumerate(text.splitlines(), 1) if "L99" in ln)
    assert f"job.yaml:{line}:" in problem and "expression.poses.smirk.aus.L99" in problem
    assert "12" in problem and "64" in problem  # the valid numbers are listed


@pytest.mark.parametrize(
    "bad, needle",
    [("R14: 0.3", "R14: F"), ("emotion: happiness, intensity", "emotion: happyness, intensity")],
)
def test_config_bad_letter_or_emotion(tmp_path, toy, bad, needle):
    text = AU_CONFIG.format(asset=toy["asset"], mapping="thesis").replace(bad, needle)
    (problem,) = problems_of(tmp_path, text)
    assert ("did you mean 'happiness'" in problem) or ("A" in problem and "E" in problem)


def facs_value(emotion: str, mapping: str, au: str) -> float:
    from pipeline.motion import facs

    return {str(k): v for k, v in facs.emotion_aus(emotion, mapping).items()}[au]


def test_config_envelopes_parse_and_check_order(tmp_path, toy):
    text = TOY_CONFIG.format(**toy)
    start, end = text.index("expression:"), text.index("timeline:")
    body = (
        "expression:\n  envelopes:\n"
        "    - {au: R12, onset: 0.1, apex_start: 0.3, apex_end: 0.6, offset: 0.9, peak: D}\n"
        "    - {au: 6, onset: 0.5, apex_start: 0.2, apex_end: 0.6, offset: 0.9}\n"
    )
    found = problems_of(tmp_path, text[:start] + body + text[end:])
    assert len(found) == 1 and "expression.envelopes[1]: need onset <= apex_start" in found[0]
    good = body.replace("onset: 0.5, apex_start: 0.2", "onset: 0.1, apex_start: 0.2")
    cfg = config.load(write_config(tmp_path, text[:start] + good + text[end:]))
    assert [e.au for e in cfg.envelopes] == ["R12", "AU6"] and cfg.envelopes[0].peak == 0.75
    assert len(cfg.keyframes) == 1  # a neutral base under the envelopes


@pytest.mark.parametrize("job", ["..", ".hidden", "a/b", "a b", "naïve"])
def test_config_job_name_must_be_a_safe_file_name(tmp_path, toy, job):
    text = TOY_CONFIG.format(**toy).replace("job: toy", f"job: {job!r}")
    (problem,) = problems_of(tmp_path, text)
    assert "job: expected a name" in problem


# --------------------------------------------------------------------------- hostile input

HEAD = "head: {{asset: {asset}}}\n"
BASE = "job: hostile\n" + HEAD + "expression: {{keyframes: [{{time: 0, pose: neutral}}]}}\n"
BOMB = 'a: &a ["lol", "lol", "lol", "lol", "lol", "lol", "lol", "lol", "lol"]\n' + "".join(
    f"{chr(98 + i)}: &{chr(98 + i)} [{', '.join([f'*{chr(97 + i)}'] * 9)}]\n" for i in range(9)
)
BIG = "9" * 400
LOOP = ": a symlink loop at '/"
"""How a path through a symlink loop is refused, the same on Python 3.11 to 3.13."""
HOSTILE = {
    "alias bomb": (BOMB, "values once aliases are expanded"),
    "non-UTF-8": (b"job: \xff\xfe\n", "1:6: <root>: not UTF-8 text (byte 0xff)"),
    "NUL byte": ("job: a\0b\n", "1:7: <root>: NUL byte"),
    "tab indent": ("job: x\nhead:\n\tasset: y\n", "(indent with spaces, not tabs)"),
    "two documents": ("job: x\n---\njob: y\n", "2:1: malformed YAML: expected a single document"),
    "custom tag": (BASE + "camera: !custom 5\n", "camera: unsupported tag '!custom'"),
    "tagged mapping": (BASE + "camera: !foo {{fov: 3}}\n", "camera: unsupported tag '!foo'"),
    "bad !!int": (
        BASE.replace("job: hostile", "job: !!int 'abc'"),
        "job: 'abc' is not a valid int",
    ),
    "bad !!bool": (
        BASE + "mechanisms: {{defaults: !!bool 'maybe'}}\n",
        "'maybe' is not a valid bool",
    ),
    "400-digit target": (
        BASE + f"camera: {{{{target: [{BIG}, 0, 0]}}}}\n",
        "camera.target[0]: expected",
    ),
    "400-digit key time": (
        BASE.replace("time: 0,", f"time: {BIG},"),
        "expression.keyframes[0].time: expected a finite number",
    ),
    "400-digit zone bound": (
        BASE
        + f"zones: {{{{z: {{{{shape: rectangle, x: [0, {BIG}], up: [0, 1], depth: [0, 1]}}}}}}}}\n",
        "zones.z.x[1]: expected a finite number",
    ),
    "400-digit AU": (
        BASE.replace("pose: neutral", f"aus: {{{{12: {BIG}}}}}"),
        "expression.keyframes[0].aus.12: expected a finite number",
    ),
    "400-digit envelope": (
        BASE.replace(
            "keyframes: [{{time: 0, pose: neutral}}]",
            f"envelopes: [{{{{au: 12, onset: 0, apex_start: 1, apex_end: 2, offset: {BIG}}}}}]",
        ),
        "expression.envelopes[0].offset: expected a finite number",
    ),
    "NaN": (BASE + "camera: {{fov: .nan}}\n", "camera.fov: expected a finite number"),
    "inf": (BASE + "timeline: {{duration: .inf}}\n", "timeline.duration: expected a finite"),
    "1 MB string": (BASE + "render: {{mode: " + "x" * 1_000_000 + "}}\n", "render.mode: 'xxx"),
    "1 MB name": (BASE.replace("job: hostile", "job: " + "x" * 1_000_000), "job: expected a name"),
    "depth 1000": (BASE + "camera: " + "[" * 1000 + "]" * 1000 + "\n", "nest"),
    "depth 1000 mappings": (
        BASE + "camera: " + "{{a: " * 1000 + "1" + "}}" * 1000,
        "nested deeper",
    ),
    "a long flat list": (BASE + "camera: [" + "0, " * 30_000 + "0]\n", "more than 20000 values"),
    "a control character": ("job: \x07\n", "1:6: malformed YAML: control characters"),
    "recursive alias": (BASE + "camera: &r [*r]\n", "camera[0]: an alias refers to a value that"),
    "zones: 5": (BASE + "zones: 5\n", "zones: expected a mapping, got int 5"),
    "poses: 5": (
        BASE.replace("expression: {{", "expression: {{poses: 5, "),
        "expression.poses: expected a mapping, got int 5",
    ),
    "aus: 1.5": (
        BASE.replace("pose: neutral", "aus: 1.5"),
        "expression.keyframes[0].aus: expected a mapping, got float 1.5",
    ),
    "muscles: 5": (BASE + "mechanisms: {{muscles: 5}}\n", "mechanisms.muscles: expected a mapping"),
    "list as a pose's key": (
        BASE.replace("expression: {{", "expression: {{poses: {{[a]: {{emotion: fear}}}}, "),
        "expression.poses: a key must be plain text",
    ),
    "list as pose name": (
        BASE.replace("pose: neutral", "pose: [a]"),
        "expression.keyframes[0].pose: expected a pose name, got a list",
    ),
    "duration 1e308": (BASE + "timeline: {{duration: 1.0e+308}}\n", "timeline.duration: expected"),
    "duration 1e10": (BASE + "timeline: {{duration: 10000000000}}\n", "timeline.duration: 1000"),
    "a million frames": (BASE + "timeline: {{frames: 1000000}}\n", "out of range [1, 50000]"),
    "a day at 1000 fps": (
        BASE + "timeline: {{fps: 1000, duration: 86400}}\n",
        "timeline: 86400 s at 1000 fps is more than 50000 frames",
    ),
    "NUL in outputs.root": (BASE + 'outputs: {{root: "a\\0b"}}\n', "outputs.root: cannot use"),
    "NUL in head.asset": (
        BASE.replace("asset: {asset}", 'asset: "a\\0b"'),
        "head.asset: cannot use 'a\\x00b' as a path: a NUL byte",
    ),
    "NUL in extends": ('extends: "a\\0b"\n', "extends: cannot resolve"),
    "NUL in expression.from": (
        BASE.replace("keyframes: [{{time: 0, pose: neutral}}]", 'from: "a\\0b.facs"'),
        "expression.from: cannot use",
    ),
    "long name in outputs.root": (
        BASE + f"outputs: {{{{root: {'a' * 300}}}}}\n",
        "outputs.root: cannot use 'aaa",
    ),
    "long name in head.asset": (
        BASE.replace("asset: {asset}", f"asset: {'a' * 300}"),
        "longer than 255 bytes",
    ),
    "long name in extends": (f"extends: {'a' * 300}.yaml\n", "extends: cannot read config"),
    "long name in expression.from": (
        BASE.replace("keyframes: [{{time: 0, pose: neutral}}]", f"from: {'a' * 300}.facs"),
        "expression.from: cannot use",
    ),
    "symlink loop in outputs.root": (BASE + "outputs: {{root: loop/x}}\n", LOOP),
    "symlink loop in head.asset": (BASE.replace("asset: {asset}", "asset: loop"), LOOP),
    "symlink loop in extends": (
        "extends: loop/x.yaml\n",
        "extends: cannot resolve 'loop/x.yaml'" + LOOP,
    ),
    "symlink loop in expression.from": (
        BASE.replace("keyframes: [{{time: 0, pose: neutral}}]", "from: loop/x.facs"),
        LOOP,
    ),
    "extends itself": ("extends: job.yaml\n", "extends: cycle or chain too long"),
    "deep .facs": (
        BASE.replace("keyframes: [{{time: 0, pose: neutral}}]", "from: deep.facs")
        + "timeline: {{frames: 2}}\n",
        "expression.from: {tmp}/deep.facs:1: invalid JSON: nested too deeply",
    ),
    "null muscle centre": (
        BASE + "mechanisms: {{defaults: true, muscles: {{orbicularis_oris: {{centre: null}}}}}}\n",
        "mechanisms.muscles.orbicularis_oris: a sphincter needs 'centre'",
    ),
    "null muscle attachment": (
        BASE + "mechanisms: {{defaults: true, muscles: {{mentalis: {{attachment: null}}}}}}\n",
        "mechanisms.muscles.mentalis: a linear muscle needs 'attachment'",
    ),
    "atlas with from": (
        BASE.replace("keyframes: [{{time: 0, pose: neutral}}]", "atlas: true, from: deep.facs"),
        "expression.atlas: 'atlas' replaces 'keyframes', 'envelopes' and 'from'",
    ),
}


@pytest.mark.parametrize("name", list(HOSTILE))
def test_config_hostile_input_is_one_short_line_per_problem(tmp_path, name):
    body, needle = HOSTILE[name]
    (tmp_path / "loop").symlink_to(tmp_path / "loop2")
    (tmp_path / "loop2").symlink_to(tmp_path / "loop")
    (tmp_path / "deep.facs").write_text("[" * 100_000 + "]" * 100_000)
    path = tmp_path / "job.yaml"
    if isinstance(body, bytes):
        path.write_bytes(body)
    else:
        path.write_text(body.format(asset=helpers.HEAD_ASSET), encoding="utf-8")
    with pytest.raises(ConfigError) as info:
        config.load(path)
    found = info.value.problems
    assert any(needle.format(tmp=tmp_path) in p for p in found), found
    for problem in found:
        assert re.match(r"^/\S+:\d+:\d+: ", problem) and "\n" not in problem, problem
        assert len(problem) < 600, problem[:200]


def test_config_rig_time_mistake_exits_as_a_config_error(tmp_path, toy, capsys):
    from pipeline.app import cli

    text = TOY_CONFIG.format(**toy)
    text = text.replace("  brow: {shape: rectangle,", "  brow: {group: nowhere, shape: rectangle,")
    assert cli.main([str(write_config(tmp_path, text)), "--dry-run", "--quiet"]) == 2
    assert "zones.brow: unknown vertex group 'nowhere'" in capsys.readouterr().err


def test_config_thousands_of_problems_print_as_fifty_lines_and_a_count(tmp_path):
    body = BASE.format(asset=helpers.HEAD_ASSET) + "camera:\n"
    body += "".join(f"  key{i}: 1\n" for i in range(5000))
    found = problems_of(tmp_path, body)
    assert len(found) == 51 and found[-1].endswith(": 4950 more problem(s) not shown")
    assert re.match(rf"^{re.escape(str(tmp_path))}/job.yaml:\d+:\d+: 4950 more", found[-1])


def test_config_defaults_are_the_records_own(tmp_path, toy):
    """A section left out is its record's defaults: the specs take them from the records."""
    text = TOY_CONFIG.format(**toy).replace(
        "camera: {fov: 30, distance: 0.6, target: [0.0, 0.0, 0.0]}\n", ""
    )
    text = text.replace("render: {resolution: [32, 32], spp: 4}\n", "")
    cfg = config.load(write_config(tmp_path, text))
    assert cfg.camera == config.CameraConfig()
    assert cfg.render == config.RenderConfig()
    assert cfg.output == config.OutputConfig(root=toy["root"])
    assert cfg.keyframes[2].curve == config.Keyframe.curve
    body = "job: d\ndataset: {samples: 3}\n"
    assert config.load(write_config(tmp_path, body)).dataset == config.DatasetConfig(samples=3)


@pytest.mark.parametrize(
    "section, bad, message",
    [
        ("render", "{background: [0.1, 0.2]}", "render.background: expected linear [r, g, b]"),
        ("render", "{resolution: [32, 4]}", "render.resolution[1]: 4 is out of range [8, 16384]"),
        ("camera", "{target: 1}", "camera.target: expected [x, y, z] in metres"),
        ("outputs", "{kinds: []}", "outputs.kinds: expected a list of writers from jpg, exr"),
        ("dataset", "{samples: 2, head: {yaw: [5, -5]}}", "dataset.head.yaw: lo 5 must not exceed"),
        ("dataset", "{samples: 2, modes: clay}", "dataset.modes: expected a non-empty list of"),
    ],
)
def test_config_lists_are_checked_by_their_specs(tmp_path, toy, section, bad, message):
    text = TOY_CONFIG.format(**toy) + f"{section}: {bad}\n"
    text = re.sub(rf"^{section}: .*\n(?=.*^{section}: )", "", text, flags=re.M | re.S)
    (problem,) = problems_of(tmp_path, text)
    assert message in problem, problem


def test_config_keeps_the_imported_track(tmp_path, toy):
    """``expression.from`` is read once, during validation; the config holds the track."""
    source = helpers.REPO / "tests" / "data" / "smile.facs"
    text = TOY_CONFIG.format(**toy).split("expression:")[0] + (
        f"expression: {{from: {source}}}\ntimeline: {{fps: 4, frames: 5}}\n"
    )
    cfg = config.load(write_config(tmp_path, text))
    assert cfg.expression_source is not None and cfg.expression_source.track is not None
    assert cfg.expression_source.track.keys


def test_config_unknown_importer_option_is_a_problem(tmp_path, toy):
    source = helpers.REPO / "tests" / "data" / "live_link_face.csv"
    text = TOY_CONFIG.format(**toy).split("expression:")[0] + (
        f"expression: {{from: {source}, options: {{aus: [1]}}}}\ntimeline: {{frames: 5}}\n"
    )
    found = problems_of(tmp_path, text)
    assert any("expression.options.aus: unknown key 'aus'" in p for p in found), found
