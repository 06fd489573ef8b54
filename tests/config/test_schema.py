"""The JSON Schema for editors: made from the validator's declaration, committed,
named by every shipped config's first line, and satisfied by every shipped config."""

from __future__ import annotations

import json
import subprocess
import sys

import jsonschema
import pytest
from helpers import REPO

from pipeline import config

SHIPPED = sorted((REPO / "configs").glob("*.yaml")) + sorted(
    (REPO / "configs" / "examples").glob("*.yaml")
)


def test_schema_is_a_valid_draft_2020_12_schema():
    jsonschema.Draft202012Validator.check_schema(config.json_schema())


def test_committed_schema_is_the_emitted_one():
    """configs/mimika.schema.json is what editors read: regenerate it with
    ``run-pipeline --print-schema > configs/mimika.schema.json``."""
    assert json.loads(config.SCHEMA_FILE.read_text()) == config.json_schema(), (
        "stale: run-pipeline --print-schema > configs/mimika.schema.json"
    )


def test_print_schema_flag_prints_it():
    done = subprocess.run(
        [sys.executable, "-m", "pipeline.app.cli", "--print-schema"],
        capture_output=True,
        text=True,
        check=True,
    )
    assert json.loads(done.stdout) == config.json_schema()


@pytest.mark.parametrize("path", SHIPPED, ids=lambda p: p.name)
def test_shipped_config_names_the_schema_and_satisfies_it(path):
    first = path.read_text().splitlines()[0]
    assert first.startswith(config.SCHEMA_HEADER), first
    assert (path.parent / first.removeprefix(config.SCHEMA_HEADER)).resolve() == config.SCHEMA_FILE
    validator = jsonschema.Draft202012Validator(config.json_schema())
    own, _ = config.load_with_marks(path.read_text(), str(path))  # the file as an editor sees it
    merged, _ = config.load_file(path)  # and with what it extends
    for data in (own, merged):
        errors = [
            f"{list(e.absolute_path)}: {e.message[:120]}" for e in validator.iter_errors(data)
        ]
        assert not errors, errors


@pytest.mark.parametrize(
    "edit",
    [
        lambda d: d["camera"].update(fov=500),  # out of the declared range
        lambda d: d["render"].update(mode="clown"),  # not one of the choices
        lambda d: d["render"].update(zz=1),  # an unknown key of a section
        lambda d: d.update(zones={"bad/name": d["zones"]["brow_left"]}),  # a name with '/'
        lambda d: d["timeline"].update(frames=10**6),  # over MAX_FRAMES
        lambda d: d["zones"]["brow_left"].update(feather="wide"),  # a text for a number
    ],
)
def test_schema_and_validator_both_refuse(tmp_path, edit):
    import yaml

    data, _ = config.load_file(REPO / "configs" / "happiness.yaml")
    data["head"] = {"asset": str(REPO / "assets" / "head")}
    data.setdefault("camera", {})
    data.setdefault("timeline", {})
    data.setdefault("render", {})
    edit(data)
    assert not jsonschema.Draft202012Validator(config.json_schema()).is_valid(data)
    path = tmp_path / "job.yaml"
    path.write_text(yaml.safe_dump(data))
    with pytest.raises(config.ConfigError):
        config.load(path)
