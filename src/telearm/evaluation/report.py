"""The evaluation report: one HTML page with PNG figures and the tables of every metric.

Figures 5 and 6 are redrawn as the paper draws them (Absolute, Raw and Kalman series against iterations);
the paper's own plots exist only as captions in our text copy (paper/paper.txt), so the page quotes their
captions and the paper's numbers beside our series. Real data: KERAAL from data/keraal (ships with the
project); DHP19, MSR Action3D and MSRC-12 from ../shared/data, skipped with a note when it is absent.
"""

from __future__ import annotations

import html
import time
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from telearm.evaluation.calibrate import PAPER_LKF_ACCURACY, PAPER_LKF_LAG_FRAMES, PAPER_RAW_ACCURACY
from telearm.evaluation.noise import preset
from telearm.evaluation.runner import SPLITS, evaluate, run_scenario
from telearm.evaluation.tables import TABLE_KEYS

ROOT = Path(__file__).resolve().parents[3]
PROJECT_KERAAL = ROOT / "data" / "keraal"
SHARED_DATA = ROOT.parent / "shared" / "data"
SCENARIO_NAMES = ("fig5", "fig6", "fig6-beta", "fig6-gamma", "fig6-delta")
CAPTIONS = {
    "fig5": "Paper Fig. 5, 'Vectorization Applied to Alpha': 600 iterations of Alpha while the elbow moves "
    "along X, where Alpha should not significantly change.",
    "fig6": "Paper Fig. 6, 'Comparison between Absolute, Raw, and Filtered Data': Alpha sent to Servo-1 "
    f"0 -> 180 -> 0 twice over 800 iterations; raw {PAPER_RAW_ACCURACY:.1%}, LKF {PAPER_LKF_ACCURACY:.1%}.",
}


def _plot(path: Path, truth: np.ndarray, raw: np.ndarray, filt: np.ndarray, title: str, label: str) -> None:
    fig, ax = plt.subplots(figsize=(8, 3.2), dpi=90)
    x = np.arange(len(truth))
    ax.plot(x, raw, color="tab:orange", lw=0.7, label="Raw (VA)")
    ax.plot(x, filt, color="tab:blue", lw=1.2, label=f"Kalman ({label})")
    ax.plot(x, truth, color="black", lw=1.2, label="Absolute")
    ax.set_xlabel("iteration (frame)")
    ax.set_ylabel("angle (degrees)")
    ax.set_title(title, fontsize=10)
    ax.legend(loc="upper right", fontsize=8)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


def _table(rows: Mapping[str, Mapping[str, Any]], keys: tuple[str, ...] = TABLE_KEYS) -> str:
    def cell(v: Any) -> str:
        if isinstance(v, float):
            return "nan" if v != v else f"{v:.3f}"
        return html.escape(str(v))

    head = "".join(f"<th>{html.escape(k)}</th>" for k in ("", *keys))
    body = "".join(
        "<tr><th>"
        + html.escape(n)
        + "</th>"
        + "".join(f"<td>{cell(r.get(k, float('nan')))}</td>" for k in keys)
        + "</tr>"
        for n, r in rows.items()
    )
    return f"<table><tr>{head}</tr>{body}</table>"


