"""Where a report's files go: every table as CSV and Markdown, every chart as PNG and SVG."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import pandas as pd

from vrbench.report import to_markdown

TABLES_DIR = "tables"
FIGURES_DIR = "figures"
IMAGES_DIR = "images"


def pyplot():
    """matplotlib's pyplot on the non-interactive Agg backend."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


@dataclass
class Outputs:
    """The report folder (``RUN/report``) and the files written into it so far.

    Paths handed back are relative to the report folder, ready for the page's links.
    """

    root: Path
    written: list[Path] = field(default_factory=list)

    def __post_init__(self):
        self.root = Path(self.root)
        for sub in (TABLES_DIR, FIGURES_DIR, IMAGES_DIR):
            (self.root / sub).mkdir(parents=True, exist_ok=True)

    def table(self, df: pd.DataFrame, stem: str, title: str) -> dict[str, str]:
        """Write ``df`` as ``tables/STEM.csv`` and ``tables/STEM.md``; their relative paths.

        The Markdown copy leaves out the ``params`` column (full parameter JSON, unreadable in
        a table; the renderer label names the parameters that vary); the CSV keeps it.
        """
        csv = self.root / TABLES_DIR / f"{stem}.csv"
        md = self.root / TABLES_DIR / f"{stem}.md"
        df.to_csv(csv, index=False)
        shown = df.drop(columns=[c for c in ("params",) if c in df.columns])
        note = ("\nFull renderer parameters: the `params` column of the CSV.\n"
                if len(shown.columns) < len(df.columns) else "")
        md.write_text(f"## {title}\n\n" + to_markdown(shown) + note)
        self.written += [csv, md]
        return {"csv": f"{TABLES_DIR}/{stem}.csv", "md": f"{TABLES_DIR}/{stem}.md"}

    def figure(self, fig, stem: str) -> dict[str, str]:
        """Save a matplotlib figure as ``figures/STEM.png`` and ``.svg`` and close it."""
        plt = pyplot()
        png = self.root / FIGURES_DIR / f"{stem}.png"
        svg = self.root / FIGURES_DIR / f"{stem}.svg"
        fig.savefig(png, dpi=110, bbox_inches="tight")
        fig.savefig(svg, bbox_inches="tight")
        plt.close(fig)
        self.written += [png, svg]
        return {"png": f"{FIGURES_DIR}/{stem}.png", "svg": f"{FIGURES_DIR}/{stem}.svg"}

    def image_path(self, name: str) -> Path:
        """Absolute path of ``images/NAME`` (for pictures that are not charts)."""
        return self.root / IMAGES_DIR / name
