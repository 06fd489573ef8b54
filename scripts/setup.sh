#!/usr/bin/env bash
# Set up everything Mimika needs on a fresh Debian/Ubuntu machine (slim container images
# and debootstrap minbase roots included): the shared libraries the wheels link, the
# system libLLVM that Dr.Jit's LLVM backend loads, a virtualenv in .venv, the Python
# packages, and a final check that the native modules load.
# Idempotent: a second run only checks. Needs root (or sudo) for apt-get.
set -euo pipefail
cd "$(dirname "$0")/.."

PYTHON=${PYTHON:-python3}
SUDO=""
if [ "$(id -u)" != 0 ] && command -v sudo >/dev/null 2>&1; then SUDO=sudo; fi
APT_UPDATED=""
apt_install() {
    if [ -z "$APT_UPDATED" ]; then $SUDO apt-get update -qq; APT_UPDATED=1; fi
    DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq "$@" >/dev/null
}

# Shared libraries the wheels link but a minimal root lacks, as soname:package. `ldd` on
# every .so of drjit, mitsuba, OpenEXR and pyoidn in a debootstrap minbase bookworm root
# (scripts/check_fresh_debian.sh) finds only libatomic.so.1 (drjit, mitsuba) missing
# among the libraries they need; the others it reports are optional plugins loaded only
# when present (libcuda, HIP, Level Zero/UMF GPU devices of OIDN, hwloc for TBB pinning).
SYSTEM_LIBS="libatomic.so.1:libatomic1"
# (The cache listing is read whole first: `grep -q` in a pipe could stop ldconfig with
# SIGPIPE, which pipefail would count as "missing".)
cache=$("$(command -v ldconfig || echo /sbin/ldconfig)" -p)
for entry in $SYSTEM_LIBS; do
    if ! grep -qF "${entry%%:*}" <<<"$cache"; then
        echo "setup: installing ${entry#*:} (${entry%%:*}, needed by the Dr.Jit/Mitsuba wheels)" >&2
        apt_install "${entry#*:}"
    fi
done

# Dr.Jit rejects libLLVM 14 and crashes inside libLLVM 15: need >= 16.
# (ls fails when one of the globs matches nothing; under pipefail that must not count.)
has_llvm() {
    { ls /usr/lib/*-linux-gnu/libLLVM*.so* /usr/lib/llvm-*/lib/libLLVM*.so* 2>/dev/null || true; } \
        | grep -Eq 'libLLVM[-.]?(1[6-9]|[2-9][0-9])'
}
if ! has_llvm; then
    echo "setup: installing libllvm19 for Dr.Jit's LLVM backend" >&2
    apt_install libllvm19
fi

# tests/app/test_serve_browser.py drives Debian's chromium through Playwright (which never
# downloads a browser of its own); only the test script asks for it. Without it (a
# distribution whose chromium is a snap stub, say) that test skips and says so.
if [ -n "${MIMIKA_TEST_BROWSER:-}" ] && ! command -v chromium >/dev/null 2>&1; then
    echo "setup: installing chromium for the browser test" >&2
    apt_install chromium || echo "setup: chromium could not be installed; the browser test will skip" >&2
fi

if [ ! -x .venv/bin/python ]; then
    if ! "$PYTHON" -m venv .venv 2>/dev/null; then
        echo "setup: installing python3-venv" >&2
        rm -rf .venv
        apt_install python3-venv
        "$PYTHON" -m venv .venv
    fi
fi

stamp=.venv/.mimika-installed
if [ ! -f "$stamp" ] || [ pyproject.toml -nt "$stamp" ]; then
    echo "setup: installing Python packages into .venv" >&2
    .venv/bin/python -m pip install -q --upgrade pip
    # distributed too (Ray: a 70 MB wheel, 250 MB installed): CI runs the Ray executor's tests.
    .venv/bin/python -m pip install -q -e '.[dev,distributed]'
    touch "$stamp"
fi

# tests/test_torch.py needs the torch extra, which only the test script asks for, apart
# from the rest: pip takes torch 2.13.0's CPU wheel that lies on the CI machines for
# Python 3.11 (about 30 s); another Python would download a CUDA build of several GB, so
# it is left out there and the torch tests skip, saying so.
if [ -n "${MIMIKA_TEST_TORCH:-}" ] \
    && ! .venv/bin/python -c 'import importlib.util as u, sys; sys.exit(u.find_spec("torch") is None)'; then
    if .venv/bin/python -c 'import sys; sys.exit(sys.version_info[:2] != (3, 11))'; then
        echo "setup: installing the torch extra (torch 2.13.0, CPU)" >&2
        # torch itself from the local wheel only (--no-index): where there is none, pip
        # fails at once instead of downloading a CUDA build; its dependencies then come
        # from the package index as usual.
        if .venv/bin/python -m pip install -q --no-index --no-deps 'torch==2.13.0'; then
            .venv/bin/python -m pip install -q -e '.[torch]' \
                || echo "setup: the torch extra's dependencies failed; tests/test_torch.py will skip" >&2
        else
            echo "setup: no local torch 2.13.0 wheel; tests/test_torch.py will skip" >&2
        fi
    else
        echo "setup: the torch extra is left out on Python != 3.11; tests/test_torch.py will skip" >&2
    fi
fi

# The native modules must load now; otherwise one line names the missing library.
.venv/bin/python -m pipeline.jit
