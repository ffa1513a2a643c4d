"""The path figures are written, atomically, as PNGs of the expected size."""

from __future__ import annotations

import numpy as np
import pytest
from _paths import paper_path
from matplotlib.figure import Figure
from PIL import Image

from pathfollow.geometry.bspline import BSplinePath
from pathfollow.geometry.frames import make_framed_path, sample_frames
from pathfollow.viz import path_figures as pf
from pathfollow.viz.style import DPI


def _check_png(path, min_kb=20):
    assert path.is_file()
    with Image.open(path) as im:
        assert im.format == "PNG"
        w, h = im.size
        # not blank: a drawn figure has many distinct colours
        colours = len(im.convert("RGB").getcolors(maxcolors=1 << 20) or [])
    assert w > 5 * DPI and h > 3 * DPI
    assert colours > 50
    assert path.stat().st_size > min_kb * 1024
    assert not [p for p in path.parent.iterdir() if p.name.startswith(".")]  # no temp files


def test_paper_path_figures(tmp_path):
    path = paper_path(3)
    u = np.linspace(0, 20, 401)
    fr = sample_frames(make_framed_path(path, "frenet"), u)
    _check_png(pf.path_figure(path, tmp_path / "path.png"))
    _check_png(pf.frames_figure(path, u, fr["S"], tmp_path / "frames.png"))
    _check_png(pf.curvature_torsion_figure(path, tmp_path / "ct.png"))


def test_planar_path_figures(tmp_path):
    path = BSplinePath.from_control_points(pf.ORDERS_POLYGON, 3, (0.0, 1.0))
    u = np.linspace(0, 1, 401)
    fr = sample_frames(make_framed_path(path, "planar"), u)
    _check_png(pf.path_figure(path, tmp_path / "path.png"))
    _check_png(pf.frames_figure(path, u, fr["S"], tmp_path / "frames.png", kind="planar"))
    _check_png(pf.curvature_torsion_figure(path, tmp_path / "ct.png"))


def test_orders_figure(tmp_path):
    out = pf.orders_figure(tmp_path / "sub" / "orders.png")
    _check_png(out)
    with Image.open(out) as im:
        assert im.size[0] > 1.8 * im.size[1]  # two panels side by side


def test_failed_save_leaves_nothing_behind(tmp_path, monkeypatch):
    target = tmp_path / "path.png"
    target.write_bytes(b"old")

    def boom(self, *args, **kwargs):
        raise RuntimeError("disk full")

    monkeypatch.setattr(Figure, "savefig", boom)
    with pytest.raises(RuntimeError, match="disk full"):
        pf.path_figure(paper_path(4), target)
    assert target.read_bytes() == b"old"  # the previous file is untouched
    assert sorted(p.name for p in tmp_path.iterdir()) == ["path.png"]
