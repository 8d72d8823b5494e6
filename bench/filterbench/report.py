"""A run's results as the printed table, as JSON, and as the generated docs page (docs link to that page, so
that no figure in them is typed by hand)."""

from __future__ import annotations

import datetime as dt
import subprocess
from pathlib import Path
from typing import Any

from .context import BenchContext
from .entries import DEFAULT, FILTERS, JOINT_SETS
from .peers import COST_REFERENCE
from .run import BenchResults
from .scoring import LAG_FREE, LAG_WEIGHT
from .search import SPACES

ROOT = Path(__file__).resolve().parents[2]
#: Where ``--write-docs`` puts its pages unless told otherwise.
BENCH_DOC = ROOT / "docs" / "generated" / "filters-bench.md"
COST_DOC = ROOT / "docs" / "generated" / "filters-cost.md"


def fmt_params(p: dict[str, Any]) -> str:
    return ", ".join(f"{k}={v:.3g}" if isinstance(v, float) else f"{k}={v}" for k, v in p.items()) or "defaults"


def _input_label(ctx: BenchContext) -> str:
    return f"{ctx.vectorizer} VA" + (f" {ctx.vectorizer_params}" if ctx.vectorizer_params else "")


def _triple(m: dict[str, float]) -> str:
    return f"{m['strict_accuracy']:.3f}/{m['rmse_deg']:.2f}/{m['added_lag_frames']:+.2f}"


def _peer_key(v: dict[str, Any]) -> str:
    return next(k for k in v if k.endswith("_us_per_sample") and not k.startswith("ours"))


# -- the printed table ---------------------------------------------------------------------------------------


def table_lines(ctx: BenchContext, res: BenchResults) -> list[str]:
    """What ``bench/filters.py`` prints: every TEST result, then the summaries."""
    out: list[str] = []
    hdr = f"{'data':7} {'filter':11} {'strict':>7} {'RMSE':>7} {'lag fr':>7} {'lag ms':>7} {'jitter':>7}  params"
    out.append(f"TEST results (input: {_input_label(ctx)}; tuned on TRAIN; "
               "see the module docstring for the split).")
    out.append("lag: filtered vs reference; "
               "+lag: the lag the filter adds to the raw VA's, per channel (KERAAL's raw is not at lag 0).")
    out.append("exc: excursion beyond the reference's range within +-5 frames, mean / max (metrics.excursion).")
    out.append(hdr.replace("jitter", "+lag fr  jitter   exc mean/max"))
    for d in ctx.cases:
        for f in FILTERS:
            r = res.results[(d, f)]
            m = r["test"]
            out.append(f"{d:7} {f:17} {m['strict_accuracy']:7.3f} {m['rmse_deg']:7.2f} {m['lag_frames']:7.2f} "
                       f"{m['lag_ms']:7.1f} {m['added_lag_frames']:7.2f} {m['jitter_deg']:7.3f} "
                       f"{m['excursion_mean_deg']:6.2f}/{m['excursion_max_deg']:6.1f}  "
                       f"{fmt_params(r['params'])}")  # fmt: skip
        out.append("")
    info = ctx.keraal_info
    out.append("KERAAL test half: mean raw VA error vs Vicon per channel (deg; a filter cannot remove it):")
    out.append("  " + ", ".join(f"{c} {b:+.1f}" for c, b in info["test_bias_deg"].items()))
    out.append(f"  alignment: {info['alignment']}")
    out.append("  joint centre residuals (mm): " + ", ".join(
        f"{j} {v:.1f}" for j, v in info["joint_centre_residual_mm"].items()))  # fmt: skip
    out.append("  frames scored (angle defined; whole recording): " + ", ".join(
        f"{c} {v:.0%}" for c, v in info["defined_fraction"].items()))  # fmt: skip

    out.append("")
    out.append("Equal jitter: least-lag searched point with TRAIN jitter <= the tuned paper LKF's; TEST numbers")
    for d, e in res.equal_jitter.items():
        out.append(f"{d}: paper-lkf TRAIN jitter {e['lkf_train_jitter_deg']:.3f} deg")
        for f, v in e["filters"].items():
            if not v["reached"]:
                out.append(f"  {f:10} never reached that jitter in its search")
                continue
            m = v["test"]
            out.append(f"  {f:10} lag {m['lag_frames']:6.2f} fr ({m['lag_ms']:6.1f} ms)  jitter "
                       f"{m['jitter_deg']:.3f}  RMSE {m['rmse_deg']:6.2f}  {fmt_params(v['params'])}")  # fmt: skip

    joints = res.one_set_for_all
    out.append("")
    out.append("One parameter set per filter for all data (searched on the TRAIN parts of "
               + ", ".join(JOINT_SETS))
    out.append("at once; J: objective relative to the raw VA's, mean over those). TEST strict/RMSE/+lag frames:")
    for f, j in joints.items():
        head = f"  {f:11} J {j['train_objective']:.3f} (defaults {j['defaults_train_objective']:.3f})  "
        out.append(head + "  ".join(f"{d} {_triple(m)}" for d, m in j["test"].items())
                   + f"  {fmt_params(j['params'])}")  # fmt: skip
    out.append("  (telearm's filter defaults: " + "  ".join(
        f"{d} {_triple(m)}" for d, m in joints["telearm"]["defaults_test"].items()) + ")")  # fmt: skip

    pr = res.peers
    out.append("")
    out.append(f"Peers on {pr['input']} ({pr['frames']} frames x {pr['channels']} channels), "
               "same inputs, same run:")
    for f in ("one-euro", "kalman"):
        v = pr[f]
        if "error" in v:
            out.append(f"  {f}: peer not importable ({v['error']})")
            continue
        peer_key = _peer_key(v)
        out.append(f"  {f:9} max |ours - {peer_key.split('_us')[0]}| = {v['max_abs_diff_deg']:.2e} deg;  "
                   f"us/sample ours {v['ours_us_per_sample']:.1f}, theirs {v[peer_key]:.1f} "
                   f"(x{v[peer_key] / v['ours_us_per_sample']:.1f})")  # fmt: skip
    out.append("  us per 8-channel sample (run over the sequence, tuned params): "
               + ", ".join(f"{k} {u:.1f}" for k, u in pr["us_per_sample_tuned"].items()))  # fmt: skip

    out.append("")
    out.append("The default (no --filter: telearm with its shipped parameters), TEST:")
    out.append("  " + "  ".join(f"{d} {_triple(m)}" for d, m in res.default_test.items())
               + "   (strict/RMSE/+lag fr)")  # fmt: skip
    per_channel = res.keraal_channels
    out.append("")
    out.append("KERAAL TEST RMSE per channel (deg; peers and bounds tuned on KERAAL TRAIN):")
    names = list(next(iter(per_channel.values())))
    out.append(f"  {'':17}" + "".join(f"{c:>12}" for c in names))
    for label, row in per_channel.items():
        out.append(f"  {label:17}" + "".join(f"{row[c]:12.2f}" for c in names))
    out.append("")
    out.append("Goals (the default, TEST data; peers tuned per data set on TRAIN):")
    for g, v in res.goals.items():
        out.append(f"  {'MET ' if v['met'] else 'MISS'} {g}: {v['detail']}")
    return out


