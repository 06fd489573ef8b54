"""The README's two commands in a bare Debian 12 root (scripts/check_fresh_debian.sh).

Slow (about 10 minutes on 2 cores: debootstrap, the packages, the demo and the whole
suite) and needs root and network: run with ``pytest -m slow tests/test_fresh_debian.py``.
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
def test_readme_commands_pass_in_a_bare_debian_12_root():
    result = subprocess.run(
        ["bash", str(SCRIPT)], capture_output=True, text=True, timeout=3600, cwd=REPO
    )
    assert result.returncode == 0, result.stdout + result.stderr
    for step in ("bash scripts/demo.sh ok", "bash scripts/test.sh ok"):
        assert f"check_fresh_debian: {step} in" in result.stdout, result.stdout
    assert " passed" in result.stdout and " failed" not in result.stdout
