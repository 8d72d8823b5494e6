"""Plain-text tables of metrics, for the terminal and the report: one row per run, one column per metric."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

#: Metrics shown in terminal tables (every metric is in the JSON).
TABLE_KEYS = (
    "paper_l1", "paper_area", "paper_overlap", "strict_accuracy", "mae_deg", "rmse_deg",
    "lag_xcorr_frames", "xcorr_peak", "lag_ramp_frames", "jitter_deg", "jitter_residual_deg", "overshoot_mean_deg",
    "excursion_max_deg", "n_nan",
)  # fmt: skip


def _fmt(v: Any) -> str:
    if isinstance(v, float):
        return "nan" if v != v else f"{v:.3f}"
    return str(v)


def format_table(rows: Mapping[str, Mapping[str, float]], keys: Sequence[str] = TABLE_KEYS) -> str:
    """A plain-text table: one row per entry of ``rows``, one column per key."""
    keys = [k for k in keys if any(k in r for r in rows.values())]
    head = ["", *keys]
    body = [[name, *(_fmt(r.get(k, float("nan"))) for k in keys)] for name, r in rows.items()]
    widths = [max(len(str(x[i])) for x in [head, *body]) for i in range(len(head))]
    lines = ["  ".join(str(c).rjust(w) for c, w in zip(row, widths, strict=True)) for row in [head, *body]]
    return "\n".join(lines)
