"""The image figure of reports/stability/precision_slices.

Reads runs/stab/precision_slices (a run with its images); run from the repository root.
"""

import json

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt

from vrbench import stability as st
from vrbench.metrics import composite_over, linear_to_srgb
from vrbench.results import read_manifest, read_results

run = "runs/stab/precision_slices"
df = read_results(run)
im = st._Images(run, read_manifest(run))
df = df[(df.view == "random-00")]
sel = []
for scen in ["stability/neghip_translucent", "paper2000/neghip"]:
    s = df[df.scenario == scen]
    tex = s[s.renderer == "texslice"]
    pick = [
        (
            f"texslice s=0.25 {b} bits" if b != "float" else "texslice s=0.25 float",
            tex[
                tex.params.map(
                    lambda p, b=b: (
                        json.loads(p)["slice_spacing"] == 0.25
                        and str(json.loads(p)["framebuffer_bits"]) == b
                    )
                )
            ].iloc[0],
        )
        for b in ("8", "10", "float")
    ]
    sel.append((scen, pick))
fig, ax = plt.subplots(2, 5, figsize=(14, 6.8))
for j, (scen, pick) in enumerate(sel):
    r0 = pick[0][1]
    bg = im.background(r0)
    ref = composite_over(im.reference(r0), bg)
    ax[j, 0].imshow(linear_to_srgb(ref))
    ax[j, 0].set_title(f"reference\n{scen}", fontsize=8)
    imgs = []
    for i, (n, r) in enumerate(pick):
        a = composite_over(im.test(r), bg)
        imgs.append(a)
        ax[j, 1 + i].imshow(linear_to_srgb(a))
        ax[j, 1 + i].set_title(f"{n}\nRMSE {r['rmse']:.4f}", fontsize=8)
    ax[j, 4].imshow((ref - imgs[0]).mean(axis=2), cmap="magma", vmin=0, vmax=0.03)
    ax[j, 4].set_title("reference - 8 bits, mean RGB (0..0.03)", fontsize=8)
for a in ax.ravel():
    a.axis("off")
fig.tight_layout()
fig.savefig("reports/stability/precision_slices/precision_slices_images.png", dpi=100)
