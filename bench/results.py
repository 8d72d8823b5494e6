"""Every table of docs/results.md, regenerated from the code, so no figure there is typed by hand.

    .venv/bin/python bench/results.py [--results docs/results.md] [--only NAME ...] [--others] [--check]

Each section below is written between its markers, ``<!-- bench/results.py NAME: begin -->`` and
``<!-- bench/results.py NAME: end -->`` (bench/doc_sections.py); the headings and the prose around them stay
as typed. Without ``--results`` the sections are printed. ``--check`` writes nothing and exits 1 when the file
differs from what the code gives now (naming the sections). ``--others`` also re-runs every other script that
has a section in the file (``<!-- bench/NAME.py: begin -->``: ``bench/pose_fidelity.py``, ``bench/net.py``,
...) as ``python bench/NAME.py --results FILE``; they take minutes (bench/net.py starts processes, the
firmware runs in simavr).

Sections, each from the evaluation functions the CLI's commands call:

* ``headline``: the paper's numbers beside ours (``runner.evaluate`` on Fig. 6, ``calibrate.calibrate_lkf``'s
  grid on the train seeds, ``calibrate.readings_table``); the grid makes it the slowest section.
* ``noise``: the ``kinect-v1`` and ``paper`` noise presets' terms, and what they do to the Fig. 6 skeleton.
* ``scenarios``: every synthetic scenario, raw VA and the paper LKF, test seeds (``runner.evaluate``).
* ``keraal``: Kinect v2 and BlazePose against the KERAAL Vicon (``groundtruth.evaluate_pair``), data/keraal;
  ``keraal-channels`` the same per channel, ``keraal-truth`` how well the Vicon's joint centres are fixed.
* ``dhp19``: DHP19's test files with the ``paper`` noise (``groundtruth.evaluate_mocap_noise``).
* ``kinect-v1``: real Kinect v1 recordings without truth (``groundtruth.evaluate_file``).

``dhp19`` and ``kinect-v1`` read ../shared/data (research-use data, never shipped); where it is absent they
are skipped, and the file keeps what it had, said on stderr.
"""

from __future__ import annotations

import argparse
import functools
import subprocess
import sys
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from doc_sections import read_section, replace_section, scripts_in
from telearm.angles import PAPER_CHANNELS
from telearm.evaluation.calibrate import (
    PAPER_LKF_ACCURACY,
    PAPER_LKF_LAG_FRAMES,
    PAPER_RAW_ACCURACY,
    calibrate_lkf,
    readings_table,
)
from telearm.evaluation.groundtruth import DHP19_SPLITS, evaluate_file, evaluate_mocap_noise, evaluate_pair
from telearm.evaluation.noise import preset
from telearm.evaluation.results import Metrics, PairResult
from telearm.evaluation.runner import SPLITS, evaluate, mean_metrics
from telearm.evaluation.scenarios import make_scenario

ROOT = Path(__file__).resolve().parents[1]
SCRIPT = "bench/results.py"
COMMAND = "python bench/results.py --results docs/results.md"
KERAAL = ROOT / "data" / "keraal"
KERAAL_VICON = KERAAL / "G3-Vicon-CTK-P1T1-Unknown-C-0.txt"
KERAAL_SENSORS = (
    ("Kinect v2", KERAAL / "G3-Kinect-CTK-P1T1-Unknown-C-0.txt"),
    ("BlazePose", KERAAL / "G3-BP-CTK-P1T1-Unknown-C-0.json"),
)
SHARED = ROOT.parent / "shared" / "data"
#: The real Kinect v1 recordings scored without truth (folder under kinect_v1, file, label).
KINECT_V1 = (
    ("msr_action3d", "a01_s01_e01_skeleton3D.txt", "MSR Action3D a01_s01_e01"),
    ("msr_action3d", "a01_s03_e01_skeleton3D.txt", "MSR Action3D a01_s03_e01"),
    ("msrc12", "P1_1_1_p06.csv", "MSRC-12 P1_1_1_p06"),
    ("msrc12", "P1_1_1_p19.csv", "MSRC-12 P1_1_1_p19"),
)
#: The scenarios of the synthetic table, with what each sweeps.
SCENARIOS = {
    "fig5": "Alpha constant 120",
    "fig6": "Alpha",
    "fig6-beta": "",
    "fig6-gamma": "",
    "fig6-delta": "",
}
FILTER = "paper-lkf"
NOISE = "paper"
#: The paper's "about 15 iterations" of lag, as a band of grid points to compare with.
LAG_BAND = (12.0, 18.0)


