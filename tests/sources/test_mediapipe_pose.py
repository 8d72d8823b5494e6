"""MediaPipe Pose on the real curl video and on a picture that ships inside an installed package."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from telearm.skeleton import BLAZEPOSE, SkeletonSequence

mp = pytest.importorskip("mediapipe", reason="mediapipe is not installed: pip install 'telearm[mediapipe]'")

from telearm.sources.mediapipe_pose import MediaPipeSource, estimate_image, world_to_kinect  # noqa: E402


def _elbow_angle(s: np.ndarray, e: np.ndarray, w: np.ndarray) -> np.ndarray:
    u, v = s - e, w - e
    cos = np.sum(u * v, -1) / (np.linalg.norm(u, axis=-1) * np.linalg.norm(v, axis=-1))
    return np.degrees(np.arccos(np.clip(cos, -1, 1)))


def test_axes_conversion_is_a_proper_rotation() -> None:
    p = np.array([[0.1, -0.4, -0.2]])
    np.testing.assert_array_equal(world_to_kinect(p), [[-0.1, 0.4, -0.2]])


@pytest.fixture(scope="module")
def curls(shared_data: Path) -> tuple[SkeletonSequence, MediaPipeSource]:
    video = shared_data / "video" / "dumbells.mp4"
    if not video.is_file():
        pytest.skip(f"{video} is absent")
    src = MediaPipeSource(video, every=3)  # 91 of the 272 frames keep this test to a few seconds
    return SkeletonSequence.from_frames(list(src)), src


def test_video_landmarks_come_out_with_the_video_times(curls: tuple[SkeletonSequence, MediaPipeSource]) -> None:
    seq, src = curls
    assert seq.joint_set is BLAZEPOSE
    assert src.frames_read == 272 and len(seq) == 91
    np.testing.assert_allclose(seq.timestamps, np.arange(91) * 0.1, atol=1e-6)  # every 3rd of 30 frames/s
    assert src.frames_without_person == 0
    assert np.all(np.isfinite(seq.positions))
    assert np.median(seq.joint_confidence("ShoulderLeft")) > 0.9
    assert np.all((seq.confidence >= 0) & (seq.confidence <= 1))


def test_video_is_in_our_convention(curls: tuple[SkeletonSequence, MediaPipeSource]) -> None:
    seq, _ = curls
    # y up: the head is above the hips; the person's left shoulder at smaller x (as in the Kinect files);
    # z away from the camera: the curled forearms come in front of the shoulders.
    assert np.median(seq.joint("Head")[:, 1] - seq.joint("HipLeft")[:, 1]) > 0.3
    assert np.median(seq.joint("ShoulderLeft")[:, 0] - seq.joint("ShoulderRight")[:, 0]) < -0.2
    for side in ("Left", "Right"):
        assert np.max(seq.joint(f"Wrist{side}")[:, 2] - seq.joint(f"Shoulder{side}")[:, 2]) < 0


@pytest.mark.parametrize("side", ["Left", "Right"])
def test_arm_lengths_are_plausible_and_the_elbow_follows_the_curl(
    curls: tuple[SkeletonSequence, MediaPipeSource], side: str
) -> None:
    seq, _ = curls
    s, e, w = (seq.joint(f"{j}{side}") for j in ("Shoulder", "Elbow", "Wrist"))
    upper = np.linalg.norm(e - s, axis=-1)
    assert 0.2 <= np.median(upper) <= 0.4
    assert 0.15 <= np.median(np.linalg.norm(w - e, axis=-1)) <= 0.4
    elbow = _elbow_angle(s, e, w)
    assert np.ptp(elbow) > 40, f"{side} elbow moved only {np.ptp(elbow):.0f} degrees"


def test_picture_shipped_in_matplotlib() -> None:
    import matplotlib

    picture = Path(matplotlib.get_data_path()) / "sample_data" / "grace_hopper.jpg"
    if not picture.is_file():
        pytest.skip(f"{picture} is not in this matplotlib install")
    sk = estimate_image(picture)  # a head-and-shoulders portrait: the elbows are just out of the frame
    assert sk is not None and sk.joint_set is BLAZEPOSE
    assert sk.joint_confidence("ShoulderLeft") > 0.9 and sk.joint_confidence("ShoulderRight") > 0.9
    width = np.linalg.norm(sk.joint("ShoulderLeft") - sk.joint("ShoulderRight"))
    assert 0.25 <= width <= 0.45
    assert sk.joint("Head")[1] > sk.joint("ShoulderLeft")[1]
    assert sk.joint("ShoulderLeft")[0] < sk.joint("ShoulderRight")[0]
    for side in ("Left", "Right"):
        assert 0.2 <= np.linalg.norm(sk.joint(f"Elbow{side}") - sk.joint(f"Shoulder{side}")) <= 0.4


def _video(shared_data: Path) -> Path:
    video = shared_data / "video" / "dumbells.mp4"
    if not video.is_file():
        pytest.skip(f"{video} is absent")
    return video


def test_the_full_model_is_the_one_in_the_wheel() -> None:
    from telearm.sources.mediapipe_pose import bundled_model_path, pose_model_available

    assert bundled_model_path("full").is_file()
    assert pose_model_available("full") == (True, "") and pose_model_available(None) == (True, "")


def test_a_missing_lite_model_is_refused_with_its_path_and_never_downloaded(
    shared_data: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    from mediapipe.python.solutions import download_utils

    from telearm.errors import SourceNotFoundError
    from telearm.sources import mediapipe_pose

    absent = tmp_path / "pose_landmark_lite.tflite"
    monkeypatch.setattr(mediapipe_pose, "bundled_model_path", lambda n: tmp_path / f"pose_landmark_{n}.tflite")

    def no_download(path: str) -> None:
        raise AssertionError(f"MediaPipe was asked to download {path}")

    monkeypatch.setattr(download_utils, "download_oss_model", no_download)
    ok, why = mediapipe_pose.pose_model_available("lite")
    assert not ok and str(absent) in why and "never" in why
    with pytest.raises(SourceNotFoundError, match=r"pose_landmark_lite\.tflite"):
        MediaPipeSource(_video(shared_data), model="lite")
    with pytest.raises(SourceNotFoundError, match="not found"):
        MediaPipeSource(_video(shared_data), model=tmp_path / "nothing.task")


def test_smoothing_off_gives_other_landmarks_on_the_same_frames_and_times_each_step(shared_data: Path) -> None:
    video = _video(shared_data)
    smooth = MediaPipeSource(video, max_frames=12)
    raw = MediaPipeSource(video, max_frames=12, smooth=False)
    a, b = SkeletonSequence.from_frames(list(smooth)), SkeletonSequence.from_frames(list(raw))
    np.testing.assert_array_equal(a.timestamps, b.timestamps)
    wrist = np.linalg.norm(a.joint("WristLeft") - b.joint("WristLeft"), axis=-1)
    assert wrist[0] < 1e-6  # the first frame has nothing to smooth with
    assert np.max(wrist[1:]) > 1e-4  # afterwards the smoothing moves the landmarks
    for src in (smooth, raw):
        assert len(src.decode_s) == len(src.estimate_s) == 12
        assert all(d > 0 for d in src.decode_s) and all(e > 0 for e in src.estimate_s)


def test_the_cli_refuses_a_pose_model_it_cannot_run(
    shared_data: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    from telearm.cli import main

    code = main(["record", "--source", f"video:{_video(shared_data)}", "--out", str(tmp_path / "s.mcap"),
                 "--pose-model", str(tmp_path / "missing.task"), "--quiet"])  # fmt: skip
    assert code == 2
    assert "missing.task not found" in capsys.readouterr().err