def payload(ctx: BenchContext, res: BenchResults) -> dict[str, Any]:
    """Every number of the run (``--json``)."""
    return {
        "protocol": {"vectorizer": ctx.vectorizer, "vectorizer_params": ctx.vectorizer_params,
                     "objective": f"RMSE + {LAG_WEIGHT} * max(0, |lag| - {LAG_FREE})", "budget": res.budget,
                     "spaces": {k: {p: list(r) for p, r in v.items()} for k, v in SPACES.items()},
                     "splits": {d: {s: [c.name for c in cs] for s, cs in v.items()}
                                for d, v in ctx.cases.items()}},
        "results": {f"{d}/{f}": r for (d, f), r in res.results.items()},
        "keraal": ctx.keraal_info, "keraal_channels": res.keraal_channels,
        "equal_jitter": res.equal_jitter, "peers": res.peers, "goals": res.goals,
        "one_set_for_all_data": res.one_set_for_all,
        "default": {"filter": DEFAULT, "test": res.default_test, "us_per_frame": res.default_cost_us},
    }  # fmt: skip


def cost_lines(costs: dict[str, list[float]]) -> list[str]:
    """What ``--cost`` prints: every run's time per step, and its ratio to ``COST_REFERENCE`` in that run."""
    out = [f"us per 8-channel step at defaults (fig6 TEST seed 100), per run; ratio to {COST_REFERENCE} "
           "in the same run"]
    for n, times in costs.items():
        ratios = [v / k for v, k in zip(times, costs[COST_REFERENCE], strict=True)]
        out.append(f"  {n:10} " + "  ".join(f"{v:6.1f}" for v in times)
                   + "   x" + " x".join(f"{r:.2f}" for r in ratios))
    return out


# -- the generated docs page ---------------------------------------------------------------------------------


def _md_table(head: list[str], rows: list[list[str]]) -> list[str]:
    def line(cells: list[str]) -> str:
        return "| " + " | ".join(c.replace("|", "\\|") for c in cells) + " |"

    return [line(head), "|" + "|".join("---" for _ in head) + "|", *(line(r) for r in rows)]


def _md_params(p: dict[str, Any]) -> str:
    return "" if not p else fmt_params(p).replace("=", " ")


