"""Demo and benchmark images generated with numpy/OpenCV (no downloads, no third-party art).

Every image here is made by this code, so it is covered by the project's own licence; the
PNGs under ``assets/`` are these images written by :func:`write_assets`. All functions return
grayscale ``(size, size)`` uint8 images (0 = black ink, 255 = white paper).
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from urctl.tasks.draw._deps import cv2 as _cv2

__all__ = ["ASSET_NAMES", "line_art", "logo", "photo", "smiley", "write_assets"]

Image = NDArray[np.uint8]


def smiley(size: int = 256) -> Image:
    """A smiley: face circle, two eyes, a smile arc (black lines on white)."""
    cv2 = _cv2()
    img = np.full((size, size), 255, np.uint8)
    c = size // 2
    t = max(2, size // 64)
    cv2.circle(img, (c, c), int(0.42 * size), 0, t, cv2.LINE_AA)
    for ex in (-1, 1):
        cv2.ellipse(
            img,
            (c + ex * size // 6, int(0.38 * size)),
            (size // 22, size // 14),
            0,
            0,
            360,
            0,
            -1,
            cv2.LINE_AA,
        )
    cv2.ellipse(
        img,
        (c, int(0.55 * size)),
        (int(0.24 * size), int(0.18 * size)),
        0,
        15,
        165,
        0,
        t,
        cv2.LINE_AA,
    )
    return img


def logo(size: int = 512) -> Image:
    """A logo-like filled silhouette: a bird on a shield with a star cut-out, plus lettering."""
    cv2 = _cv2()
    img = np.full((size, size), 255, np.uint8)
    s = size / 512.0

    def pts(a: Sequence[tuple[float, float]]) -> NDArray[np.int32]:
        return (np.array(a) * s).round().astype(np.int32).reshape(-1, 1, 2)

    shield = [(96, 60), (416, 60), (416, 250), (380, 340), (256, 440), (132, 340), (96, 250)]
    cv2.fillPoly(img, [pts(shield)], 0, cv2.LINE_AA)
    inner = [(116, 80), (396, 80), (396, 246), (364, 330), (256, 416), (148, 330), (116, 246)]
    cv2.fillPoly(img, [pts(inner)], 255, cv2.LINE_AA)
    bird = [
        (150, 300),
        (210, 230),
        (250, 215),
        (265, 175),
        (300, 160),
        (330, 170),
        (350, 160),
        (335, 185),
        (320, 190),
        (310, 225),
        (360, 215),
        (330, 260),
        (270, 285),
        (230, 330),
        (215, 300),
        (180, 315),
    ]
    cv2.fillPoly(img, [pts(bird)], 0, cv2.LINE_AA)
    cv2.circle(img, (round(305 * s), round(178 * s)), max(1, round(6 * s)), 255, -1, cv2.LINE_AA)
    ang = np.linspace(-np.pi / 2, 1.5 * np.pi, 11)[:-1]
    rad = np.where(np.arange(10) % 2 == 0, 28, 11)
    star = [(180 + r * np.cos(a), 140 + r * np.sin(a)) for a, r in zip(ang, rad, strict=True)]
    cv2.fillPoly(img, [pts(star)], 0, cv2.LINE_AA)
    cv2.putText(
        img,
        "URCTL",
        (round(130 * s), round(495 * s)),
        cv2.FONT_HERSHEY_DUPLEX,
        2.0 * s,
        0,
        max(1, round(5 * s)),
        cv2.LINE_AA,
    )
    return img


def line_art(size: int = 512) -> Image:
    """Line art: a house, a sun with rays, a spiral and a wavy ground line (thin strokes)."""
    cv2 = _cv2()
    img = np.full((size, size), 255, np.uint8)
    s = size / 512.0
    t = max(1, round(2 * s))

    def P(x: float, y: float) -> tuple[int, int]:
        return (round(x * s), round(y * s))

    cv2.rectangle(img, P(80, 250), P(260, 420), 0, t, cv2.LINE_AA)
    cv2.polylines(
        img, [np.array([P(60, 260), P(170, 160), P(280, 260)], np.int32)], False, 0, t, cv2.LINE_AA
    )
    cv2.rectangle(img, P(150, 330), P(195, 420), 0, t, cv2.LINE_AA)
    for x0 in (100, 210):
        cv2.rectangle(img, P(x0, 280), P(x0 + 35, 315), 0, t, cv2.LINE_AA)
        cv2.line(img, P(x0 + 17.5, 280), P(x0 + 17.5, 315), 0, t, cv2.LINE_AA)
    cv2.circle(img, P(400, 100), round(40 * s), 0, t, cv2.LINE_AA)
    for a in np.linspace(0, 2 * np.pi, 13)[:-1]:
        cv2.line(
            img,
            P(400 + 52 * np.cos(a), 100 + 52 * np.sin(a)),
            P(400 + 75 * np.cos(a), 100 + 75 * np.sin(a)),
            0,
            t,
            cv2.LINE_AA,
        )
    th = np.linspace(0, 6 * np.pi, 400)
    spiral = np.stack([380 + 3.2 * th * np.cos(th), 320 + 3.2 * th * np.sin(th)], 1) * s
    cv2.polylines(img, [spiral.round().astype(np.int32)], False, 0, t, cv2.LINE_AA)
    x = np.linspace(10, 500, 200)
    wave = np.stack([x, 460 + 12 * np.sin(x / 25.0)], 1) * s
    cv2.polylines(img, [wave.round().astype(np.int32)], False, 0, t, cv2.LINE_AA)
    return img


def _value_noise(size: int, rng: np.random.Generator, octaves: int = 5) -> NDArray[np.float64]:
    cv2 = _cv2()
    out = np.zeros((size, size))
    amp = 1.0
    for o in range(octaves):
        cells = 4 * 2**o
        grid = rng.random((cells + 1, cells + 1)).astype(np.float32)
        out += amp * cv2.resize(grid, (size, size), interpolation=cv2.INTER_CUBIC)
        amp *= 0.5
    out -= out.min()
    return out / max(out.max(), 1e-9)


def photo(size: int = 512, seed: int = 0) -> Image:
    """A synthetic "photograph": sky gradient, lit spheres, buildings with windows, a textured
    hill, foliage blobs, soft shadows, blur and sensor noise. Deterministic for a seed."""
    cv2 = _cv2()
    rng = np.random.default_rng(seed)
    yy, xx = np.mgrid[0:size, 0:size] / size
    img = 200 - 80 * yy + 25 * (_value_noise(size, rng, 3) - 0.5)  # sky with clouds
    # Buildings.
    for _ in range(6):
        x0 = rng.uniform(0.0, 0.85)
        w = rng.uniform(0.06, 0.15)
        top = rng.uniform(0.25, 0.55)
        shade = rng.uniform(60, 150)
        m = (xx >= x0) & (xx < x0 + w) & (yy >= top)
        img[m] = shade + 10 * (xx[m] - x0) / w
        for wy in np.arange(top + 0.03, 0.7, 0.05):
            for wx in np.arange(x0 + 0.015, x0 + w - 0.02, 0.03):
                win = (xx >= wx) & (xx < wx + 0.012) & (yy >= wy) & (yy < wy + 0.02)
                img[win] = shade + rng.choice([-40.0, 60.0])
    # Hill with texture.
    hill = yy > 0.68 + 0.06 * np.sin(6 * xx + 1.0)
    tex = _value_noise(size, rng, 6)
    img[hill] = 70 + 90 * tex[hill]
    # Lit spheres (Lambert shading from the upper left).
    light = np.array([-0.5, -0.6, 0.62])
    light /= np.linalg.norm(light)
    for _ in range(4):
        cx, cy, r = rng.uniform(0.15, 0.85), rng.uniform(0.55, 0.9), rng.uniform(0.05, 0.11)
        dx, dy = (xx - cx) / r, (yy - cy) / r
        inside = dx**2 + dy**2 < 1
        dz = np.sqrt(np.clip(1 - dx**2 - dy**2, 0, 1))
        lam = np.clip(dx * light[0] + dy * light[1] + dz * light[2], 0, 1)
        img[inside] = (30 + 200 * lam)[inside]
    # Foliage blobs.
    for _ in range(5):
        cx, cy, r = rng.uniform(0, 1), rng.uniform(0.5, 0.75), rng.uniform(0.04, 0.09)
        blob = ((xx - cx) ** 2 + (yy - cy) ** 2) < (r * (0.8 + 0.4 * tex)) ** 2
        img[blob] = 50 + 60 * tex[blob]
    img = cv2.GaussianBlur(img.astype(np.float32), (0, 0), 1.2)
    img = img + rng.normal(0, 6, img.shape)
    return np.clip(img, 0, 255).round().astype(np.uint8)


#: Asset file names and their generators (sizes in px).
ASSET_NAMES = {
    "smiley.png": lambda: smiley(256),
    "logo.png": lambda: logo(512),
    "line_art.png": lambda: line_art(512),
    "photo.png": lambda: photo(512),
}


def write_assets(directory: str | Path | None = None) -> list[Path]:
    """Write the demo PNGs (default: this package's ``assets/`` folder); return their paths."""
    cv2 = _cv2()
    out_dir = Path(directory) if directory is not None else Path(__file__).parent / "assets"
    out_dir.mkdir(parents=True, exist_ok=True)
    paths = []
    for name, make in ASSET_NAMES.items():
        path = out_dir / name
        cv2.imwrite(str(path), make())
        paths.append(path)
    return paths


if __name__ == "__main__":  # python -m urctl.tasks.draw.demo_images
    for p in write_assets():
        print(p)
