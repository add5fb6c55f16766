"""Fixtures shared by several test files: repository paths, the stroke data, the standard
statics problem (wave and stem sketches, material, clipped bounds)."""

import json
from pathlib import Path

import numpy as np
import pytest

import rodopt
from rodopt.energy import equilibrium_rest_curvatures

ROOT = Path(__file__).resolve().parents[1]
MODELS = ROOT / "models"
QUICKDRAW = Path(__file__).resolve().parent / "data" / "quickdraw-strokes.json"


# ---------------------------------------------------------------------------
# paths and data


@pytest.fixture(scope="session")
def repo_root():
    """The repository (the folder holding ``src``, ``models``, ``docs``)."""
    return ROOT


@pytest.fixture(scope="session")
def models_dir():
    """The shipped scene files."""
    return MODELS


@pytest.fixture(params=sorted(MODELS.glob("*.toml")), ids=lambda p: p.stem)
def shipped_scene(request):
    """Each shipped scene file in turn (``models/*.toml``), with its stem as the test id."""
    return request.param


@pytest.fixture
def quickdraw_strokes():
    """The Quick, Draw! strokes of ``data/quickdraw-strokes.json``: name -> float ``(M, 2)``
    points in the drawing's pixels (y down, as drawn)."""
    data = json.loads(QUICKDRAW.read_text())["strokes"]
    return {k: np.c_[v["x"], v["y"]].astype(float) for k, v in data.items()}


# ---------------------------------------------------------------------------
# the standard statics problem


def _wave(n=24, theta0=0.3, nonuniform=False, origin=(0.2, -0.1)):
    lengths = np.full(n, 1.0 / n)
    if nonuniform:
        rng = np.random.default_rng(7)
        lengths = rng.uniform(0.5, 1.5, n)
        lengths /= lengths.sum()
    mid = np.cumsum(lengths) - 0.5 * lengths
    return rodopt.ArcSpline(lengths, 1.5 * np.sin(3 * mid) + 0.5, theta0=theta0, origin=origin)


@pytest.fixture(scope="session")
def wave():
    """Factory ``wave(n=24, theta0=0.3, nonuniform=False, origin=(0.2, -0.1))``: a sketch of
    unit length, curvature 1.5 sin(3 s) + 0.5 at the arc midpoints (``nonuniform``: random
    arc lengths, seed 7)."""
    return _wave


@pytest.fixture(scope="session")
def stem():
    """An upright stem of 20 arcs bending over, with straight arcs in it (k = 0 exactly)."""
    n = 20
    k = np.linspace(-2.0, 1.0, n)
    k[::5] = 0.0
    return rodopt.ArcSpline(np.full(n, 1.0 / n), k, theta0=np.pi / 2)


@pytest.fixture(scope="session")
def material():
    """EI = 0.5 N m^2, rhoS = 0.1 kg/m: q = 0.981 N/m (with the wave and stem, L = 1 m)."""
    return rodopt.Material(EI=0.5, rhoS=0.1)


def _clipped_bounds(spline, mat):
    k0 = equilibrium_rest_curvatures(spline, mat.EI, mat.q)
    k = spline.curvatures
    return {"rest": (k0.min() + 0.3, k0.max() - 0.3), "curvature": (k.min() + 0.2, k.max() - 0.3)}


@pytest.fixture(scope="session")
def clipped_bounds():
    """Factory ``clipped_bounds(spline, mat)``: bounds that the sketch violates, as a dict of
    (lower, upper) pairs: ``"rest"``, the closed-form rest curvatures' range clipped by 0.3 on
    both sides; ``"curvature"``, the sketch's curvature range clipped by 0.2 below and 0.3
    above."""
    return _clipped_bounds
