"""A suite's rows summarised: per kind and per sensor, the median, 95th percentile and
worst of each headline metric, with the paper scene beside them.

"Worst" is the largest error or the smallest score, whichever way the metric points; the
95th percentile is taken on the bad side too (the 5th percentile of a score), so each cell
reads "typical / bad / worst".
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from .runs import PAPER_KIND


@dataclass(frozen=True)
class Metric:
    """A headline metric: its ``column`` in runs.csv, a ``label``, the display ``scale``
    (e.g. 100 for m -> cm, for fractions -> %), ``unit`` and whether ``higher`` is better."""

    column: str
    label: str
    scale: float = 1.0
    unit: str = ""
    higher: bool = False


METRICS: tuple[Metric, ...] = (
    Metric("slam.ate_rmse_m", "SLAM ATE", 100, "cm"),
    Metric("slam.odometry_ate_rmse_m", "odometry ATE", 100, "cm"),
    Metric("slam.loop_closures", "loop closures", higher=True),
    Metric("perception.fit.class_accuracy", "class accuracy", 100, "%", higher=True),
    Metric("perception.fit.precision", "detection precision", 100, "%", higher=True),
    Metric("perception.fit.recall", "detection recall", 100, "%", higher=True),
    Metric("perception.fit.circle_radius_error", "circle radius error", 100, "cm"),
    Metric("perception.fit.box_side_error", "box side error", 100, "cm"),
    Metric("perception.fit.box_side_two_faces_error", "box side error (two faces)", 100, "cm"),
    Metric("perception.fit.moving_accuracy", "moving/static", 100, "%", higher=True),
    Metric("perception.fit.mota", "MOTA", higher=True),
    Metric("perception.fit.motp", "MOTP", 100, "cm"),
    Metric("perception.fit.id_switches", "ID switches"),
    Metric("timings_s.total", "pipeline time", 1, "s"),
    Metric("cpu_s", "run CPU time", 1, "s"),
)


def _values(rows: Sequence[dict[str, Any]], column: str) -> np.ndarray:
    vals = []
    for r in rows:
        v = r.get(column)
        if isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v):
            vals.append(float(v))
    return np.array(vals)


def stats(rows: Sequence[dict[str, Any]], metric: Metric) -> dict[str, float | int | None]:
    """``{"median", "p95", "worst", "n"}`` of a metric over the rows that have it (in the
    metric's own unit; ``None`` without values). ``p95`` is on the bad side."""
    v = _values(rows, metric.column)
    if len(v) == 0:
        return {"median": None, "p95": None, "worst": None, "n": 0}
    bad_q = 5 if metric.higher else 95
    return {
        "median": float(np.median(v)),
        "p95": float(np.percentile(v, bad_q)),
        "worst": float(v.min() if metric.higher else v.max()),
        "n": len(v),
    }


def summarize(rows: Sequence[dict[str, Any]]) -> dict[str, Any]:
    """The summary as plain data (the content of summary.json)."""
    ok = [r for r in rows if r.get("status") == "ok"]
    generated = [r for r in ok if r["kind"] != PAPER_KIND]
    paper = [r for r in ok if r["kind"] == PAPER_KIND]
    kinds = sorted({r["kind"] for r in rows if r["kind"] != PAPER_KIND}, key=_order)
    sensors = sorted({r["sensor"] for r in rows if r["kind"] != PAPER_KIND})

    def block(subset: list[dict[str, Any]], everything: list[dict[str, Any]]) -> dict[str, Any]:
        return {
            "runs": len(everything),
            "failed": sum(1 for r in everything if r.get("status") != "ok"),
            "metrics": {m.column: stats(subset, m) for m in METRICS},
        }

    def gen(key: str, value: str) -> tuple[list[dict[str, Any]], list[dict[str, Any]]]:
        return [r for r in generated if r[key] == value], [r for r in rows if r["kind"] != PAPER_KIND and r[key] == value]

    return {
        "metrics": [{"column": m.column, "label": m.label, "unit": m.unit, "scale": m.scale, "higher_is_better": m.higher}
                    for m in METRICS],
        "all": block(generated, [r for r in rows if r["kind"] != PAPER_KIND]),
        "by_kind": {k: block(*gen("kind", k)) for k in kinds},
        "by_sensor": {s: block(*gen("sensor", s)) for s in sensors},
        "paper": {m.column: (stats(paper, m)["median"] if paper else None) for m in METRICS},
        "failures": [{"run_id": r["run_id"], "error": r.get("error", "")} for r in rows if r.get("status") != "ok"],
    }


_KIND_ORDER = ("room", "office", "hall", "warehouse", "clutter")


def _order(kind: str) -> tuple[int, str]:
    return (_KIND_ORDER.index(kind) if kind in _KIND_ORDER else len(_KIND_ORDER), kind)


def _fmt(value: float | None, metric: Metric) -> str:
    if value is None:
        return "-"
    v = value * metric.scale
    if metric.column.endswith(("loop_closures", "id_switches")):
        return f"{v:.0f}" if v == round(v) else f"{v:.1f}"
    if metric.column == "perception.fit.mota":
        return f"{v:.3f}"
    return f"{v:.1f}" if abs(v) < 100 or metric.unit != "%" else f"{v:.0f}"


def markdown(summary: dict[str, Any], title: str = "Benchmark suite") -> str:
    """summary.md: one table per group (kinds, sensors), a row per group and the paper scene,
    each cell ``median / p95 / worst``."""
    metrics = [Metric(m["column"], m["label"], m["scale"], m["unit"], m["higher_is_better"]) for m in summary["metrics"]]
    lines = [f"# {title}", ""]
    lines.append(
        "Each cell: median / 95th percentile / worst over the runs of the row (for scores the "
        "5th percentile and the minimum: the bad side). `paper scene` is the built-in paper "
        "mission (one run). `runs` counts every run, `failed` those that raised (see runs.csv)."
    )
    header = "| | runs | failed | " + " | ".join(f"{m.label}{f' ({m.unit})' if m.unit else ''}" for m in metrics) + " |"
    rule = "|---" * (3 + len(metrics)) + "|"

    def cells(block: dict[str, Any]) -> str:
        out = []
        for m in metrics:
            s = block["metrics"][m.column]
            out.append("-" if s["median"] is None else " / ".join(_fmt(s[k], m) for k in ("median", "p95", "worst")))
        return " | ".join(out)

    paper_row = "| paper scene | 1 | - | " + " | ".join(_fmt(summary["paper"][m.column], m) for m in metrics) + " |"
    for group, title_ in (("by_kind", "By kind"), ("by_sensor", "By sensor")):
        lines += ["", f"## {title_}", "", header, rule]
        for name, block in summary[group].items():
            lines.append(f"| {name} | {block['runs']} | {block['failed']} | {cells(block)} |")
        a = summary["all"]
        lines.append(f"| **all** | {a['runs']} | {a['failed']} | {cells(a)} |")
        if any(v is not None for v in summary["paper"].values()):
            lines.append(paper_row)
    if summary["failures"]:
        lines += ["", "## Failed runs", ""]
        lines += [f"- `{f['run_id']}`: {f['error']}" for f in summary["failures"]]
    return "\n".join(lines) + "\n"


__all__ = ["METRICS", "Metric", "markdown", "stats", "summarize"]
