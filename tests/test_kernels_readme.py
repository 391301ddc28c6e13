"""The README's plugin example runs and composites what a numpy transcription composites."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np

README = Path(__file__).resolve().parents[1] / "README.md"


def test_readme_kernel_example_matches_numpy(tmp_path, monkeypatch):
    text = README.read_text()
    section = text[text.index("## Writing a renderer plugin"):]
    code = re.search(r"```python\n(.*?)```", section, re.S).group(1)
    (tmp_path / "readme_example.py").write_text(code)  # a real module: numba caches it
    monkeypatch.syspath_prepend(str(tmp_path))
    import importlib

    ns = vars(importlib.import_module("readme_example"))
    rng = np.random.default_rng(0)
    data = rng.random((6, 7, 8)).astype(np.float32)
    lut = rng.random((16, 4)).astype(np.float32)
    origins = np.array([[-1.0, 3.0, 2.5], [3.5, -2.0, 2.0], [20.0, 20.0, 20.0]])
    dirs = np.array([[1.0, 0.0, 0.0], [0.0, 1.0, 0.1], [1.0, 0.0, 0.0]])
    image = np.zeros((3, 4))
    ns["absorb_rays"](origins, dirs, data, 0.5, lut, 0.0, 15.0, 0.5, image)
    from scipy.ndimage import map_coordinates

    for r in range(3):
        want = np.zeros(4)
        t = np.arange(0.0, 30.0, 0.5)
        p = origins[r] + t[:, None] * dirs[r]
        inside = np.all((p >= -1e-12) & (p <= np.array([7, 6, 5]) + 1e-12), axis=1)
        for q in p[inside]:
            if want[3] >= 0.98:
                break
            v = map_coordinates(data.astype(np.float64), q[::-1, None], order=1)[0]
            c = [np.interp(v * 15.0, np.arange(16), lut[:, k]) for k in range(4)]
            a = 1 - (1 - c[3]) ** 0.5
            want[:3] += (1 - want[3]) * a * np.array(c[:3])
            want[3] += (1 - want[3]) * a
        np.testing.assert_allclose(image[r], want, atol=1e-6)
    assert image[0, 3] > 0 and image[2, 3] == 0