def write_report(
    out_dir: str | Path,
    filter_name: str = "paper-lkf",
    params: Mapping[str, Any] | None = None,
    noise: str = "paper",
    progress: Callable[[str], None] | None = None,
    shared_data: Path | None = SHARED_DATA,
) -> Path:
    """Write ``out_dir/index.html`` and its PNGs; returns the HTML path."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    say = progress or (lambda _m: None)
    t0 = time.time()
    parts = [
        "<html><head><meta charset='utf-8'><title>telearm evaluation</title><style>"
        "body{font-family:sans-serif;max-width:1100px;margin:auto}table{border-collapse:collapse;font-size:12px}"
        "td,th{border:1px solid #ccc;padding:2px 5px;text-align:right}</style></head><body>",
        "<h1>telearm evaluation</h1>",
        f"<p>Filter <b>{html.escape(filter_name)}</b> {html.escape(str(dict(params or {})))}, noise preset "
        f"<b>{noise}</b> ({html.escape(str({k: round(v, 2) for k, v in preset(noise).sigmas_cm().items()}))} "
        f"at 2 m), test seeds {list(SPLITS['test'])}. Definitions: docs/metrics.md. Paper: raw "
        f"{PAPER_RAW_ACCURACY:.1%}, LKF {PAPER_LKF_ACCURACY:.1%}, lag about {PAPER_LKF_LAG_FRAMES:g} frames.</p>",
    ]
    for i, name in enumerate(SCENARIO_NAMES):
        say(f"[{i + 1}/{len(SCENARIO_NAMES) + 4}] scenario {name}")
        res = evaluate(filter_name, params, name, noise=noise, split="test")
        run = run_scenario(name, filter_name, params, noise, SPLITS["test"][0])
        ch = run.scenario.primary[0]
        k = run.scenario.truth.channels.index(ch)
        png = f"{name}.png"
        _plot(
            out / png,
            run.scenario.truth.values[:, k],
            run.raw.values[:, k],
            run.filtered.values[:, k],
            f"ours: {name}, {ch}, seed {run.scenario.seed}",
            filter_name,
        )
        parts.append(f"<h2>{name}</h2>")
        if name in CAPTIONS:
            parts.append(f"<p><i>{html.escape(CAPTIONS[name])}</i></p>")
        parts.append(f"<img src='{png}'>")
        parts.append(_table({"raw": res.raw.overall, filter_name: res.filtered.overall}))
    parts.append("<h2>KERAAL: Kinect v2 and BlazePose against Vicon</h2>")
    say(f"[{len(SCENARIO_NAMES) + 1}/{len(SCENARIO_NAMES) + 4}] KERAAL")
    parts.append(_keraal(out, filter_name, params))
    parts.append("<h2>DHP19 mocap with the Kinect noise model</h2>")
    say(f"[{len(SCENARIO_NAMES) + 2}/{len(SCENARIO_NAMES) + 4}] DHP19")
    parts.append(_dhp19(shared_data, filter_name, params, noise))
    parts.append("<h2>Pose fidelity: where the robot's arm points, against motion capture</h2>")
    say(f"[{len(SCENARIO_NAMES) + 3}/{len(SCENARIO_NAMES) + 4}] pose fidelity")
    parts.append(_pose(shared_data, noise))
    parts.append("<h2>Real Kinect v1 recordings without ground truth</h2>")
    say(f"[{len(SCENARIO_NAMES) + 4}/{len(SCENARIO_NAMES) + 4}] Kinect v1 files")
    parts.append(_kinect_v1(shared_data, filter_name, params))
    parts.append(f"<p>Generated in {time.time() - t0:.1f} s by <code>telearm report --out {out}</code>.</p>")
    parts.append("</body></html>")
    path = out / "index.html"
    path.write_text("\n".join(parts))
    return path


def _keraal(out: Path, filter_name: str, params: Mapping[str, Any] | None) -> str:
    from telearm.evaluation.groundtruth import evaluate_pair

    kin = sorted(PROJECT_KERAAL.glob("G3-Kinect-*.txt"))
    vic = sorted(PROJECT_KERAAL.glob("G3-Vicon-*.txt"))
    bp = sorted(PROJECT_KERAAL.glob("G3-BP-*.json"))
    if not kin or not vic:
        return f"<p>Skipped: no KERAAL sample in {html.escape(str(PROJECT_KERAAL))}.</p>"
    parts = []
    for label, sensor in (("Kinect v2", kin[0]), ("BlazePose", bp[0] if bp else None)):
        if sensor is None:
            continue
        res = evaluate_pair(sensor, vic[0], filter_name, params)
        al = res.truth.alignment
        parts.append(
            f"<h3>{label} vs Vicon ({html.escape(sensor.name)})</h3><p>alignment: residual lag "
            f"{al.lag_frames:.2f} frames, hand-height correlation peak {al.peak:.3f}</p>"
        )
        rows = {f"raw {c}": m for c, m in res.raw.channels.items()}
        rows |= {f"{filter_name} {c}": m for c, m in res.filtered.channels.items()}
        parts.append(_table(rows))
        if label == "Kinect v2":
            s = res.series
            k = s.channels.index("right.alpha")
            _plot(
                out / "keraal.png",
                s.truth[:, k],
                s.raw[:, k],
                s.filtered[:, k],
                "KERAAL right.alpha: Vicon (Absolute), Kinect v2 VA (Raw), filtered",
                filter_name,
            )
            parts.append("<img src='keraal.png'>")
    return "\n".join(parts)


def _dhp19(shared: Path | None, filter_name: str, params: Mapping[str, Any] | None, noise: str) -> str:
    from telearm.evaluation.groundtruth import DHP19_SPLITS, evaluate_mocap_noise
    from telearm.evaluation.runner import mean_metrics

    folder = shared / "mocap" / "dhp19" if shared else None
    if folder is None or not folder.is_dir():
        return "<p>Skipped: ../shared/data is absent (DHP19 is research-use data, never shipped).</p>"
    rows: dict[str, dict[str, float]] = {}
    for name in DHP19_SPLITS["test"]:
        res = evaluate_mocap_noise(folder / name, filter_name, params, noise)
        rows[f"{name} raw"] = mean_metrics(res.raw.channels.values())
        rows[f"{name} {filter_name}"] = mean_metrics(res.filtered.channels.values())
    return (
        "<p>Test files; metrics averaged over the channels, each scored where its clean angle is defined "
        "(groundtruth.defined_angles). Under heavy noise the lag column means little: a lag is measurable only "
        "where xcorr_peak is high (bench/filters.py uses 0.5).</p>" + _table(rows)
    )


def _pose(shared: Path | None, noise: str) -> str:
    """The robot's segments (FK of the commands sent, default filter) against mocap: KERAAL CTK, DHP19 test
    files with the noise model, and the mocap as perfect input (evaluation/pose_fidelity.py)."""
    from telearm.evaluation import pose_fidelity as pf

    robot = ROOT / "robots" / "telebot.toml"
    kin = sorted(PROJECT_KERAAL.glob("G3-Kinect-*.txt"))
    vic = sorted(PROJECT_KERAAL.glob("G3-Vicon-*.txt"))
    keys = (*pf.POSE_KEYS, "flips", "unreachable_arm_frames")
    parts = [
        "<p>Angle (degrees) between each of the robot's segments, from forward kinematics of the servo commands "
        "actually sent (Telebot, default filter), and the mocap's; beside it the raw sensor's own segments (the "
        "floor a perfect retargeter fed the sensor would reach) and the paper's VA through the same robot.</p>"
    ]
    if kin and vic:
        res = pf.evaluate_pose_pair(kin[0], vic[0], robot)
        parts.append(
            f"<h3>KERAAL CTK: Kinect v2 against Vicon</h3><p>One constant rotation between the two torso "
            f"definitions (Kinect spine and hips, Vicon pelvis target), fitted by least squares on the raw Kinect "
            f"segments: {res.torso_rotation_deg:.1f} degrees.</p>"
        )
        parts.append(_table(pf.pose_rows(res.rows, ["kinematic", "kinect", "paper"]), keys))
    folder = shared / "mocap" / "dhp19" if shared else None
    if folder is not None and folder.is_dir():
        from telearm.evaluation.groundtruth import DHP19_SPLITS, dhp19_skeleton
        from telearm.formats import read_dhp19

        for name in DHP19_SPLITS["test"]:
            noisy = pf.evaluate_pose_mocap_noise(folder / name, robot, noise=noise)
            parts.append(f"<h3>DHP19 {html.escape(name)} with the {html.escape(noise)} noise model</h3>")
            parts.append(_table(pf.pose_rows(noisy.rows, ["kinematic", "noisy", "paper"]), keys))
        rows: dict[str, dict[str, Any]] = {}
        for name in DHP19_SPLITS["test"]:
            r = pf.evaluate_perfect_input(dhp19_skeleton(read_dhp19(folder / name)), robot)
            rows[f"{name}, reachable frames"] = r.reachable.pooled.to_json() | {"flips": r.flips}
        parts.append("<h3>The mocap as perfect input (kinematic, no filter)</h3>")
        parts.append(_table(rows, (*pf.POSE_KEYS, "flips")))
    return "\n".join(parts)


def _kinect_v1(shared: Path | None, filter_name: str, params: Mapping[str, Any] | None) -> str:
    from telearm.evaluation.groundtruth import evaluate_file
    from telearm.evaluation.runner import mean_metrics

    if shared is None or not (shared / "kinect_v1").is_dir():
        return "<p>Skipped: ../shared/data is absent (MSR Action3D and MSRC-12 are research-use data).</p>"
    files = sorted((shared / "kinect_v1" / "msr_action3d").glob("a01_s0[13]_e01_skeleton3D.txt"))
    files += sorted((shared / "kinect_v1" / "msrc12").glob("*"))[:2]
    rows: dict[str, Mapping[str, float | str]] = {}
    for f in files:
        try:
            res = evaluate_file(f, filter_name, params)
        except (ValueError, OSError) as e:
            rows[f.name] = {"error": str(e)[:60]}
            continue
        rows[f.name] = mean_metrics(res.channels.values())
    return (
        "<p>Reference: zero-phase 2nd-order Butterworth (scipy.signal.filtfilt), 2 Hz cutoff; jitter is the "
        "RMS second difference of (signal - reference); averaged over the 8 channels.</p>"
        + _table(rows, ("jitter_raw_deg", "jitter_deg", "lag_xcorr_frames", "mae_deg", "n_nan"))
    )
