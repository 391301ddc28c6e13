"""The image figure of reports/stability/raycast_magnification (after covered_rmse.py)."""

import matplotlib
import numpy as np

matplotlib.use("Agg")
import matplotlib.pyplot as plt

from vrbench.metrics import linear_to_srgb

D = "/tmp/stab16c_png/"
fig, ax = plt.subplots(3, 5, figsize=(13, 8))
for j, m in enumerate([1, 4, 16]):
    ref = np.load(D + f"ref_m{m}.npy")
    ims = [("reference", ref)] + [
        (f"step {s}", np.load(D + f"raycast_step={s}_m{m}.npy")) for s in ("1.0", "0.25")
    ]
    for i, (n, a) in enumerate(ims):
        ax[j, i].imshow(linear_to_srgb(a))
        ax[j, i].set_title(f"{n}, m={m}", fontsize=8)
    for i, s in enumerate(("1.0", "0.25")):
        d = np.abs(np.load(D + f"raycast_step={s}_m{m}.npy") - ref).mean(axis=2)
        ax[j, 3 + i].imshow(d, cmap="magma", vmin=0, vmax=0.03)
        ax[j, 3 + i].set_title(f"|step {s} - ref| (0..0.03), m={m}", fontsize=8)
for a in ax.ravel():
    a.axis("off")
fig.suptitle("neghip, raycast vs reference, view random-00, 64^2 (sRGB)")
fig.tight_layout()
fig.savefig("reports/stability/raycast_magnification/raycast_magnification_images.png", dpi=100)
