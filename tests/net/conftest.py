"""Fixtures for the network stations: keys made once, a robot file with narrow limits, a station rig."""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import pytest

pytest.importorskip("zenoh", reason="the network stations need the [net] extra (eclipse-zenoh)")
pytest.importorskip("cryptography", reason="the network stations need the [net] extra (cryptography)")

from telearm.net.keys import make_keys
from telearm.net.rig import StationRig
from telearm.servo import Robot, load_robot

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="session")
def keys(tmp_path_factory: pytest.TempPathFactory) -> Path:
    folder = tmp_path_factory.mktemp("keys")
    make_keys(folder)
    return folder


@pytest.fixture(scope="session")
def other_keys(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A second CA and its certificates: right names, wrong signer."""
    folder = tmp_path_factory.mktemp("other-keys")
    make_keys(folder)
    return folder


@pytest.fixture(scope="session")
def narrow_robot_file(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The paper's robot with limits of 20..160 degrees, which the recorded motion goes past."""
    text = (ROOT / "robots" / "telebot.toml").read_text()
    text = text.replace("limits = [0.0, 180.0]", "limits = [20.0, 160.0]").replace("rest = 180.0", "rest = 160.0")
    path = tmp_path_factory.mktemp("robot") / "narrow.toml"
    path.write_text(text)
    return path


@pytest.fixture(scope="session")
def narrow_robot(narrow_robot_file: Path) -> Robot:
    return load_robot(narrow_robot_file)


@pytest.fixture
def rig(tmp_path: Path, keys: Path, narrow_robot_file: Path) -> Iterator[StationRig]:
    with StationRig(tmp_path, keys, narrow_robot_file) as r:
        yield r