def code_revision() -> str:
    """The commit the run's code is at (with ``+ local changes`` if the tree differs), or ``unknown``."""
    try:
        rev = subprocess.run(["git", "-C", str(ROOT), "rev-parse", "--short", "HEAD"], capture_output=True,
                             text=True, check=True).stdout.strip()  # fmt: skip
        dirty = subprocess.run(["git", "-C", str(ROOT), "status", "--porcelain", "--untracked-files=no"],
                               capture_output=True, text=True, check=True).stdout.strip()  # fmt: skip
    except (OSError, subprocess.CalledProcessError):
        return "unknown"
    return rev + (" + local changes" if dirty else "")


def _header(title: str, command: str, seconds: float | None, revision: str | None) -> list[str]:
    took = f", {seconds:.0f} s" if seconds is not None else ""
    revision = code_revision() if revision is None else revision
    return [
        f"# {title}",
        "",
        "<!-- Generated file: do not edit by hand; run the command below again. -->",
        f"Generated by `{command}` on {dt.date.today().isoformat()} (code at {revision}{took}).",
        "Do not edit by hand: run that command again. The protocol is in `bench/filters.py`'s docstring and",
        "[docs/filters.md](../filters.md#the-fair-comparison-benchfilterspy). Machines differ: timings are",
        "comparable as ratios within one run only.",
        "",
    ]


