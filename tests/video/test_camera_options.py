"""Camera specs, the ICE address choice and the [video] extra's hint."""

from __future__ import annotations

import sys

import pytest

from telearm.errors import ExtraMissingError, ParameterError, SourceNotFoundError
from telearm.video.camera import CameraSpec, fit, open_camera, parse_camera
from telearm.video.ice import default_addresses, use_addresses


def test_camera_specs_parse_and_bad_ones_name_the_spec(tmp_path) -> None:
    assert parse_camera("pattern") == CameraSpec("pattern")
    assert parse_camera("pattern:320x240@15") == CameraSpec("pattern", "", 320, 240, 15.0)
    assert parse_camera("webcam:2") == CameraSpec("webcam", "/dev/video2")
    clip = tmp_path / "clip.mp4"
    clip.write_bytes(b"")
    assert parse_camera(f"video:{clip}") == CameraSpec("video", str(clip))
    for spec, error, message in [
        ("pattern:321x240", ParameterError, "even width"),
        ("pattern:100x100", ParameterError, "even width 224"),
        ("pattern:big", ParameterError, "pattern:WxH@FPS"),
        ("webcam:front", ParameterError, "pattern"),
        ("rtsp://x", ParameterError, "expected one of"),
        (f"video:{tmp_path / 'none.mp4'}", SourceNotFoundError, "no such video file"),
    ]:
        with pytest.raises(error, match=message) as e:
            parse_camera(spec)
        assert spec in str(e.value)


def test_frames_are_scaled_down_to_fit_never_up() -> None:
    assert fit(720, 1280, (640, 480)) == (270, 480)
    assert fit(1920, 1080, (640, 480)) == (640, 360)
    assert fit(320, 240, (640, 480)) == (320, 240)


def test_ice_stays_on_loopback_when_every_endpoint_does() -> None:
    assert default_addresses(["127.0.0.1:7447", "quic/[::1]:7447?mixed_rel=1", "localhost:1"]) == ("127.0.0.1",)
    assert default_addresses(["127.0.0.1:7447", "robot.local:7447"]) is None
    assert default_addresses(["0.0.0.0:7447"]) is None
    with pytest.raises(ParameterError, match=r"'robot\.local': expected an IP address"):
        use_addresses(("robot.local",))


def test_the_loopback_choice_is_what_ice_offers() -> None:
    ice = pytest.importorskip("aioice.ice", reason="the camera channel needs the [video] extra")
    try:
        use_addresses(("127.0.0.1", "::1"))
        assert ice.get_host_addresses(use_ipv4=True, use_ipv6=False) == ["127.0.0.1"]
        use_addresses(None)
        assert "127.0.0.1" not in ice.get_host_addresses(use_ipv4=True, use_ipv6=False)  # aioice's own choice
    finally:
        use_addresses(None)


def test_a_missing_video_extra_gives_a_one_line_hint(monkeypatch) -> None:
    monkeypatch.setitem(sys.modules, "aiortc", None)
    with pytest.raises(ExtraMissingError, match=r"pip install 'telearm\[video\]'") as e:
        open_camera(parse_camera("pattern"))
    assert "\n" not in str(e.value)


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--camera", "pattern:3x3"], "argument --camera: camera 'pattern:3x3': even width"),
        (["--camera", "video:/no/such.mp4"], "no such video file"),
        (["--camera", "pattern", "--camera-size", "100x100"], "100x100: at least 224x160"),
        (["--camera", "pattern", "--camera-size", "big"], "expected WxH"),
    ],
)
def test_bad_camera_options_stop_the_robot_before_it_opens_anything(argv, message, capsys) -> None:
    from telearm.cli import main

    with pytest.raises(SystemExit) as e:
        main(["robot", "--port", "/dev/null-not-opened", *argv])
    assert e.value.code == 2
    assert message in capsys.readouterr().err


@pytest.mark.parametrize(
    ("value", "message"),
    [("0.0.0.0:8088", "listens on loopback only"), ("192.0.2.7:80", "loopback only"), ("8088", "HOST:PORT")],
)
def test_the_camera_page_listens_on_loopback_only(value, message, capsys) -> None:
    from telearm.cli import main

    with pytest.raises(SystemExit) as e:
        main(["operator", "--input", "x.txt", "--video-http", value])
    assert e.value.code == 2
    assert message in capsys.readouterr().err
