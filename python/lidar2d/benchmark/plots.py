"""Box plots of a suite: SLAM ATE, detection precision/recall and MOTA by kind and by
sensor, the paper scene's value drawn as a dashed line."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

from .._atomic import atomic_write
from .runs import PAPER_KIND
from .summary import _order

#: file -> [(column, label, scale)]: one row of panels (by kind, by sensor) per column.
PLOTS: dict[str, list[tuple[str, str, float]]] = {
    "slam_ate.png": [("slam.ate_rmse_m", "SLAM ATE (cm)", 100.0)],
    "precision_recall.png": [
        ("perception.fit.precision", "detection precision (%)", 100.0),
        ("perception.fit.recall", "detection recall (%)", 100.0),
    ],
    "mota.png": [("perception.fit.mota", "MOTA", 1.0)],
}


def _series(rows: Sequence[dict[str, Any]], key: str, column: str, scale: float) -> tuple[list[str], list[list[float]]]:
    groups = sorted({r[key] for r in rows}, key=_order if key == "kind" else str)
    data = []
    for g in groups:
        vals = [r.get(column) for r in rows if r[key] == g]
        data.append([float(v) * scale for v in vals if isinstance(v, (int, float)) and v == v])
    return groups, data


def write_plots(rows: Sequence[dict[str, Any]], out: Path) -> list[Path]:
    """Write the PNGs of :data:`PLOTS` into ``out`` (each atomically); returns their paths."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    ok = [r for r in rows if r.get("status") == "ok"]
    generated = [r for r in ok if r["kind"] != PAPER_KIND]
    paper = next((r for r in ok if r["kind"] == PAPER_KIND), None)
    written = []
    for name, panels in PLOTS.items():
        fig, axes = plt.subplots(len(panels), 2, figsize=(11, 3.6 * len(panels)), dpi=100, squeeze=False)
        for row_axes, (column, label, scale) in zip(axes, panels):
            for ax, key in zip(row_axes, ("kind", "sensor")):
                groups, data = _series(generated, key, column, scale)
                if any(data):
                    ax.boxplot(data, showfliers=True)
                    ax.set_xticks(range(1, len(groups) + 1), groups)
                if paper is not None and isinstance(paper.get(column), (int, float)):
                    ax.axhline(float(paper[column]) * scale, color="tab:red", ls="--", lw=1, label="paper scene")
                    ax.legend(loc="best", fontsize=8)
                ax.set_title(f"{label} by {key}")
                ax.set_ylabel(label)
                ax.grid(axis="y", alpha=0.3)
        fig.tight_layout()

        def save(tmp: Path, figure: Any = fig) -> None:
            figure.savefig(tmp, format="png")

        try:
            written.append(atomic_write(out / name, save))
        finally:
            plt.close(fig)
    return written


__all__ = ["PLOTS", "write_plots"]
