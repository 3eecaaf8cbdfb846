"""Tone by hatching (``--tone hatch``): darker greys get more ink, cross-hatching in the darks,
strokes on the picture, bad options refused.

Ink is measured against the input image, not the hatcher's own level map: each stroke is
sampled every 0.1 mm, each sample looked up in the original grey image, and the pen-down
length landing in each band of input greys is divided by the paper area of that band.
"""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("cv2")

from urctl.errors import DrawingInputError
from urctl.tasks.draw import demo_images
from urctl.tasks.draw.hatch import hatch_image, hatch_spacing_mm, tone_levels
from urctl.tasks.draw.image import fit_to_paper
from urctl.tasks.draw.plan import TraceOptions, plan_drawing

#: Sample step along the strokes (mm): a tenth of the finest hatch spacing.
STEP_MM = 0.08


def gradient(width: int = 512, height: int = 256) -> np.ndarray:
    return np.tile(np.linspace(0, 255, width).astype(np.uint8), (height, 1))


def ink_per_band(strokes, gray, fit, edges) -> np.ndarray:
    """Pen-down mm per mm^2 of paper in each band ``edges[i] <= grey < edges[i+1]``."""
    ink = np.zeros(len(edges) - 1)
    for s in strokes:
        seg = np.diff(s, axis=0)
        for p, d in zip(s[:-1], seg, strict=True):
            n = max(1, int(np.ceil(np.linalg.norm(d) / STEP_MM)))
            pts = p + (np.arange(n)[:, None] + 0.5) / n * d
            px = np.floor(fit.to_pixels(pts) + 0.5).astype(int)
            h, w = gray.shape
            ok = (px[:, 0] >= 0) & (px[:, 0] < w) & (px[:, 1] >= 0) & (px[:, 1] < h)
            g = gray[px[ok, 1], px[ok, 0]]
            band = np.clip(np.searchsorted(edges, g, side="right") - 1, 0, len(ink) - 1)
            np.add.at(ink, band, np.linalg.norm(d) / n)
    counts = np.histogram(gray, bins=edges)[0]
    area = counts * fit.scale_mm_per_px**2
    return ink / np.maximum(area, 1e-12)


@pytest.mark.parametrize("levels", [3, 5, 7, 9])
def test_ink_rises_with_darkness_on_a_gradient(levels):
    g = gradient()
    fit = fit_to_paper((g.shape[1], g.shape[0]), "a4-landscape", 10)
    strokes, _ = hatch_image(g, fit, levels=levels)
    # bands strictly inside each level (half a step away from its boundaries: the smoothing
    # blends neighbours there)
    step = 255.0 * (1 - 1 / levels) / (levels - 1)
    centres = [255.0 * (1 - 1 / levels) - (k - 0.5) * step for k in range(1, levels)]
    edges = sorted({0.0, *[c + d for c in centres for d in (-0.25 * step, 0.25 * step)], 256.0})
    density = ink_per_band(strokes, g, fit, np.array(edges))
    inner = density[1::2]  # the bands around each level's centre, darkest first
    assert np.all(np.diff(inner) < 0), inner  # lighter -> strictly less ink
    white = ink_per_band(strokes, g, fit, np.array([0, 255.0 * (1 - 1 / levels) + 10, 256]))[1]
    assert white < 0.02 * inner[-1]  # the lightest level stays paper (stray ends only)


@pytest.mark.parametrize(
    "name,image",
    [
        ("camera", None),
        ("logo", demo_images.logo(512)),
        ("photo", demo_images.photo(512)),
    ],
)
def test_ink_never_falls_as_the_grey_darkens_on_pictures(name, image):
    if image is None:
        data = pytest.importorskip("skimage.data")
        image = data.camera()
    fit = fit_to_paper((image.shape[1], image.shape[0]), "a4", 10)
    strokes, _ = hatch_image(image, fit)
    edges = np.array([0, 51, 102, 153, 204, 256], dtype=float)  # five equal grey bands
    density = ink_per_band(strokes, image, fit, edges)
    present = np.histogram(image, bins=edges)[0] > 0.01 * image.size  # bands the image uses
    d = density[present]
    # smoothing and region edges blur the bands into each other, so adjacent bands are
    # compared with a 10 % allowance; the darkest band must carry clearly more than the lightest
    assert np.all(d[1:] <= d[:-1] * 1.10), (name, density)
    assert d[0] > 2 * d[-1], (name, density)


def test_darks_are_cross_hatched_and_lights_are_not():
    g = np.full((200, 400), 180, np.uint8)
    g[:, :200] = 10  # left half black, right half light grey
    fit = fit_to_paper((400, 200), "a4-landscape", 10)
    strokes, _ = hatch_image(g, fit, levels=5)
    mid_x = fit.to_paper(np.array([[200.0, 100.0]]))[0, 0]

    def angles(side: str) -> set[int]:
        out = set()
        for s in strokes:
            c = s.mean(axis=0)
            if (c[0] < mid_x - 5) == (side == "dark") and abs(c[0] - mid_x) > 5:
                d = s[-1] - s[0]
                out.add(round(float(np.degrees(np.arctan2(d[1], d[0])) % 180)))
        return out

    assert angles("dark") == {45, 135}  # two crossing directions
    assert angles("light") == {45}  # one


