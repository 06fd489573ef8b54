"""The JSON Schema of a config file, for editors (``run-pipeline --print-schema``)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from pipeline.config.sections import CONFIG
from pipeline.config.spec import schema_of

SCHEMA_FILE = Path(__file__).resolve().parents[2] / "configs" / "mimika.schema.json"
"""The schema as committed for editors (``run-pipeline --print-schema`` writes it)."""
SCHEMA_HEADER = "# yaml-language-server: $schema="
"""First line of every shipped config, followed by the schema file's relative path."""


def json_schema() -> dict[str, Any]:
    """The JSON Schema (draft 2020-12) of a config file, made from ``CONFIG``.

    It requires no key: a file may be a base that others ``extends`` (``REQUIRED``
    holds once the chain is merged). The schema accepts every config the validator
    accepts; rules across keys (a rectangle's ranges, increasing key times, known
    channel names, files on disk) stay with the validator.
    """
    return {
        "$schema": "https://json-schema.org/draft/2020-12/schema",
        "title": "Mimika job config",
        **schema_of(CONFIG),
        "type": "object",
    }