class SkippedError(Exception):
    """A section's data is absent here: the file keeps the section it has."""


@dataclass(frozen=True)
class Section:
    heading: str  # used only when the file has no such section yet
    make: Callable[[Path], str]  # the shared data folder -> the section's text


# -- formatting -------------------------------------------------------------------------------------------------


def table(head: Sequence[str], rows: Sequence[Sequence[str]]) -> str:
    """A GitHub-markdown table, empty cells as ``| |``."""

    def line(cells: Sequence[str]) -> str:
        return "|" + "|".join(f" {c} " if c else " " for c in cells) + "|"

    return "\n".join([line(head), line(["---"] * len(head)), *(line(r) for r in rows)])


def num(v: float, fmt: str) -> str:
    """``v`` formatted, or ``-`` where a metric does not exist (NaN: no reversal, no still reference, ...)."""
    return "-" if not np.isfinite(v) else format(v, fmt)


def sig3(v: float) -> str:
    """Three significant figures, keeping trailing zeros (58.0, 3.11)."""
    if not np.isfinite(v):
        return "-"
    digits = max(0, 2 - int(np.floor(np.log10(abs(v))))) if v else 2
    return f"{v:.{digits}f}"


def pct(v: float) -> str:
    return f"{100 * v:.1f} %"


def generated(body: str) -> str:
    return f"_Generated by `{COMMAND}`; do not edit by hand._\n\n{body}"


# -- sections ---------------------------------------------------------------------------------------------------


def headline(_shared: Path) -> str:
    res = evaluate(FILTER, None, "fig6", noise=NOISE, split="test")
    raw, lkf = res.raw.overall, res.filtered.overall
    grid = calibrate_lkf()
    best = grid[0]
    in_band = [g for g in grid if LAG_BAND[0] <= g.lag_frames <= LAG_BAND[1]]
    ideal = readings_table()["l1"]["ideal_lagged"]
    eval_cmd = f"`telearm eval scenario fig6 --filter {FILTER} --noise {NOISE}`"
    if in_band:
        b = in_band[0]
        band = f"{pct(b.accuracy)} (ExpM {b.ExpM:g}, Err {b.Err:g}, window {b.window}; lag {b.lag_frames:.1f})"
    else:
        band = "none in the grid"
    rows = [
        ["raw VA accuracy", pct(PAPER_RAW_ACCURACY), f"{pct(raw['paper_l1'])} (`paper_l1`; calibrated to it)",
         eval_cmd],
        ["LKF accuracy", pct(PAPER_LKF_ACCURACY),
         f"{pct(lkf['paper_l1'])} (`paper_l1`), {pct(lkf['paper_area'])} (`paper_area`)", "same"],
        ["LKF lag", f"about {PAPER_LKF_LAG_FRAMES:g} frames",
         f"{lkf['lag_xcorr_frames']:.1f} frames (cross-correlation, vs truth; the raw VA alone: "
         f"{raw['lag_xcorr_frames']:.1f}), {lkf['lag_ramp_frames']:.1f} frames on ramps", "same"],
        ["best LKF over the parameter grid", "-",
         f"{pct(best.accuracy)} mean on the train seeds (lag {best.lag_frames:.1f} frames)",
         "`telearm eval calibrate lkf`"],
        [f"best grid point with {LAG_BAND[0]:g}-{LAG_BAND[1]:g} frames of lag", "-", band,
         "same (JSON `--json` lists every grid point)"],
        ["ideal filter with exactly 15 frames of lag (noise-free command, delayed)", "-",
         f"{pct(ideal)} (`paper_l1`)", "`telearm eval readings`"],
    ]  # fmt: skip
    return generated(table(["", "paper", "ours (Fig. 6 Alpha, test seeds)", "command"], rows))


