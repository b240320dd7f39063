"""WebCamera over a video file written with cv2.VideoWriter, and ImageFolderCamera."""

from pathlib import Path

import cv2
import numpy as np
import pytest

from empirobot.errors import EmpirobotError
from empirobot.robot.interfaces import Camera
from empirobot.robot.webcam import CameraError, ImageFolderCamera, WebCamera


def _frame(i: int) -> np.ndarray:
    img = np.full((480, 640, 3), 230, np.uint8)
    cv2.rectangle(img, (50 + 40 * i, 100), (150 + 40 * i, 200), (20, 20, 20), -1)
    return img


@pytest.fixture
def video(tmp_path: Path) -> Path:
    path = tmp_path / "table.avi"
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"MJPG"), 10.0, (640, 480))
    if not writer.isOpened():
        pytest.skip("this OpenCV build cannot write MJPG .avi files")
    for i in range(3):
        writer.write(_frame(i))
    writer.release()
    return path


def test_video_file_frames_in_order(video: Path) -> None:
    with WebCamera(video) as cam:
        assert isinstance(cam, Camera)
        frames = [cam.capture() for _ in range(3)]
        for i, f in enumerate(frames):
            assert f.shape == (480, 640, 3) and f.dtype == np.uint8
            # the dark square sits where frame i drew it (MJPG is lossy: compare loosely)
            assert f[150, 100 + 40 * i].max() < 80
            assert f[150, 630].min() > 180
        assert not np.array_equal(frames[0], frames[2])
        with pytest.raises(CameraError, match="no more frames"):
            cam.capture()
    cam.close()  # twice is fine


def test_video_file_loops(video: Path) -> None:
    cam = WebCamera(video, loop=True)
    first = cam.capture()
    for _ in range(3):
        last = cam.capture()
    assert np.abs(first.astype(int) - last.astype(int)).mean() < 2.0
    cam.close()


def test_constructor_opens_nothing(tmp_path: Path) -> None:
    cam = WebCamera(tmp_path / "missing.avi")  # no error yet
    with pytest.raises(CameraError, match="does not exist"):
        cam.capture()


def test_not_a_video(tmp_path: Path) -> None:
    bad = tmp_path / "bad.avi"
    bad.write_bytes(b"this is not a video")
    with pytest.raises(EmpirobotError, match=r"bad\.avi"):
        WebCamera(bad).open()


def test_missing_device() -> None:
    with pytest.raises(CameraError, match="camera 97"):
        WebCamera(97, warmup_frames=0).open()


def test_bad_source_types() -> None:
    with pytest.raises(TypeError):
        WebCamera(1.5)  # type: ignore[arg-type]
    with pytest.raises(ValueError):
        WebCamera(-1)


def test_image_folder_replays_in_order(tmp_path: Path) -> None:
    for i in range(3):
        cv2.imwrite(str(tmp_path / f"frame_{i:03d}.png"), _frame(i))
    cv2.imwrite(str(tmp_path / "grey_999.png"), np.full((48, 64), 77, np.uint8))
    (tmp_path / "notes.txt").write_text("not an image")
    cam = ImageFolderCamera(tmp_path)
    assert [p.name for p in cam.files] == [
        "frame_000.png",
        "frame_001.png",
        "frame_002.png",
        "grey_999.png",
    ]
    for i in range(3):
        np.testing.assert_array_equal(cam.capture(), _frame(i))  # PNG is lossless
    grey = cam.capture()
    assert grey.shape == (48, 64, 3) and (grey == 77).all()
    with pytest.raises(CameraError, match="all 4 images replayed"):
        cam.capture()
    cam.close()
    cam.close()
    np.testing.assert_array_equal(cam.capture(), _frame(0))  # starts again after close


def test_image_folder_loop_and_errors(tmp_path: Path) -> None:
    with pytest.raises(CameraError, match="does not exist"):
        ImageFolderCamera(tmp_path / "nope").capture()
    with pytest.raises(CameraError, match="no images"):
        ImageFolderCamera(tmp_path).capture()
    cv2.imwrite(str(tmp_path / "a.png"), _frame(0))
    (tmp_path / "b.png").write_bytes(b"broken")
    with ImageFolderCamera(tmp_path, loop=True) as cam:
        cam.capture()
        with pytest.raises(CameraError, match=r"b\.png"):
            cam.capture()
        np.testing.assert_array_equal(cam.capture(), _frame(0))
