"""Viewing directions: the stored random views, named views and ``--view`` resolution."""

from __future__ import annotations

import math
import subprocess
import sys
import tomllib

import numpy as np
import pytest

from vrbench.sweep import load_sweep, sweep_from_dict
from vrbench.views import NAMED_VIEWS, random_views, resolve_view, views_toml


@pytest.fixture(scope="module")
def paper_sweep(request):
    from pathlib import Path

    return load_sweep(Path(__file__).resolve().parents[1] / "scenarios" / "paper2000"
                      / "sweep.toml")


def orientation_eigenvalues(v: np.ndarray) -> np.ndarray:
    """Eigenvalues of the mean outer product; all 1/3 for an isotropic set."""
    return np.linalg.eigvalsh(v.T @ v / len(v))


def test_generator_is_deterministic_and_seeded():
    a, b = random_views(24, 2000), random_views(24, 2000)
    assert a.shape == (24, 3)
    np.testing.assert_array_equal(a, b)
    assert not np.allclose(a, random_views(24, 2001))


def test_generator_is_uniform_on_the_sphere():
    v = random_views(4000, seed=7)
    np.testing.assert_allclose(np.linalg.norm(v, axis=1), 1.0, atol=1e-12)
    assert np.linalg.norm(v.mean(axis=0)) < 0.05
    np.testing.assert_allclose(orientation_eigenvalues(v), 1 / 3, atol=0.03)
    octant = (v[:, 0] > 0) * 4 + (v[:, 1] > 0) * 2 + (v[:, 2] > 0)
    counts = np.bincount(octant, minlength=8)
    assert counts.min() > 0.8 * 500 and counts.max() < 1.2 * 500
    # uniform on the sphere => z is uniform on [-1, 1] (Archimedes): compare quartiles
    np.testing.assert_allclose(np.quantile(v[:, 2], [0.25, 0.5, 0.75]), [-0.5, 0, 0.5],
                               atol=0.05)


def test_stored_views_are_the_generator_output(paper_sweep):
    stored = np.array([v.direction for v in paper_sweep.views[:24]])
    np.testing.assert_allclose(stored, random_views(24, 2000), atol=1e-14)


def test_stored_views_are_unit_and_spread(paper_sweep):
    stored = np.array([v.direction for v in paper_sweep.views[:24]])
    np.testing.assert_allclose(np.linalg.norm(stored, axis=1), 1.0, atol=1e-12)
    # A clustered set fails one of these: its mean vector is long (one cluster), or its
    # orientation tensor is far from isotropic (antipodal clusters, a great circle).
    assert np.linalg.norm(stored.mean(axis=0)) < 0.4
    eig = orientation_eigenvalues(stored)
    assert eig.min() > 0.15 and eig.max() < 0.55
    for axis in range(3):
        assert 6 <= int((stored[:, axis] > 0).sum()) <= 18
    # no two views nearly coincide
    cos = stored @ stored.T - 2 * np.eye(24)
    assert cos.max() < math.cos(math.radians(5))


def test_clustered_set_fails_the_spread_statistics():
    rng = np.random.default_rng(0)
    clustered = np.array([0.0, 0.0, 1.0]) + 0.2 * rng.normal(size=(24, 3))
    clustered /= np.linalg.norm(clustered, axis=1, keepdims=True)
    antipodal = clustered * np.where(np.arange(24) % 2, 1, -1)[:, None]
    assert np.linalg.norm(clustered.mean(axis=0)) > 0.4
    assert orientation_eigenvalues(antipodal).max() > 0.55


def test_named_views():
    for name, d in NAMED_VIEWS.items():
        assert math.isclose(np.linalg.norm(d), 1.0, abs_tol=1e-12), name
    assert NAMED_VIEWS["axis-y"] == (0.0, 1.0, 0.0)
    np.testing.assert_allclose(NAMED_VIEWS["diagonal"], np.ones(3) / math.sqrt(3))
    for name, angle in (("edge-45", 45.0), ("edge-44.5", 44.5), ("edge-45.5", 45.5)):
        x, y, z = NAMED_VIEWS[name]
        assert z == 0.0 and x > 0 and y > 0
        assert math.isclose(math.degrees(math.atan2(y, x)), angle, abs_tol=1e-9)
    # 44.5 is closer to +x, 45.5 closer to +y: either side of the principal-axis switch
    assert NAMED_VIEWS["edge-44.5"][0] > NAMED_VIEWS["edge-44.5"][1]
    assert NAMED_VIEWS["edge-45.5"][0] < NAMED_VIEWS["edge-45.5"][1]


def test_resolve_view_forms(paper_sweep):
    stored = random_views()
    name, d = resolve_view("3")
    assert name == "random-03" and np.allclose(d, stored[3])
    assert resolve_view("random-05")[1] == tuple(stored[5])
    assert resolve_view("edge-45") == ("edge-45", NAMED_VIEWS["edge-45"])
    name, d = resolve_view("0, 0, 2")
    assert d == (0.0, 0.0, 1.0)
    name, d = resolve_view(25, paper_sweep)
    assert name == paper_sweep.views[25].name
    custom = sweep_from_dict({"name": "c", "scenarios": ["a.toml"], "magnifications": [1],
                              "image_sizes": [8], "renderers": [{"name": "raycast"}],
                              "views": [{"name": "top", "direction": [0, 0, 1]},
                                        {"name": "side", "direction": [1, 0, 0]}]})
    assert resolve_view("side", custom) == ("side", (1.0, 0.0, 0.0))
    assert resolve_view("1", custom) == ("side", (1.0, 0.0, 0.0))


@pytest.mark.parametrize("text, match", [
    ("24", "out of range"),
    ("-1", "out of range"),
    ("edge45", "did you mean 'edge-45'"),
    ("0,0,0", "non-zero"),
])
def test_resolve_view_errors(text, match):
    with pytest.raises(ValueError, match=f"(?i){match}"):
        resolve_view(text)


def test_module_prints_the_stored_tables(paper_sweep):
    out = subprocess.run([sys.executable, "-m", "vrbench.views", "--count", "24", "--seed",
                          "2000", "--with-named"], capture_output=True, text=True, check=True)
    assert out.stdout == views_toml(24, 2000, with_named=True)
    views = tomllib.loads(out.stdout)["views"]
    assert [v["name"] for v in views] == [v.name for v in paper_sweep.views]
    np.testing.assert_allclose([v["direction"] for v in views],
                               [v.direction for v in paper_sweep.views], atol=0)