#: The noise presets of the noise table, and the depth (m) their terms are given at.
NOISE_PRESETS = ("kinect-v1", "paper")
NOISE_DEPTH_M = 2.0


def _displacement_cm(name: str) -> tuple[float, float, float, float, float]:
    """What preset ``name`` does to the Fig. 6 skeleton over the test seeds (the noise stream of
    ``runner.run_scenario``), centimetres: the smallest and largest per-joint, per-axis standard deviation of
    the displacement, its median 3-D length, the smallest and largest per-joint RMS 3-D length."""
    d = []
    for seed in SPLITS["test"]:
        sc = make_scenario("fig6", seed=seed)
        noisy = preset(name).apply(sc.skeleton, np.random.default_rng([seed, 7]))
        d.append(100.0 * (noisy.positions - sc.skeleton.positions))
    disp = np.concatenate(d)
    joints = [j for j in range(disp.shape[1]) if np.isfinite(disp[:, j]).all(axis=-1).any()]
    disp = disp[:, joints]
    sd = np.nanstd(disp, axis=0)
    length = np.linalg.norm(disp, axis=-1)
    rms = np.sqrt(np.nanmean(length**2, axis=0))
    return float(sd.min()), float(sd.max()), float(np.nanmedian(length)), float(rms.min()), float(rms.max())


def noise(_shared: Path) -> str:
    rows = []
    for name in NOISE_PRESETS:
        model = preset(name)
        sig = model.sigmas_cm(NOISE_DEPTH_M)
        sd_lo, sd_hi, median, rms_lo, rms_hi = _displacement_cm(name)
        rows.append([
            name, f"{model.level:g}", f"{sig['joint_sigma_cm']:.2f} ({model.jitter_corr:g})",
            f"{sig['depth_sigma_cm']:.2f}", f"{sig['lateral_sigma_cm']:.2f}", f"{sig['inferred_sigma_cm']:.2f}",
            f"{100 * model.outlier_prob:g} %, +-{sig['outlier_range_cm']:g} cm", f"{model.latency_frames}",
            f"{1000 * model.timestamp_jitter:g}", f"{sd_lo:.1f}-{sd_hi:.1f}", f"{median:.1f}",
            f"{rms_lo:.1f}-{rms_hi:.1f}",
        ])  # fmt: skip
    head = [
        "preset", "level", "joint jitter sigma cm (AR(1) rho)", f"depth sigma cm at {NOISE_DEPTH_M:g} m",
        f"lateral sigma cm at {NOISE_DEPTH_M:g} m", "inferred-burst sigma cm", "outliers (share, uniform within)",
        "latency frames", "timestamp jitter ms", "displacement sigma per axis cm", "median 3-D displacement cm",
        "RMS 3-D displacement cm",
    ]  # fmt: skip
    return generated(table(head, rows))


def _scenario_row(label: str, series: str, m: Metrics) -> list[str]:
    lag = m["lag_xcorr_frames"]
    lag_cell = "-" if not np.isfinite(lag) else f"{lag:.2f} ({m['lag_xcorr_ms']:.0f})"
    over = m["overshoot_mean_deg"]
    over_cell = "-" if not np.isfinite(over) else f"{over:.1f} / {m['overshoot_max_deg']:.1f}"
    return [
        label, series, f"{m['paper_l1']:.3f}", f"{m['paper_area']:.3f}", f"{m['paper_overlap']:.3f}",
        f"{m['mae_deg']:.1f}", f"{m['rmse_deg']:.1f}", lag_cell, num(m["lag_ramp_frames"], ".2f"),
        sig3(m["jitter_deg"]), sig3(m["jitter_residual_deg"]), over_cell, f"{m['n_nan']:.0f}",
    ]  # fmt: skip


