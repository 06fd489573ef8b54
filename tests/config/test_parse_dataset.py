"""``dataset.people``: who a data set's identities are, read into a ``PeopleDistribution``
with the defaults of ``PEOPLE`` for every key left out, and one-line errors with the
position and key path of every bad value."""

from __future__ import annotations

import textwrap
from pathlib import Path

import pytest
from helpers import REPO

from pipeline import config
from pipeline.config.person import PEOPLE, PeopleDistribution
from pipeline.errors import ConfigError


def write(tmp_path: Path, people: str) -> Path:
    path = tmp_path / "ds.yaml"
    text = f"extends: {REPO / 'configs' / 'base.yaml'}\njob: ds\n"
    text += "dataset:\n  samples: 4\n" + textwrap.indent(textwrap.dedent(people), "  ")
    path.write_text(text)
    return path


def people_of(tmp_path: Path, people: str) -> PeopleDistribution:
    return config.load(write(tmp_path, people)).dataset.people


def test_without_people_the_dataset_draws_from_the_default_population(tmp_path):
    assert people_of(tmp_path, "") == PEOPLE
    assert people_of(tmp_path, "people:\n") == PEOPLE  # an empty mapping
    assert people_of(tmp_path, "people: {female: 0.2}\n") == PeopleDistribution(female=0.2)


def test_people_reads_share_ages_and_odds(tmp_path):
    people = people_of(
        tmp_path,
        """\
        people:
          female: 1
          age: [20, 20]
          ancestry: {african: 2, caucasian: 0.5}
        """,
    )
    assert people == PeopleDistribution(female=1.0, age=(20.0, 20.0), ancestry=(2.0, 0.0, 0.5))
    binned = people_of(tmp_path, "people: {age: {bins: [[18, 30, 1], [30, 50.5, 0]]}}\n")
    assert binned.age_bins == ((18.0, 30.0, 1.0), (30.0, 50.5, 0.0)) and binned.age == PEOPLE.age
    assert all(isinstance(v, float) for b in binned.age_bins for v in b)


@pytest.mark.parametrize(
    "people, message",
    [
        ("female: 1.5", "dataset.people.female: 1.5 is out of range [0.0, 1.0]"),
        ("female: yes", "dataset.people.female: expected a number, got bool True"),
        ("femal: 0.2", "dataset.people.femal: unknown key 'femal' (did you mean 'female'?)"),
        ("age: [10, 40]", "dataset.people.age[0]: 10 is out of range [18.0, 90.0]"),
        ("age: [30, 95]", "dataset.people.age[1]: 95 is out of range [18.0, 90.0]"),
        ("age: [50, 40]", "dataset.people.age: lo 50 must not exceed hi 40"),
        ("age: [30]", "dataset.people.age: expected [lo, hi] in years or {bins: "),
        ("age: 30", "dataset.people.age: expected [lo, hi] in years or {bins: "),
        ("age: {}", "dataset.people.age: an age histogram needs 'bins'"),
        ("age: {bin: []}", "dataset.people.age.bin: unknown key 'bin' (did you mean 'bins'?)"),
        ("age: {bins: []}", "dataset.people.age.bins: expected a non-empty list of [lo, hi,"),
        ("age: {bins: [[18, 30]]}", "dataset.people.age.bins[0]: expected a bin [lo, hi, weight]"),
        ("age: {bins: [[30, 30, 1]]}", "dataset.people.age.bins[0]: lo 30 must be below hi 30"),
        ("age: {bins: [[40, 30, 1]]}", "dataset.people.age.bins[0]: lo 40 must be below hi 30"),
        ("age: {bins: [[17, 30, 1]]}", "dataset.people.age.bins[0][0]: 17 is out of range"),
        ("age: {bins: [[18, 91, 1]]}", "dataset.people.age.bins[0][1]: 91 is out of range"),
        (
            "age: {bins: [[18, 30, 1], [30, 40, -1]]}",
            "dataset.people.age.bins[1][2]: a bin's weight must not be negative, got -1",
        ),
        ("age: {bins: [[18, 30, .nan]]}", "dataset.people.age.bins[0][2]: expected a finite"),
        (
            "age: {bins: [[18, 30, 0], [30, 40, 0]]}",
            "dataset.people.age.bins: the bins' weights sum to 0",
        ),
        (
            "ancestry: {asain: 1}",
            "dataset.people.ancestry.asain: unknown key 'asain' (did you mean 'asian'?)",
        ),
        ("ancestry: {african: -1}", "dataset.people.ancestry.african: -1 is out of range"),
        ("ancestry: {african: 0}", "dataset.people.ancestry: the ancestry odds sum to 0"),
        ("ancestry: [1, 0, 0]", "dataset.people.ancestry: expected a mapping, got a list"),
    ],
)
def test_bad_people_are_one_line_errors_with_a_position(tmp_path, people, message):
    path = write(tmp_path, f"people:\n  {people}\n")
    with pytest.raises(ConfigError) as error:
        config.load(path)
    assert len(error.value.problems) == 1, error.value.problems
    (problem,) = error.value.problems
    assert message in problem
    # file:line:col of the value itself: people's key is on line 6, its value indented
    assert problem.startswith(f"{path}:6:"), problem
    column = int(problem.split(":")[2])
    assert column > 3


def test_a_bad_people_value_is_refused_by_the_schema_as_well(tmp_path):
    import jsonschema

    validator = jsonschema.Draft202012Validator(config.json_schema())
    for people in (
        {"female": 2},
        {"age": [18, 95]},
        {"age": {"bins": [[18, 30]]}},
        {"age": {"bins": [[18, 30, -1]]}},
        {"ancestry": {"asain": 1}},
        {"zz": 1},
    ):
        assert not validator.is_valid({"dataset": {"samples": 4, "people": people}}), people
    good = {"female": 0.3, "age": {"bins": [[18, 30, 1]]}, "ancestry": {"asian": 1}}
    assert validator.is_valid({"dataset": {"samples": 4, "people": good}})
