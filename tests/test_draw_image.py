"""Image loading, bad images and fitting onto the paper."""

from __future__ import annotations

import struct
import subprocess
import sys
import zlib

import cv2
import numpy as np
import pytest

from urctl.errors import (
    ImageDecodeError,
    ImageNotFoundError,
    ImageTooLargeError,
    NoEdgesError,
    UrctlError,
)
from urctl.tasks.draw.image import (
    decode_image,
    fit_to_paper,
    image_size_from_header,
    load_image,
    resize_for_drawing,
    to_grayscale,
)
from urctl.tasks.draw.plan import StrokeOptions, TraceOptions, plan_drawing


def _png_header(w: int, h: int) -> bytes:
    ihdr = struct.pack(">IIBBBBB", w, h, 8, 0, 0, 0, 0)
    chunk = b"IHDR" + ihdr
    return (
        b"\x89PNG\r\n\x1a\n" + struct.pack(">I", 13) + chunk + struct.pack(">I", zlib.crc32(chunk))
    )


def test_load_png_and_jpeg(tmp_path):
    img = np.zeros((40, 60, 3), np.uint8)
    img[10:30, 20:40] = (0, 128, 255)
    for ext in (".png", ".jpg"):
        p = tmp_path / f"x{ext}"
        cv2.imwrite(str(p), img)
        g = load_image(p)
        assert g.shape == (40, 60) and g.dtype == np.uint8
        assert image_size_from_header(p.read_bytes()) == (60, 40)


def test_header_sizes_of_other_formats(tmp_path):
    img = np.zeros((33, 47), np.uint8)
    for ext in (".bmp", ".webp"):
        ok, buf = cv2.imencode(ext, img)
        assert ok
        assert image_size_from_header(buf.tobytes()) == (47, 33)
    gif = b"GIF89a" + struct.pack("<HH", 47, 33) + b"\x00" * 10
    assert image_size_from_header(gif) == (47, 33)
    assert image_size_from_header(b"not an image") is None


def test_jpeg_exif_orientation_is_applied():
    img = np.full((20, 40), 255, np.uint8)
    img[:, :5] = 0  # dark band on the left
    _, buf = cv2.imencode(".jpg", img)
    data = bytearray(buf.tobytes())
    # APP1 Exif segment with Orientation = 6 (rotate 90 deg clockwise to display)
    tiff = b"MM\x00\x2a\x00\x00\x00\x08" + b"\x00\x01" + b"\x01\x12\x00\x03\x00\x00\x00\x01"
    tiff += b"\x00\x06\x00\x00" + b"\x00\x00\x00\x00"
    app1 = b"Exif\x00\x00" + tiff
    seg = b"\xff\xe1" + struct.pack(">H", len(app1) + 2) + app1
    data[2:2] = seg
    g = decode_image(bytes(data), "rot.jpg")
    assert g.shape == (40, 20)
    assert g[:5].mean() < 100  # the left band is now on top


def test_alpha_is_composited_over_white():
    rgba = np.zeros((4, 4, 4), np.uint8)  # black but fully transparent
    assert np.all(to_grayscale(rgba) == 255)
    rgba[..., 3] = 255
    assert np.all(to_grayscale(rgba) == 0)
    assert to_grayscale(np.ones((3, 3))).max() == 255  # float in 0..1


def test_missing_file(tmp_path):
    with pytest.raises(ImageNotFoundError, match="not found"):
        load_image(tmp_path / "nope.png")
    with pytest.raises(ImageNotFoundError):
        plan_drawing(tmp_path / "nope.png")


@pytest.mark.parametrize(
    "data",
    [
        b"",
        b"garbage bytes that are not an image" * 10,
        _png_header(64, 64) + b"\x00" * 50,
        b"\xff\xd8\xff\xe0" + b"\x00" * 40,
    ],
)
def test_corrupt_bytes(tmp_path, data):
    p = tmp_path / "bad.png"
    p.write_bytes(data)
    with pytest.raises(ImageDecodeError) as exc:
        plan_drawing(p)
    assert isinstance(exc.value, UrctlError)
    assert "\n" not in str(exc.value)