def scenarios(_shared: Path) -> str:
    rows = []
    for name, what in SCENARIOS.items():
        res = evaluate(FILTER, None, name, noise=NOISE, split="test")
        label = f"{name} ({what})" if what else name
        rows.append(_scenario_row(label, "raw", res.raw.overall))
        rows.append(_scenario_row(name, "paper LKF", res.filtered.overall))
    head = [
        "scenario", "series", "paper_l1", "paper_area", "paper_overlap", "MAE deg", "RMSE deg",
        "lag xcorr frames (ms)", "lag ramp frames", "jitter deg", "jitter residual deg",
        "overshoot mean / max deg", "NaN",
    ]  # fmt: skip
    return generated(table(head, rows))


#: The KERAAL table's metric columns and their formats.
KERAAL_COLUMNS = (
    ("paper_l1", ".3f"), ("paper_area", ".3f"), ("paper_overlap", ".3f"), ("mae_deg", ".1f"), ("rmse_deg", ".1f"),
    ("lag_xcorr_frames", ".1f"), ("jitter_residual_deg", ".1f"), ("overshoot_mean_deg", ".1f"),
)  # fmt: skip


@functools.cache
def _pair(sensor: Path) -> PairResult:
    return evaluate_pair(sensor, KERAAL_VICON, FILTER)


def keraal(_shared: Path) -> str:
    rows = []
    for label, sensor in KERAAL_SENSORS:
        res = _pair(sensor)
        al = res.truth.alignment
        for series, scores, align in (
            ("raw", res.raw, f"{al.lag_frames:.2f} frames, {al.peak:.3f}"),
            ("paper LKF", res.filtered, ""),
        ):
            m = mean_metrics(scores.channels.values())
            rows.append([label, series, align, *(format(m[k], f) for k, f in KERAAL_COLUMNS)])
    head = [
        "sensor", "series", "alignment (lag, peak)", "paper_l1", "paper_area", "paper_overlap", "MAE deg",
        "RMSE deg", "lag xcorr frames", "jitter residual deg", "overshoot mean deg",
    ]  # fmt: skip
    return generated(table(head, rows))


def keraal_channels(_shared: Path) -> str:
    pairs = [(label, _pair(sensor)) for label, sensor in KERAAL_SENSORS]
    head = ["channel", f"frames scored ({pairs[0][0]})"]
    for label, _ in pairs:
        head += [f"{label} raw MAE", f"{label} LKF MAE", f"{label} raw lag", f"{label} LKF lag"]
    rows = []
    for c in PAPER_CHANNELS:
        row = [c, f"{100 * pairs[0][1].truth.defined_fraction[c]:.0f} %"]
        for _, res in pairs:
            raw, lkf = res.raw.channels[c], res.filtered.channels[c]
            row += [f"{raw['mae_deg']:.1f}", f"{lkf['mae_deg']:.1f}", f"{raw['lag_xcorr_frames']:.1f}",
                    f"{lkf['lag_xcorr_frames']:.1f}"]  # fmt: skip
        rows.append(row)
    return generated(table(head, rows))


def keraal_truth(_shared: Path) -> str:
    residual = _pair(KERAAL_SENSORS[0][1]).truth.joint_centre_residual_mm
    joints = ("Shoulder", "Elbow", "Wrist")
    rows = [[j, *(f"{residual[j + side]:.1f}" for side in ("Right", "Left"))] for j in joints]
    return generated(table(["joint centre", "right, mm RMS", "left, mm RMS"], rows))