def test_levels_quantise_black_to_the_darkest_and_white_to_paper():
    g = np.array([[0, 255, 128]], np.uint8)
    lv = tone_levels(g, 5)
    assert lv[0, 0] == 4 and lv[0, 1] == 0 and 0 < lv[0, 2] < 4
    assert tone_levels(g, 5, white=100)[0, 2] == 0  # above the white threshold: paper


def test_strokes_stay_on_the_picture_and_inside_the_margins():
    g = demo_images.photo(256)
    plan = plan_drawing(g, paper="a5", margin_mm=15, trace=TraceOptions(tone="hatch"))
    pts = np.concatenate(plan.strokes)
    assert pts.min() >= 15 - 1e-6
    assert np.all(pts.max(axis=0) <= np.array(plan.paper_mm) - 15 + 1e-6)
    assert plan.tone == "hatch" and plan.summary()["tone"] == "hatch"
    assert plan.stroke_count > 50


def test_detail_sets_the_spacing():
    assert hatch_spacing_mm(0.0) == pytest.approx(3.0)
    assert hatch_spacing_mm(1.0) == pytest.approx(0.8)
    g = gradient(256, 128)
    coarse = plan_drawing(g, paper="a5", trace=TraceOptions(tone="hatch", detail=0.0))
    fine = plan_drawing(g, paper="a5", trace=TraceOptions(tone="hatch", detail=1.0))
    assert fine.pen_down_length_mm > 3 * coarse.pen_down_length_mm  # 3.75x the lines


@pytest.mark.parametrize(
    "kwargs,words",
    [
        ({"levels": 1}, "--levels must be an integer in 2-9"),
        ({"levels": 10}, "--levels must be an integer in 2-9"),
        ({"detail": 1.5}, "--detail must be in [0, 1]"),
        ({"threshold": 0.0}, "--threshold must be a grey level in (0, 255]"),
        ({"tone": "stipple"}, "unknown tone 'stipple'; use none, hatch"),
    ],
)
def test_bad_options_are_refused_with_one_line(kwargs, words):
    with pytest.raises(DrawingInputError) as e:
        plan_drawing(
            gradient(64, 32), paper="a5", trace=TraceOptions(**{"tone": "hatch", **kwargs})
        )
    assert words in str(e.value) and "\n" not in str(e.value)


def test_compare_panels_show_the_image_and_the_plan():
    g = gradient(128, 64)
    plan = plan_drawing(g, paper="a5", trace=TraceOptions(tone="hatch"))
    (l1, img), (l2, planned) = plan.compare_panels(2.0)
    assert (l1, l2) == ("image", "plan")
    assert img.shape == planned.shape
    # the image panel is the grey ramp: dark on the left of the picture, light on the right
    row = img[img.shape[0] // 2]
    inside = np.nonzero(row < 250)[0]
    assert row[inside[0] + 2] < 40 and row[inside[-1] - 2] > 200


@pytest.mark.sim
@pytest.mark.slow
def test_a_hatched_gradient_drawn_on_the_simulator_follows_the_plan(tmp_path, capsys):
    """The pen's contact trace in MuJoCo (its tip on the sheet) within 0.5 mm of the hatch
    lines (the issue's bound), no collision."""
    pytest.importorskip("mujoco")
    import json

    import imageio.v2 as imageio

    from urctl.cli.main import main

    img = tmp_path / "grad.png"
    imageio.imwrite(img, gradient(64, 32))
    out = tmp_path / "run"
    argv = ["draw", str(img), "--tone", "hatch", "--levels", "3", "--detail", "0"]
    code = main([*argv, "--paper", "80x80", "--backend", "sim", "--out", str(out), "--json"])
    assert code == 0, capsys.readouterr().err
    rep = json.loads((out / "report.json").read_text())
    assert rep["success"] and rep["strokes_done"] == rep["strokes"] > 20
    assert rep["plan"]["tone"] == "hatch"
    assert rep["max_path_deviation_m"] <= 0.5e-3
    assert rep["collisions"] == 0
    # compare.png: the image, the plan and the drawn result side by side (grey gaps between
    # them); the drawn panel carries about the plan's ink (the pen's width differs a little)
    import imageio.v3 as iio

    cmp = np.asarray(iio.imread(out / "compare.png"))
    cmp = cmp if cmp.ndim == 2 else cmp[..., :3].mean(axis=2)
    body = cmp[cmp.shape[0] // 10 :]
    gap = np.all(body == 128, axis=0)
    edges = np.flatnonzero(np.diff(np.r_[0, gap.astype(int), 0]))
    starts, ends = edges[0::2], edges[1::2]
    cuts = [0, *[int(v) for pair in zip(starts, ends, strict=True) for v in pair], body.shape[1]]
    panels = [body[:, cuts[i] : cuts[i + 1]] for i in range(0, len(cuts), 2)]
    assert len(panels) == 3, cuts
    ink = [float((pnl < 100).mean()) for pnl in panels]
    assert ink[2] > 0.005 and 0.5 < ink[2] / ink[1] < 2.0, ink
