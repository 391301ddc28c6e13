"""vrbench.kernels.shading against a numpy transcription of the paper's eq. 9."""

from __future__ import annotations

import numpy as np
import pytest

from vrbench.kernels import shading


def _eq9(s, g, v, ka, ia, kd, ks, ns, ldirs, lcols, g2_min):
    if g @ g <= g2_min:
        return s * ka * ia
    n = g / np.linalg.norm(g)
    if n @ v < 0:
        n = -n
    lights = list(zip(ldirs, lcols, strict=True))
    diffuse = ka * ia + sum(kd * max(n @ ldir, 0.0) * c for ldir, c in lights)
    spec = 0.0
    for ldir, c in lights:
        h = (ldir + v) / np.linalg.norm(ldir + v)
        spec = spec + ks * max(n @ h, 0.0) ** ns * c
    return s * diffuse + spec


@pytest.mark.parametrize("precision", [np.float32, np.float64])
@pytest.mark.parametrize("nlights", [0, 1, 3])
@pytest.mark.parametrize("ns", [10.0, 7.5])
def test_phong_is_eq9_for_any_number_of_lights(precision, nlights, ns):
    rng = np.random.default_rng(nlights)
    ldirs = rng.normal(size=(nlights, 3))
    ldirs /= np.linalg.norm(ldirs, axis=1, keepdims=True) if nlights else 1
    lcols = rng.random((nlights, 3))
    ka, ia, kd, ks = 0.2, 0.9, 0.6, 0.4
    for _ in range(50):
        d = rng.normal(size=3)
        d /= np.linalg.norm(d)
        g = rng.normal(size=3) * rng.uniform(0.01, 5)
        s = rng.random(3)
        hv = np.empty((nlights, 3), dtype=precision)
        shading.half_vectors(ldirs, d[0], d[1], d[2], hv)
        got = shading.phong(*s.astype(precision), *g.astype(precision), precision(1e-12),
                            *(-d).astype(precision), precision(ka * ia), precision(kd),
                            precision(ks), precision(ns), shading.integer_exponent(ns),
                            ldirs.astype(precision), hv, lcols.astype(precision))
        want = _eq9(s, g, -d, ka, ia, kd, ks, ns, ldirs, lcols, 1e-12)
        np.testing.assert_allclose(got, want, atol=1e-5 if precision is np.float32 else 1e-12)


def test_zero_gradient_is_ambient_only():
    hv = np.zeros((1, 3))
    got = shading.phong(0.5, 0.4, 0.3, 0.0, 0.0, 1e-9, 1e-12, 0.0, 0.0, 1.0, 0.2, 0.6, 0.4,
                        10.0, 10, np.array([[0.0, 0.0, 1.0]]), hv, np.ones((1, 3)))
    np.testing.assert_allclose(got, [0.1, 0.08, 0.06])


def test_power_by_squaring_is_pow():
    for e in [1, 2, 7, 64, 100]:
        assert shading.power(0.93, float(e), e) == pytest.approx(0.93 ** e, rel=1e-13)
    assert shading.power(0.93, 7.5, 0) == pytest.approx(0.93 ** 7.5)
    assert shading.integer_exponent(7.5) == 0 and shading.integer_exponent(12.0) == 12