def dhp19(shared: Path) -> str:
    folder = shared / "mocap" / "dhp19"
    if not folder.is_dir():
        raise SkippedError(f"no {folder}")
    rows = []
    for name in DHP19_SPLITS["test"]:
        res = evaluate_mocap_noise(folder / name, FILTER, None, NOISE)
        for series, scores in (("raw", res.raw), ("paper LKF", res.filtered)):
            m = mean_metrics(scores.channels.values())
            rows.append([
                Path(name).stem, series, f"{m['paper_l1']:.3f}", f"{m['paper_area']:.3f}", f"{m['mae_deg']:.1f}",
                f"{m['rmse_deg']:.1f}", f"{m['lag_xcorr_frames']:.1f}", sig3(m["jitter_residual_deg"]),
            ])  # fmt: skip
    head = ["file", "series", "paper_l1", "paper_area", "MAE deg", "RMSE deg", "lag xcorr frames",
            "jitter residual deg"]  # fmt: skip
    return generated(table(head, rows))


def kinect_v1(shared: Path) -> str:
    rows = []
    for folder, name, label in KINECT_V1:
        path = shared / "kinect_v1" / folder / name
        if not path.is_file():
            raise SkippedError(f"no {path}")
        res = evaluate_file(path, FILTER)
        m = mean_metrics(res.channels.values())
        rows.append([
            label, f"{res.fps:.1f}", f"{m['jitter_raw_deg']:.2f}", f"{m['jitter_deg']:.2f}",
            f"{m['lag_xcorr_frames']:.1f}", f"{m['n_nan']:.0f}",
        ])  # fmt: skip
    head = ["file", "frames/s (median)", "jitter raw deg", "jitter paper LKF deg", "LKF lag frames", "NaN samples"]
    return generated(table(head, rows))


SECTIONS: dict[str, Section] = {
    "headline": Section("## The headline comparison", headline),
    "noise": Section("## The `paper` noise preset", noise),
    "scenarios": Section("## Synthetic scenarios, every metric", scenarios),
    "keraal": Section("## KERAAL: Kinect v2 and BlazePose against Vicon", keraal),
    "keraal-truth": Section("### KERAAL: the Vicon's joint centres", keraal_truth),
    "keraal-channels": Section("### KERAAL per channel", keraal_channels),
    "dhp19": Section("## DHP19 with the paper noise", dhp19),
    "kinect-v1": Section("## Real Kinect v1 recordings, no truth", kinect_v1),
}


def render(names: Sequence[str], shared: Path = SHARED) -> dict[str, str]:
    """The text of each section of ``names`` that can be made here (skipped ones are left out)."""
    out = {}
    for name in names:
        print(f"  {name} ...", file=sys.stderr, flush=True)
        try:
            out[name] = SECTIONS[name].make(shared)
        except SkippedError as e:
            print(f"  {name}: skipped ({e}); the file keeps its section", file=sys.stderr)
    return out


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--results", default=None, help="rewrite the generated sections of this markdown file")
    ap.add_argument("--only", nargs="+", choices=tuple(SECTIONS), help="only these sections")
    ap.add_argument("--others", action="store_true", help="also re-run every other script with a section there")
    ap.add_argument("--check", action="store_true", help="write nothing; exit 1 if the file's sections differ")
    args = ap.parse_args(argv)
    sections = render(args.only or tuple(SECTIONS))
    if not args.results:
        for name, text in sections.items():
            print(f"### {name}\n\n{text}\n")
        return 0
    path = Path(args.results)
    doc = path.read_text() if path.is_file() else ""
    if args.check:
        stale = [n for n, text in sections.items() if read_section(doc, SCRIPT, n) != text]
        for n in stale:
            print(f"{path}: section {n} differs from what the code gives", file=sys.stderr)
        return 1 if stale else 0
    for name, text in sections.items():
        doc = replace_section(doc, SCRIPT, name, text, SECTIONS[name].heading)
    path.write_text(doc)
    print(f"wrote {len(sections)} sections of {path}", file=sys.stderr)
    if args.others:
        for script in scripts_in(doc):
            if script != SCRIPT:
                print(f"  {script} ...", file=sys.stderr, flush=True)
                command = [sys.executable, str(ROOT / script), "--results", str(path.resolve())]
                subprocess.run(command, check=True, cwd=ROOT)
    return 0


if __name__ == "__main__":
    sys.exit(main())
