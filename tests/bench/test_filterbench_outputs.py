"""The bench's outputs do not move when its code does: a small run (two tiny data sets, budget 2) of every
search and summary against the same run recorded before ``bench/filters.py`` became the ``filterbench``
package (tests/bench/data/small_run_reference.json, every number, not sums). A change that is meant to move the
bench's results re-records it: ``TELEARM_RECORD_BENCH_REFERENCE=1 .venv/bin/pytest tests/bench``, and the
diff of that file shows what moved."""

from __future__ import annotations

import json
import math
import os
from pathlib import Path
from typing import Any

import pytest

from filterbench import comparisons, search
from filterbench.context import BenchContext
from filterbench.data import fig6_cases
from filterbench.entries import FILTERS, TUNED
from filterbench.report import cost_markdown, markdown, payload, table_lines
from filterbench.run import BenchResults, run
from filterbench.scoring import score

REFERENCE = Path(__file__).parent / "data" / "small_run_reference.json"
BUDGET = 2


def small_context() -> BenchContext:
    """Fig. 6 with one TRAIN and one TEST seed, and a Fig. 6 kinect-v1 pair standing in for KERAAL (the
    summaries read their cases under that name; the real recording needs ../shared/data)."""
    ctx = BenchContext()
    ctx.cases = {"fig6": {"train": fig6_cases(ctx, (0,)), "test": fig6_cases(ctx, (100,))},
                 "keraal": {"train": fig6_cases(ctx, (1,), "kinect-v1"),
                            "test": fig6_cases(ctx, (101,), "kinect-v1")}}  # fmt: skip
    return ctx


def small_run(ctx: BenchContext) -> dict[str, Any]:
    results = {}
    for d in ctx.cases:
        for f in TUNED:
            results[(d, f)] = search.tune(ctx, d, f, BUDGET)
        results[(d, "none")] = {"dataset": d, "filter": "none", "params": {}, "samples": [],
                                "test": score(ctx, ctx.cases[d]["test"], "none", {}),
                                "train": score(ctx, ctx.cases[d]["train"], "none", {})}  # fmt: skip
    joint_sets = tuple(ctx.cases)
    dflt = comparisons.default_results(ctx)
    return {
        "budget": BUDGET,
        "results": {f"{d}/{f}": r for (d, f), r in results.items()},
        "equal_jitter": {d: comparisons.equal_jitter(ctx, results, d) for d in ctx.cases},
        "one_set_for_all_data": {f: search.tune_joint(ctx, f, BUDGET, joint_sets)
                                 for f in ("one-euro", "telearm", "telearm-proj")},
        "default": dflt,
        "keraal_channels": comparisons.keraal_channels(ctx, results),
        "goals": comparisons.check_goals(ctx, results, dflt, 1.0),  # a fixed cost: timings are not compared
    }  # fmt: skip


def as_json(value: Any) -> Any:
    """What the bench's ``--json`` makes of a value (tuples become lists, keys strings)."""
    return json.loads(json.dumps(value, default=str))


def mismatches(got: Any, want: Any, path: str = "") -> list[str]:
    """Where two JSON trees differ; floats equal to 1e-12 relative (a different BLAS may move the last bits)."""
    if isinstance(want, dict) and isinstance(got, dict):
        out = [f"{path}/{k}: missing" for k in want if k not in got]
        out += [f"{path}/{k}: unexpected" for k in got if k not in want]
        for k in want.keys() & got.keys():
            out += mismatches(got[k], want[k], f"{path}/{k}")
        return out
    if isinstance(want, list) and isinstance(got, list):
        if len(got) != len(want):
            return [f"{path}: {len(got)} items, recorded {len(want)}"]
        pairs = enumerate(zip(got, want, strict=True))
        return [m for i, (g, w) in pairs for m in mismatches(g, w, f"{path}[{i}]")]
    if isinstance(want, float) and isinstance(got, int | float) and not isinstance(got, bool):
        if math.isnan(want) and math.isnan(got):
            return []
        return [] if math.isclose(got, want, rel_tol=1e-12, abs_tol=1e-12) else [f"{path}: {got!r} != {want!r}"]
    return [] if got == want and type(got) is type(want) else [f"{path}: {got!r} != {want!r}"]