def test_truncated_real_png(tmp_path):
    _, buf = cv2.imencode(
        ".png", np.random.default_rng(0).integers(0, 255, (200, 200), dtype=np.uint8)
    )
    p = tmp_path / "trunc.png"
    p.write_bytes(buf.tobytes()[: len(buf) // 3])
    with pytest.raises(ImageDecodeError):
        load_image(p)


def test_huge_image_refused_from_header_before_decoding(tmp_path):
    p = tmp_path / "huge.png"
    p.write_bytes(_png_header(10000, 5000) + b"\x00" * 100)  # 50 MP claimed, no pixel data
    with pytest.raises(ImageTooLargeError) as exc:
        plan_drawing(p)
    assert exc.value.width == 10000 and exc.value.height == 5000
    assert "megapixels" in str(exc.value) and "downscale" in str(exc.value)


def test_huge_jpeg_header_and_custom_limit(tmp_path):
    _, buf = cv2.imencode(".jpg", np.zeros((300, 400), np.uint8))
    with pytest.raises(ImageTooLargeError):
        decode_image(buf.tobytes(), "x.jpg", max_pixels=100_000)
    assert decode_image(buf.tobytes(), "x.jpg").shape == (300, 400)
    with pytest.raises(ImageTooLargeError):
        plan_drawing(np.zeros((300, 400), np.uint8), trace=TraceOptions(max_pixels=1000))


def test_blank_images_have_no_edges(tmp_path):
    for value in (255, 0, 128):
        p = tmp_path / f"blank{value}.png"
        cv2.imwrite(str(p), np.full((100, 80), value, np.uint8))
        with pytest.raises(NoEdgesError, match="blank"):
            plan_drawing(p)
    noisy = np.clip(200 + np.random.default_rng(1).normal(0, 2, (100, 100)), 0, 255)
    with pytest.raises(NoEdgesError):
        plan_drawing(noisy.astype(np.uint8))


def test_fit_keeps_aspect_and_margin():
    fit = fit_to_paper((400, 100), "a4", margin_mm=10)
    assert fit.scale_mm_per_px == pytest.approx(190 / 400)
    corners = fit.to_paper(np.array([[-0.5, -0.5], [399.5, 99.5]]))
    np.testing.assert_allclose(corners[:, 0], [10, 200])
    h_mm = 100 * 190 / 400
    np.testing.assert_allclose(sorted(corners[:, 1]), [148.5 - h_mm / 2, 148.5 + h_mm / 2])
    # image top (row -0.5) is the high paper y
    assert corners[0, 1] > corners[1, 1]
    back = fit.to_pixels(corners)
    np.testing.assert_allclose(back, [[-0.5, -0.5], [399.5, 99.5]])
    tall = fit_to_paper((100, 1000), (200, 200), 5)
    assert tall.scale_mm_per_px == pytest.approx(0.19)


def test_resize_only_shrinks():
    img = np.zeros((3000, 1500), np.uint8)
    assert resize_for_drawing(img, 1024).shape == (1024, 512)
    small = np.zeros((100, 50), np.uint8)
    assert resize_for_drawing(small, 1024) is small


def test_import_urctl_stays_numpy_only():
    import os
    from pathlib import Path

    import urctl

    src = str(Path(next(iter(urctl.__path__))).parent)
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([src, os.environ.get("PYTHONPATH", "")]))
    code = (
        "import sys, urctl, urctl.se3; "
        "bad = [m for m in ('cv2', 'scipy') if m in sys.modules]; "
        "print(bad); sys.exit(1 if bad else 0)"
    )
    r = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, env=env, check=False
    )
    assert r.returncode == 0, r.stdout + r.stderr


def test_missing_opencv_or_scipy_names_the_draw_extra(monkeypatch):
    from urctl.errors import OptionalDependencyError
    from urctl.tasks.draw import _deps

    monkeypatch.setattr(_deps, "_cv2_module", None)
    with pytest.raises(OptionalDependencyError, match=r"urctl\[draw\]"):
        plan_drawing(np.eye(20, dtype=np.uint8) * 255)
    monkeypatch.undo()
    monkeypatch.setattr(_deps, "_ckdtree", None)
    with pytest.raises(OptionalDependencyError, match="scipy"):
        plan_drawing(np.eye(20, dtype=np.uint8) * 255, strokes=StrokeOptions(merge_tol_mm=0.5))
