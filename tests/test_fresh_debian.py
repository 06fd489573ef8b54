"""The README's two commands in bare Debian 12 and 13 roots (scripts/check_fresh_debian.sh).

Slow (10 to 30 minutes a suite on 2 cores: debootstrap, the packages, the demo and the
whole suite) and needs root and network: run with ``pytest -m slow tests/test_fresh_debian.py``.
Behind a TLS-intercepting proxy, set CA_BUNDLE to the CA file the root must trust.
"""

from __future__ import annotations

import os
import shutil
import subprocess

import pytest
from helpers import REPO

SCRIPT = REPO / "scripts" / "check_fresh_debian.sh"


@pytest.mark.slow
@pytest.mark.skipif(os.geteuid() != 0, reason="debootstrap and chroot need root")
@pytest.mark.skipif(
    not (shutil.which("debootstrap") or shutil.which("mmdebstrap") or shutil.which("apt-get")),
    reason="no debootstrap, mmdebstrap or apt-get to build a Debian root with",
)
@pytest.mark.parametrize(("suite", "python"), [("bookworm", "3.11"), ("trixie", "3.13")])
def test_readme_commands_pass_in_a_bare_debian_root(suite: str, python: str):
    result = subprocess.run(
        ["bash", str(SCRIPT), "--suite", suite],
        capture_output=True,
        text=True,
        timeout=3600,
        cwd=REPO,
    )
    assert result.returncode == 0, result.stdout + result.stderr
    for step in (
        f"debootstrap minbase {suite} ok",
        "bash scripts/demo.sh ok",
        "bash scripts/test.sh ok",
    ):
        assert f"check_fresh_debian: {step} in" in result.stdout, result.stdout
    assert " passed" in result.stdout and " failed" not in result.stdout
    assert f"({suite}, Python {python}." in result.stdout, result.stdout


def test_an_unknown_suite_is_refused_before_anything_is_built():
    result = subprocess.run(
        ["bash", str(SCRIPT), "--suite", "sid"], capture_output=True, text=True, cwd=REPO
    )
    assert result.returncode == 2
    assert result.stderr.startswith("check_fresh_debian: unknown suite 'sid'")
    assert result.stderr.count("\n") == 1 and not result.stdout
