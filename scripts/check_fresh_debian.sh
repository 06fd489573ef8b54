#!/usr/bin/env bash
# Check that the README's two commands work on a bare Debian: build a debootstrap
# minbase root of the suite, add only python3, python3-venv, git and ca-certificates,
# clone this repository's committed HEAD into it, and run `bash scripts/demo.sh` and
# `bash scripts/test.sh` there as root in a clean environment. Prints the time of each
# step; exits non-zero if any fails. Needs root, the Debian mirror and PyPI, ~3 GB disk.
#
#   bash scripts/check_fresh_debian.sh [--suite SUITE] [ROOT]
#
# SUITE: bookworm (Debian 12, Python 3.11; the default) or trixie (Debian 13, Python
# 3.13). ROOT: where to build (default: a temp dir); a ROOT already built is reused if it
# is of the same suite.
# Environment: MIRROR (default http://deb.debian.org/debian); CA_BUNDLE, a CA file the
# root must also trust (behind a TLS-intercepting proxy); KEEP_ROOT=1 keeps the root.
# The same check as a container: see the Dockerfile (FROM debian:$SUITE-slim).
set -euo pipefail
repo=$(cd "$(dirname "$0")/.." && pwd)
usage="usage: check_fresh_debian.sh [--suite bookworm|trixie] [ROOT]"
suite=bookworm
if [ "${1:-}" = --suite ] && [ $# -ge 2 ]; then
    suite=$2
    shift 2
fi
case $suite in
bookworm) release="Debian 12" ;;
trixie) release="Debian 13" ;;
*)
    echo "check_fresh_debian: unknown suite '$suite' (bookworm or trixie); $usage" >&2
    exit 2
    ;;
esac
if [ $# -gt 1 ] || [[ ${1:-} == -* ]]; then
    echo "check_fresh_debian: $usage" >&2
    exit 2
fi
if [ "$(id -u)" != 0 ]; then
    echo "check_fresh_debian: needs root (debootstrap, mount, chroot)" >&2
    exit 1
fi
root=${1:-$(mktemp -d /tmp/mimika-debian.XXXXXX)}
mirror=${MIRROR:-http://deb.debian.org/debian}
log=$(mktemp /tmp/mimika-debian-log.XXXXXX)
keep=${KEEP_ROOT:-${1:+1}}

cleanup() {
    for mount in dev/pts dev proc; do umount -l "$root/$mount" 2>/dev/null || true; done
    if [ -z "$keep" ]; then rm -rf "$root"; fi
    rm -f "$log"
}
trap cleanup EXIT

step() {  # step NAME COMMAND...: run it, print its time, show the log tail on failure
    local name=$1 start rc=0
    shift
    start=$(date +%s)
    "$@" >"$log" 2>&1 || rc=$?
    if [ "$rc" != 0 ]; then
        tail -n 40 "$log" >&2
        echo "check_fresh_debian: $name FAILED (exit $rc) after $(($(date +%s) - start)) s" >&2
        exit 1
    fi
    echo "check_fresh_debian: $name ok in $(($(date +%s) - start)) s"
}

in_root() {  # a login-like clean environment, as on a fresh machine
    chroot "$root" /usr/bin/env -i HOME=/root LANG=C.UTF-8 TERM=dumb \
        PATH=/usr/local/sbin:/usr/local/bin:/usr/sbin:/usr/bin:/sbin:/bin "$@"
}

bootstrap() {
    if ! command -v debootstrap >/dev/null && ! command -v mmdebstrap >/dev/null; then
        apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq debootstrap
    fi
    if command -v debootstrap >/dev/null; then
        debootstrap --variant=minbase "$suite" "$root" "$mirror"
    else
        mmdebstrap --variant=minbase "$suite" "$root" "$mirror"
    fi
}

base_packages() {
    cp /etc/resolv.conf "$root/etc/resolv.conf"
    in_root apt-get update -qq
    in_root env DEBIAN_FRONTEND=noninteractive \
        apt-get install -y -qq python3 python3-venv git ca-certificates
    if [ -n "${CA_BUNDLE:-}" ]; then cat "$CA_BUNDLE" >>"$root/etc/ssl/certs/ca-certificates.crt"; fi
}

readme_command() {  # readme_command SCRIPT: the README's `bash scripts/SCRIPT`
    in_root bash -c "cd /root/mimika && bash scripts/$1"
}

if [ ! -x "$root/usr/bin/apt-get" ]; then
    step "debootstrap minbase $suite" bootstrap
elif ! grep -qx "VERSION_CODENAME=$suite" "$root/etc/os-release"; then
    # A reused root of another suite would check the wrong release.
    echo "check_fresh_debian: $root is not a $suite root; give another ROOT" >&2
    exit 1
fi
mount -t proc proc "$root/proc"
mount --bind /dev "$root/dev"
mount --bind /dev/pts "$root/dev/pts"
step "apt-get install python3 python3-venv git ca-certificates" base_packages
rm -rf "$root/root/mimika"
step "git clone $(git -C "$repo" rev-parse --short HEAD)" git clone -q "$repo" "$root/root/mimika"
step "bash scripts/demo.sh" readme_command demo.sh
grep -a "run-pipeline: happiness: rendered" "$log" || true
step "bash scripts/test.sh" readme_command test.sh
grep -a "^SKIPPED" "$log" || true  # what a bare root cannot test, with pytest's reason
tail -n 1 "$log"
python=$(in_root python3 -c 'import platform; print(platform.python_version())')
echo "check_fresh_debian: both README commands pass in a bare $release ($suite, Python $python) root ($root)"