def test_a_small_run_gives_the_recorded_outputs():
    got = as_json(small_run(small_context()))
    if os.environ.get("TELEARM_RECORD_BENCH_REFERENCE"):
        REFERENCE.write_text(json.dumps(got, indent=1, sort_keys=True) + "\n")
    want = json.loads(REFERENCE.read_text())
    diff = mismatches(got, want)
    assert not diff, f"{len(diff)} differences, first: {diff[:5]}"


def test_mismatches_sees_a_moved_number_a_missing_key_and_a_changed_text():
    want = {"a": [1.0, float("nan")], "b": {"c": "x"}, "d": 2}
    assert mismatches(as_json(want), as_json(want)) == []
    moved = {"a": [1.0 + 1e-9, float("nan")], "b": {"c": "x"}, "d": 2}
    assert mismatches(moved, want) == ["/a[0]: 1.000000001 != 1.0"]
    assert mismatches({"a": [1.0, float("nan")], "b": {}, "d": 2}, want) == ["/b/c: missing"]
    assert mismatches({"a": [1.0, float("nan")], "b": {"c": "y"}, "d": 2}, want) == ["/b/c: 'y' != 'x'"]


@pytest.fixture(scope="module")
def rendered() -> tuple[BenchContext, BenchResults]:
    """A whole ``run`` (worker pool included) on the small cases, with budget 1 (DHP19 is Fig. 6 here too)."""
    ctx = small_context()
    ctx.cases["dhp19"] = ctx.cases["keraal"]
    ctx.keraal_info = {"test_bias_deg": {"right.alpha": -1.5}, "alignment": {"lag_frames": -0.6, "peak": 0.99},
                       "joint_centre_residual_mm": {"ShoulderRight": 9.3},
                       "defined_fraction": {"right.alpha": 0.99}}  # fmt: skip
    return ctx, run(ctx, budget=1, jobs=1)


def test_the_printed_table_and_the_docs_page_carry_every_result(rendered):
    ctx, res = rendered
    lines = table_lines(ctx, res)
    for d in ctx.cases:
        for f in FILTERS:
            m = res.results[(d, f)]["test"]
            row = next(line for line in lines if line.startswith(f"{d:7} {f:17} "))
            assert f"{m['rmse_deg']:7.2f}" in row
    page = markdown(ctx, res, ".venv/bin/python bench/filters.py --budget 1 --write-docs", 12.0, "abc1234")
    assert page.startswith("# ") and "Generated by `.venv/bin/python bench/filters.py --budget 1" in page
    assert "(code at abc1234, 12 s)" in page
    assert "do not edit by hand" in page
    for d in ctx.cases:
        for f in FILTERS:
            m = res.results[(d, f)]["test"]
            shown = f"**{f}**" if f == "telearm" else f
            assert f"| {d} | {shown} | {m['strict_accuracy']:.3f} | {m['rmse_deg']:.2f} |" in page
    for goal in res.goals:
        assert goal in page
    assert json.loads(json.dumps(payload(ctx, res), default=str))["protocol"]["budget"] == 1


def test_the_cost_page_gives_each_run_and_its_ratio():
    page = cost_markdown({"kalman": [10.0, 20.0], "telearm": [5.0, 30.0]}, "bench/filters.py --cost 2")
    assert "| telearm | 5.0 (×0.50) | 30.0 (×1.50) |" in page
    assert "| kalman | 10.0 (×1.00) | 20.0 (×1.00) |" in page


def _cli() -> Any:
    """bench/filters.py, the command line, loaded as a module."""
    import importlib.util

    path = Path(__file__).resolve().parents[2] / "bench" / "filters.py"
    spec = importlib.util.spec_from_file_location("bench_filters_cli", path)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_the_command_writes_the_cost_page_and_refuses_a_bad_vectorizer_param(tmp_path, capsys):
    cli = _cli()
    page, out = tmp_path / "cost.md", tmp_path / "cost.json"
    assert cli.main(["--cost", "1", "--write-docs", str(page), "--json", str(out)]) == 0
    costs = json.loads(out.read_text())["us_per_step_defaults"]
    text = page.read_text()
    assert "Generated by `.venv/bin/python bench/filters.py --cost 1 --write-docs`" in text
    for name, (us,) in costs.items():
        assert f"| {name} | {us:.1f} (×{us / costs['kalman'][0]:.2f}) |" in text
    assert "per run; ratio to kalman" in capsys.readouterr().out
    with pytest.raises(SystemExit, match="--vectorizer-param expects KEY=VALUE, got 'geometric_floor'"):
        cli.main(["--vectorizer-param", "geometric_floor"])
