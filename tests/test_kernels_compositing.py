"""vrbench.kernels.compositing: over, both orders, against numpy."""

from __future__ import annotations

import numpy as np
import pytest

from vrbench.kernels import compositing


@pytest.mark.parametrize("precision", [np.float32, np.float64])
def test_front_to_back_and_back_to_front_agree_with_the_definition(precision):
    rng = np.random.default_rng(0)
    rgb = rng.random((40, 3))
    a = rng.random(40) * 0.3
    # the definition: C = sum_i c_i a_i prod_{j<i} (1 - a_j), A = 1 - prod (1 - a_i)
    trans = np.concatenate([[1.0], np.cumprod(1 - a)[:-1]])
    want = np.concatenate([(rgb * (a * trans)[:, None]).sum(0), [1 - np.prod(1 - a)]])
    acc = np.zeros(4, dtype=precision)
    for i in range(40):
        acc = np.array(compositing.over_front_to_back(*acc, *rgb[i].astype(precision),
                                                      precision(a[i])))
    back = np.zeros(4, dtype=precision)
    for i in reversed(range(40)):
        back = np.array(compositing.over_back_to_front(*back, *rgb[i].astype(precision),
                                                       precision(a[i])))
    tol = 1e-5 if precision is np.float32 else 1e-12
    np.testing.assert_allclose(acc, want, atol=tol)
    np.testing.assert_allclose(back, want, atol=tol)


def test_early_termination_threshold():
    assert compositing.terminated(0.98, 0.98)
    assert not compositing.terminated(0.97, 0.98)
    acc = compositing.over_front_to_back(0.0, 0.0, 0.0, 0.5, 1.0, 1.0, 1.0, 1.0)
    assert acc[3] == 1.0 and acc[0] == 0.5


@pytest.mark.parametrize("precision", [np.float32, np.float64])
def test_premultiplied_back_to_front_agrees_with_the_definition(precision):
    rng = np.random.default_rng(1)
    rgb = rng.random((40, 3))
    a = rng.random(40) * 0.3
    trans = np.concatenate([[1.0], np.cumprod(1 - a)[:-1]])
    want = np.concatenate([(rgb * (a * trans)[:, None]).sum(0), [1 - np.prod(1 - a)]])
    back = np.zeros(4, dtype=precision)
    for i in reversed(range(40)):
        weighted = (rgb[i] * a[i]).astype(precision)
        back = np.array(compositing.over_back_to_front_premultiplied(*back, *weighted,
                                                                     precision(a[i])))
    tol = 1e-5 if precision is np.float32 else 1e-12
    np.testing.assert_allclose(back, want, atol=tol)
