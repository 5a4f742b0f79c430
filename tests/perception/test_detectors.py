import cv2
import numpy as np
import pytest

from sarbot.perception.detectors import detect_fire_hsv, detect_victims


def canvas() -> np.ndarray:
    return np.full((480, 640, 3), 128, dtype=np.uint8)


def test_finds_each_blue_blob_with_centroid_and_area() -> None:
    img = canvas()
    cv2.rectangle(img, (100, 200), (159, 299), (20, 40, 200), -1)  # RGB blue: 60 x 100 px
    cv2.circle(img, (450, 240), 40, (30, 60, 220), -1)
    dets = detect_victims(img)
    assert len(dets) == 2  # two victims in one frame stay two
    big, small = dets
    assert big.area_px == pytest.approx(60 * 100, rel=0.02)
    assert big.centroid_px == pytest.approx((129.5, 249.5), abs=0.5)
    assert big.box_px == (100, 200, 160, 300)
    assert small.centroid_px == pytest.approx((450, 240), abs=0.5)
    assert small.area_px == pytest.approx(np.pi * 40**2, rel=0.03)


def test_nothing_without_blue_and_small_blobs_ignored() -> None:
    img = canvas()
    cv2.rectangle(img, (100, 100), (300, 300), (200, 40, 30), -1)  # red
    cv2.rectangle(img, (400, 100), (410, 110), (20, 40, 200), -1)  # tiny blue speck (121 px)
    assert detect_victims(img) == []


@pytest.mark.parametrize(
    "frame",
    [
        np.zeros((480, 640, 3), np.uint8),
        np.full((480, 640, 3), 255, np.uint8),
        np.zeros((480, 640), np.uint8),
        np.zeros((2, 2, 3), np.uint8),
        np.zeros((480, 640, 4), np.uint8),
        np.zeros((480, 640, 3), np.float32),
    ],
)
def test_degenerate_frames_give_nothing_and_do_not_crash(frame: np.ndarray) -> None:
    assert detect_victims(frame) == []
    assert detect_fire_hsv(frame) == []


def test_fire_colours_yes_skin_no() -> None:
    img = canvas()
    cv2.rectangle(img, (50, 50), (200, 250), (255, 140, 0), -1)  # orange flame
    cv2.rectangle(img, (300, 50), (450, 250), (222, 171, 135), -1)  # skin
    dets = detect_fire_hsv(img)
    assert len(dets) == 1 and dets[0].box_px[0] == 50
