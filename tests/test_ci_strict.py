"""Under CI a missing firmware tool or package fails `make test`; on a user's machine it is a friendly skip.

The tools are simulated as absent: the firmware Makefile runs with a PATH where nothing is found, and
scripts/install-system-deps.sh with fake dpkg-query, id, sudo and apt-get first on its PATH (so nothing is
ever installed by these tests).
"""

from __future__ import annotations

import os
import shutil
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
MAKE = shutil.which("make")
BASH = shutil.which("bash")

pytestmark = pytest.mark.skipif(MAKE is None or BASH is None, reason="make and bash are needed")


def _env(ci: str | None, path: str) -> dict[str, str]:
    env = {"PATH": path, "HOME": os.environ.get("HOME", "/tmp"), "LANG": "C"}
    if ci is not None:
        env["CI"] = ci
    return env


def _firmware_make(tmp_path: Path, target: str, ci: str | None) -> subprocess.CompletedProcess[str]:
    nothing = tmp_path / "empty-bin"  # no avr-g++, no pkg-config (so no simavr), no cmake, no clang
    nothing.mkdir(exist_ok=True)
    assert MAKE is not None
    return subprocess.run(
        [MAKE, "--no-print-directory", "-C", str(ROOT / "firmware"), target],
        env=_env(ci, str(nothing)), capture_output=True, text=True, timeout=60,
    )  # fmt: skip


@pytest.mark.parametrize("ci", [None, "", "false", "0"])
def test_firmware_parts_without_their_tools_are_skipped_off_ci(tmp_path: Path, ci: str | None) -> None:
    r = _firmware_make(tmp_path, "test", ci)
    assert r.returncode == 0, r.stderr
    assert r.stdout.splitlines() == [
        "skipped: host unit tests: cmake missing",
        "skipped: fuzz run: clang with libFuzzer (clang, libclang-rt-14-dev) missing",
        "skipped: simavr tests: avr-g++ simavr/libsimavr-dev missing",
        "skipped: firmware image: avr-g++ (gcc-avr, avr-libc) missing",
    ]


@pytest.mark.parametrize("target", ["test", "host-test", "fuzz-check", "sim-test"])
@pytest.mark.parametrize("ci", ["true", "1"])
def test_firmware_parts_without_their_tools_fail_under_ci(tmp_path: Path, ci: str, target: str) -> None:
    r = _firmware_make(tmp_path, target, ci)
    assert r.returncode != 0
    assert f"error: CI={ci} and a firmware part cannot run" in r.stderr


def _fake_bin(tmp_path: Path, uid: int, apt_ok: bool) -> Path:
    """dpkg-query that knows no package, id -u printing ``uid``, sudo refusing, apt-get failing or not."""
    fake = tmp_path / "fake-bin"
    fake.mkdir()
    scripts = {
        "dpkg-query": "exit 1",
        "id": f"echo {uid}",
        "sudo": "exit 1",
        "apt-get": "exit 0" if apt_ok else "echo 'E: Unable to locate package' >&2; exit 100",
    }
    for name, body in scripts.items():
        (fake / name).write_text(f"#!/bin/sh\n{body}\n")
        (fake / name).chmod(0o755)
    return fake


def _install_deps(fake: Path, ci: str | None) -> subprocess.CompletedProcess[str]:
    assert BASH is not None
    path = f"{fake}:/usr/bin:/bin"
    return subprocess.run(
        [BASH, str(ROOT / "scripts" / "install-system-deps.sh")],
        env=_env(ci, path), capture_output=True, text=True, timeout=60,
    )  # fmt: skip


@pytest.mark.parametrize(
    ("uid", "apt_ok", "problem"),
    [
        (1000, True, "firmware tests need: gcc-avr avr-libc"),  # no root, no sudo
        (0, False, "apt-get failed to install gcc-avr"),  # root, but apt fails
        (0, True, "still not installed after apt-get: gcc-avr"),  # apt "succeeds" yet nothing is there
    ],
)
def test_missing_packages_are_a_note_off_ci_and_an_error_under_ci(
    tmp_path: Path, uid: int, apt_ok: bool, problem: str
) -> None:
    fake = _fake_bin(tmp_path, uid, apt_ok)
    user = _install_deps(fake, None)
    assert user.returncode == 0 and f"note: {problem}" in user.stderr, user.stderr
    ci = _install_deps(fake, "true")
    assert ci.returncode == 1 and f"error: {problem}" in ci.stderr, ci.stderr
