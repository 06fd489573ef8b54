"""``head.hair``, ``head.brows`` and ``head.beard``: a style name or a mapping, read into
``Grooming``, with one-line errors naming the position and key path; and the data set's
hair odds by sex (``dataset.people.hair``/``beard``/``brows``)."""

from __future__ import annotations

import textwrap
from pathlib import Path

import pytest
from helpers import REPO

from pipeline import config
from pipeline.config.person import Grooming
from pipeline.errors import ConfigError


def write(tmp_path: Path, head: str, extra: str = "") -> Path:
    path = tmp_path / "groom.yaml"
    text = f"extends: {REPO / 'configs' / 'happiness.yaml'}\njob: groom\nhead:\n"
    path.write_text(text + textwrap.indent(textwrap.dedent(head), "  ") + extra)
    return path


def grooming_of(tmp_path: Path, head: str) -> Grooming:
    return config.load(write(tmp_path, head)).grooming


def test_without_hair_the_head_is_bald_with_painted_brows(tmp_path):
    assert config.load(REPO / "configs" / "happiness.yaml").grooming == Grooming()
    assert grooming_of(tmp_path, "hair: none\n").is_bare


def test_styles_by_name_or_mapping(tmp_path):
    assert grooming_of(tmp_path, "hair: long_wavy\nbeard: stubble\nbrows: strands\n") == Grooming(
        hair="long_wavy", beard="stubble", brows="strands"
    )
    written = grooming_of(
        tmp_path,
        """\
        hair: {style: bob, seed: 7, length: 0.8, density: 1.5}
        brows: {style: strands, density: 0.6}
        beard: {style: goatee, length: 2.0, density: 0.5}
        """,
    )
    assert written == Grooming(
        hair="bob",
        seed=7,
        length=0.8,
        density=1.5,
        brows="strands",
        brow_density=0.6,
        beard="goatee",
        beard_length=2.0,
        beard_density=0.5,
    )


@pytest.mark.parametrize(
    "head, message",
    [
        ("hair: long_wavey", "head.hair: 'long_wavey' is not one of none, buzz"),
        ("hair: {style: bobb}", "head.hair.style: 'bobb' is not one of none, buzz"),
        ("hair: {style: bob, length: 5}", "head.hair.length: 5 is out of range [0.2, 2.0]"),
        ("hair: {stile: bob}", "head.hair.stile: unknown key 'stile' (did you mean 'style'?)"),
        ("beard: {style: full_beard, density: 0}", "head.beard.density: 0 is out of range"),
        ("brows: thick", "head.brows: 'thick' is not one of painted, strands"),
    ],
)
def test_bad_grooming_is_a_one_line_error_with_a_position(tmp_path, head, message):
    path = write(tmp_path, head + "\n")
    with pytest.raises(ConfigError) as error:
        config.load(path)
    assert len(error.value.problems) == 1, error.value.problems
    (problem,) = error.value.problems
    assert message in problem
    assert problem.startswith(f"{path}:4:"), problem


def test_the_dataset_reads_hair_odds_by_sex(tmp_path):
    extra = textwrap.dedent(
        """\
        dataset:
          samples: 2
          people:
            hair: {female: {bob: 2, none: 1}, male: {crew_cut: 1}}
            beard: {stubble: 1, none: 3}
            brows: strands
        """
    )
    people = config.load(write(tmp_path, "identity: {seed: 1}\n", extra)).dataset.people
    assert people.hair_female == (("bob", 2.0), ("none", 1.0))
    assert people.hair_male == (("crew_cut", 1.0),)
    assert people.beard == (("none", 3.0), ("stubble", 1.0))
    assert people.brows == "strands"
    bad = write(tmp_path, "identity: {seed: 1}\n", extra.replace("bob: 2", "bobb: 2"))
    with pytest.raises(
        ConfigError, match=r"hair.female.bobb: 'bobb' is not one of none, buzz.*did you mean 'bob'"
    ):
        config.load(bad)
