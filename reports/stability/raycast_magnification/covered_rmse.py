"""RMSE over the pixels the object covers (alpha > 0.01 in the reference or the test
image) for a run with images, beside the all-pixel RMSE; and the case images of view
random-00 (as .npy in /tmp/stab16c_png, for images.py). Run from the repository root:

    python reports/stability/raycast_magnification/covered_rmse.py   # reads runs/stab/raycast_mag
"""

import json
import os
from pathlib import Path

import numpy as np
import pandas as pd

from vrbench import stability as st
from vrbench.metrics import composite_over
from vrbench.results import read_manifest, read_results

os.makedirs("/tmp/stab16c_png", exist_ok=True)
run = Path("runs/stab/raycast_mag")
df = read_results(run)
man = read_manifest(run)
im = st._Images(run, man)
rows = []
for _, r in df.iterrows():
    t = im.test(r)
    ref = im.reference(r)
    bg = im.background(r)
    a = composite_over(t, bg)
    b = composite_over(ref, bg)
    d2 = ((a - b) ** 2).mean(axis=2)
    cov = (ref[..., 3] > 0.01) | (t[..., 3] > 0.01)
    p = json.loads(r["params"])
    lab = r["renderer"] + ("" if r["renderer"] == "reference" else f" step={p['step']}")
    rows.append(
        dict(
            label=lab,
            view=r["view"],
            m=r["magnification"],
            rmse=r["rmse"],
            coverage=cov.mean(),
            rmse_fg=np.sqrt(d2[cov].mean()) if cov.any() else np.nan,
            ref_mean=b.mean(),
            rel=r["rmse"] / max(b[cov].mean(), 1e-9),
        )
    )
    if r["view"] == "random-00":
        np.save(f"/tmp/stab16c_png/{lab.replace(' ', '_')}_m{r['magnification']:g}.npy", a)
        np.save(f"/tmp/stab16c_png/ref_m{r['magnification']:g}.npy", b)
t = pd.DataFrame(rows)
pd.set_option("display.width", 200)
for v in ["rmse", "coverage", "rmse_fg"]:
    print(v)
    print(t.pivot_table(index="label", columns="m", values=v, aggfunc="mean").round(4))
t.to_csv("reports/stability/raycast_magnification/covered_pixel_rmse.csv", index=False)