def markdown(
    ctx: BenchContext, res: BenchResults, command: str, seconds: float | None = None, revision: str | None = None
) -> str:
    """The generated docs page: the same tables the run prints, as Markdown. ``revision``: the code's commit
    when the run started (``code_revision``; taken now if not given)."""
    out = _header("Filter bench results", command, seconds, revision)
    out += [f"Input: {_input_label(ctx)}. Search budget {res.budget} random points per filter (plus its "
            f"defaults, then {res.budget // 2} refinements). Objective on TRAIN: "
            f"`RMSE + {LAG_WEIGHT:g} * max(0, |added lag| - {LAG_FREE:g} frame)`.", ""]

    out += ["## TEST results, each filter tuned on that data set's TRAIN part", "",
            "strict accuracy; RMSE °; lag in frames against the reference (ms); +lag: the lag the filter adds to "
            "the raw VA's; jitter ° (RMS second difference of the error); excursion ° beyond the reference's "
            "range within ±5 frames, mean / max. **Bold**: the default's filter, tuned.", ""]
    rows = []
    for d in ctx.cases:
        for f in FILTERS:
            r = res.results[(d, f)]
            m = r["test"]
            rows.append([d, f"**{f}**" if f == DEFAULT[0] else f, f"{m['strict_accuracy']:.3f}",
                         f"{m['rmse_deg']:.2f}", f"{m['lag_frames']:.2f} ({m['lag_ms']:.0f})",
                         f"{m['added_lag_frames']:+.2f}", f"{m['jitter_deg']:.2f}",
                         f"{m['excursion_mean_deg']:.2f} / {m['excursion_max_deg']:.1f}",
                         "" if f == "none" else _md_params(r["params"]) or "its defaults"])  # fmt: skip
    out += _md_table(["data", "filter", "strict", "RMSE", "lag (ms)", "+lag", "jitter", "exc mean / max",
                      "tuned parameters"], rows)  # fmt: skip

    joints = res.one_set_for_all
    sets = list(ctx.cases)
    out += ["", "## One parameter set per filter for all data", "",
            f"Searched on the TRAIN parts of {' and '.join(JOINT_SETS)} at once (why those: `JOINT_SETS` in "
            "`bench/filterbench/entries.py`). J: the TRAIN objective relative to the raw VA's, mean over those "
            "sets (lower is better; the filter's defaults in brackets). TEST strict / RMSE / +lag frames.", ""]
    rows = [[f, f"{j['train_objective']:.3f} ({j['defaults_train_objective']:.3f})",
             *(_triple(j["test"][d]).replace("/", " / ") for d in sets), _md_params(j["params"]) or "its defaults"]
            for f, j in joints.items()]  # fmt: skip
    tel = joints[DEFAULT[0]]
    rows.append([f"**{DEFAULT[0]}** shipped defaults", f"{tel['defaults_train_objective']:.3f}",
                 *(_triple(tel["defaults_test"][d]).replace("/", " / ") for d in sets), ""])  # fmt: skip
    out += _md_table(["filter", "J (defaults)", *sets, "parameters"], rows)

    out += ["", "## The default (no `--filter`), TEST", "",
            "`telearm` with its shipped parameters, never searched on any TEST part.", ""]
    out += _md_table(["", *sets], [["strict / RMSE / +lag", *(_triple(res.default_test[d]).replace("/", " / ")
                                                              for d in sets)]])  # fmt: skip

    out += ["", "## KERAAL TEST RMSE per channel (°)", "",
            "Peers and bounds tuned on KERAAL TRAIN.", ""]
    per = res.keraal_channels
    names = list(next(iter(per.values())))
    out += _md_table(["", *names], [[label, *(f"{row[c]:.2f}" for c in names)] for label, row in per.items()])
    info = ctx.keraal_info
    out += ["", "KERAAL test half, mean raw VA error against Vicon per channel (°; no filter removes it): "
            + ", ".join(f"{c} {b:+.1f}" for c, b in info["test_bias_deg"].items())
            + f". Alignment: lag {info['alignment']['lag_frames']:.2f} frames, "
            f"peak {info['alignment']['peak']:.3f}."
            " Joint centre residuals (mm): "
            + ", ".join(f"{j} {v:.1f}" for j, v in info["joint_centre_residual_mm"].items())
            + ". Frames scored (angle defined, whole recording): "
            + ", ".join(f"{c} {v:.0%}" for c, v in info["defined_fraction"].items()) + "."]  # fmt: skip

    out += ["", "## Equal jitter", "",
            "Casiez et al.'s method: each filter's least-lag searched point whose TRAIN jitter is at most "
            "the tuned paper LKF's; its TEST figures.", ""]
    for d, e in res.equal_jitter.items():
        out += [f"`{d}`: paper LKF TRAIN jitter {e['lkf_train_jitter_deg']:.2f}°.", ""]
        rows = []
        for f, v in e["filters"].items():
            if not v["reached"]:
                rows.append([f, "never reached that jitter in its search", "", "", ""])
                continue
            m = v["test"]
            rows.append([f, f"{m['lag_frames']:.2f} ({m['lag_ms']:.0f})", f"{m['jitter_deg']:.2f}",
                         f"{m['rmse_deg']:.2f}", _md_params(v["params"]) or "its defaults"])  # fmt: skip
        out += [*_md_table(["filter", "lag frames (ms)", "jitter", "RMSE", "parameters"], rows), ""]

    pr = res.peers
    out += ["## Peers", "",
            f"On {pr['input']} ({pr['frames']} frames × {pr['channels']} channels), fig6-tuned parameters, same "
            "run; µs per sample, timed the same way.", ""]
    rows = []
    for f in ("one-euro", "kalman"):
        v = pr[f]
        if "error" in v:
            rows.append([f, "not importable: " + str(v["error"]), "", "", ""])
            continue
        key = _peer_key(v)
        rows.append([f, f"`{key.split('_us')[0]}`", f"{v['max_abs_diff_deg']:.1e}",
                     f"{v['ours_us_per_sample']:.1f}",
                     f"{v[key]:.1f} (×{v[key] / v['ours_us_per_sample']:.1f})"])  # fmt: skip
    out += _md_table(["ours", "peer", "max difference °", "ours µs", "peer µs"], rows)
    out += ["", "Step loop, µs per 8-channel sample with fig6-tuned parameters: "
            + ", ".join(f"`{k}` {u:.1f}" for k, u in pr["us_per_sample_tuned"].items())
            + f"; the default with its shipped parameters {res.default_cost_us:.1f}."]  # fmt: skip

    out += ["", "## Goals", "",
            "Checked on the default (TEST data), against peers tuned per data set on TRAIN.", ""]
    out += _md_table(["", "goal", "figures"], [["met" if v["met"] else "**missed**", g, v["detail"]]
                                             for g, v in res.goals.items()])  # fmt: skip
    out += ["", "## Splits", ""]
    out += _md_table(["data", "TRAIN", "TEST"], [[d, ", ".join(c.name for c in v["train"]),
                                                  ", ".join(c.name for c in v["test"])]
                                                 for d, v in ctx.cases.items()])  # fmt: skip
    return "\n".join(out) + "\n"


def cost_markdown(costs: dict[str, list[float]], command: str, revision: str | None = None) -> str:
    """The generated page of ``--cost``: every run's µs per step and its ratio to ``COST_REFERENCE``."""
    out = _header("Filter bench: cost per step", command, None, revision)
    runs = len(costs[COST_REFERENCE])
    out += ["`step` for 8 channels at each filter's defaults on the fig6 TEST seed 100 input (jittered "
            "timestamps, so the full path), the way a live loop calls it, best of 5 passes over its frames; "
            f"runs in turn. µs per step (ratio to `{COST_REFERENCE}` in the same run).", ""]
    rows = []
    for n, times in costs.items():
        ratios = [v / k for v, k in zip(times, costs[COST_REFERENCE], strict=True)]
        rows.append([n, *(f"{v:.1f} (×{r:.2f})" for v, r in zip(times, ratios, strict=True))])
    out += _md_table(["filter", *(f"run {i + 1}" for i in range(runs))], rows)
    return "\n".join(out) + "\n"
