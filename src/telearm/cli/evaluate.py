"""``telearm eval scenario|pair|file|readings|calibrate|pose`` and ``telearm report``.

Tables go to the terminal, ``--json`` writes the full result for scripts, progress goes to stderr.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path
from typing import Any

from telearm.cli.options import EVAL_DEFAULT_FILTER, check_filter_params, parse_params, resolve_smoothing
from telearm.evaluation.tables import format_table
from telearm.filters import smoothing_label as label


def _progress(msg: str) -> None:
    print(msg, file=sys.stderr, flush=True)


def _jsonable(o: Any) -> Any:
    """numpy arrays and scalars as JSON lists and numbers."""
    return o.tolist() if hasattr(o, "tolist") else float(o)


def _write_json(path: str | None, data: Any) -> None:
    if path:
        Path(path).write_text(json.dumps(data, indent=2, default=_jsonable))
        _progress(f"wrote {path}")


def _smoothing(a: argparse.Namespace) -> dict[str, Any]:
    """The evaluated smoothing from ``--filter``/``--param``/``--joint-filter``/``--joint-param``: the paper's
    LKF unless told otherwise; ``--joint-filter`` given alone runs no angle filter after it (as in the CLI)."""
    name, joint = resolve_smoothing(a.filter, getattr(a, "joint_filter", None), EVAL_DEFAULT_FILTER)
    params = parse_params(a.param)
    check_filter_params(name, params)
    return {
        "filter_name": name,
        "params": params,
        "joint_filter": joint,
        "joint_params": parse_params(getattr(a, "joint_param", None), "--joint-param"),
    }


def _cmd_scenario(a: argparse.Namespace) -> int:
    from telearm.evaluation.runner import evaluate

    seeds = [a.seed] if a.seed is not None else None
    t0 = time.time()
    sm = _smoothing(a)
    res = evaluate(
        scenario=a.name,
        noise=a.noise,
        seeds=seeds,
        split=a.split,
        timing_jitter=a.timing_jitter,
        **sm,
    )
    rows = {"raw": res.raw.overall, label(sm["filter_name"], sm["joint_filter"]): res.filtered.overall}
    print(f"scenario {a.name}, noise {a.noise}, seeds {list(res.seeds)}, channels {', '.join(res.primary)}")
    print(format_table(rows))
    _progress(f"done in {time.time() - t0:.1f} s")
    _write_json(a.json, res.to_json())
    return 0


def _cmd_pair(a: argparse.Namespace) -> int:
    from telearm.evaluation.groundtruth import evaluate_pair

    sm = _smoothing(a)
    res = evaluate_pair(a.kinect, a.mocap, progress=_progress, **sm)
    truth = res.truth
    print(f"alignment: lag {truth.alignment.lag_frames:.2f} frames, peak correlation {truth.alignment.peak:.3f}")
    residuals = ", ".join(f"{j} {v:.1f}" for j, v in truth.joint_centre_residual_mm.items())
    print(f"mocap joint centres (functional), residual mm: {residuals}")
    defined = ", ".join(f"{c} {v:.0%}" for c, v in truth.defined_fraction.items())
    print(f"frames scored (angle defined in the mocap): {defined}")
    for kind, scores in (("raw", res.raw), ("filtered", res.filtered)):
        name = label(sm["filter_name"], sm["joint_filter"]) if kind == "filtered" else "VA"
        print(f"\n{kind} ({name}) vs mocap")
        print(format_table(scores.channels))
    _write_json(a.json, res.to_json())
    return 0


def _cmd_file(a: argparse.Namespace) -> int:
    from telearm.evaluation.groundtruth import evaluate_file

    res = evaluate_file(a.input, cutoff_hz=a.cutoff, **_smoothing(a))
    print(f"{a.input}: {res.frames} frames, reference: zero-phase Butterworth, cutoff {a.cutoff} Hz")
    print(
        format_table(
            res.channels, ("jitter_deg", "jitter_raw_deg", "lag_xcorr_frames", "mae_deg", "rmse_deg", "n_nan")
        )
    )
    _write_json(a.json, res.to_json())
    return 0


def _cmd_calibrate(a: argparse.Namespace) -> int:
    from telearm.evaluation.calibrate import calibrate_lkf, calibrate_noise

    if a.what == "noise":
        level, acc = calibrate_noise(progress=_progress)
        res: dict[str, Any] = {"level": level, "raw_accuracy": acc}
        print(f"paper noise level {level:.4f} (raw accuracy {acc:.4f} on the train seeds)")
    else:
        rows = calibrate_lkf(progress=_progress)
        res = {"grid": [r.to_json() for r in rows]}
        print(
            format_table(
                {f"#{i + 1}": r.to_json() for i, r in enumerate(rows[:10])},
                ("ExpM", "Err", "window", "accuracy", "lag_frames"),
            )
        )
    _write_json(a.json, res)
    return 0


def _cmd_readings(a: argparse.Namespace) -> int:
    from telearm.evaluation.calibrate import readings_table

    res = readings_table(parse_params(a.param))
    print("Fig. 6 Alpha, paper noise, test seeds 100-104; paper LKF with", parse_params(a.param) or "defaults")
    print(format_table(res, ("raw", "lkf", "ideal_lagged", "raw_max_noise")))
    _write_json(a.json, res)
    return 0


def _cmd_pose(a: argparse.Namespace) -> int:
    from telearm.cli.options import DEFAULT_FILTER, robot_path
    from telearm.evaluation import pose_fidelity as pf
    from telearm.evaluation.results import PoseNoiseResult, PosePairResult

    name = a.filter or DEFAULT_FILTER
    params = parse_params(a.param)
    check_filter_params(name, params)
    robot = robot_path(a.robot)
    other = [r for r in ("kinematic", "paper") if r != a.retarget]
    res: PosePairResult | PoseNoiseResult
    if a.kinect:
        res = pf.evaluate_pose_pair(a.kinect, a.mocap, robot, [a.retarget, *other], name, params)
        print(
            f"{res.sensor} against {res.mocap} on {res.robot}; filter {name}; alignment lag "
            f"{res.alignment.lag_frames:.2f} frames (peak {res.alignment.peak:.3f}); one constant "
            f"rotation between the torso frames (Kinect spine + hips, Vicon pelvis target), fitted by least "
            f"squares on the raw Kinect segments: {res.torso_rotation_deg:.1f} deg"
        )
        order = [a.retarget, "kinect", *other]
    else:
        res = pf.evaluate_pose_mocap_noise(a.mocap, robot, [a.retarget, *other], a.noise, a.seed, name, params)
        print(f"{res.file} with the {a.noise} noise model (seed {a.seed}) on {res.robot}; filter {name}")
        order = [a.retarget, "noisy", *other]
    print("angle between the robot's segments (FK of the servo commands sent) and the mocap's, degrees")
    print(format_table(pf.pose_rows(res.rows, order), (*pf.POSE_KEYS, "flips", "unreachable_arm_frames")))
    _write_json(a.json, res.to_json())
    return 0


def _cmd_report(a: argparse.Namespace) -> int:
    from telearm.evaluation.report import write_report

    name = a.filter or EVAL_DEFAULT_FILTER
    params = parse_params(a.param)
    check_filter_params(name, params)
    path = write_report(a.out, progress=_progress, filter_name=name, params=params)
    print(f"wrote {path}")
    return 0


def _filter_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("--filter", default=None, help="filter name (telearm.filters.FILTERS; default paper-lkf)")
    p.add_argument("--param", action="append", metavar="K=V", help="filter parameter, repeatable")
    p.add_argument("--json", metavar="OUT", help="write the full result as JSON")


def _joint_args(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--joint-filter",
        metavar="NAME[:PRESET]",
        help="smooth the joints before the VA, as the Kinect SDK does: holt[:PRESET]; given alone, no angle "
        "filter runs after it (add --filter for both)",
    )
    p.add_argument("--joint-param", action="append", metavar="K=V", help="joint smoother parameter, repeatable")


def register(subparsers: Any) -> None:
    """Add ``eval`` (with scenario, pair, file, calibrate) and ``report`` to an argparse subparsers object."""
    ev = subparsers.add_parser("eval", help="evaluate filters on the paper's scenarios and on real data")
    sub = ev.add_subparsers(dest="eval_command", required=True)

    sc = sub.add_parser("scenario", help="a synthetic scenario (fig5, fig6, fig6-beta, ...) with known truth")
    sc.add_argument("name")
    _filter_args(sc)
    sc.add_argument("--noise", default="paper", help="noise preset (none, kinect-v1, paper)")
    sc.add_argument("--seed", type=int, help="one seed (default: the --split's seeds)")
    sc.add_argument("--split", default="test", choices=("train", "test"))
    sc.add_argument("--timing-jitter", type=float, default=0.0, help="std of the sample instants, s")
    _joint_args(sc)
    sc.set_defaults(func=_cmd_scenario)

    pr = sub.add_parser("pair", help="a Kinect recording against its mocap ground truth (KERAAL)")
    pr.add_argument("--kinect", required=True)
    pr.add_argument("--mocap", required=True)
    _filter_args(pr)
    _joint_args(pr)
    pr.set_defaults(func=_cmd_pair)

    fl = sub.add_parser("file", help="a recording without ground truth: jitter and lag vs a zero-phase reference")
    fl.add_argument("--input", required=True)
    fl.add_argument("--cutoff", type=float, default=2.0, help="reference low-pass cutoff, Hz")
    _filter_args(fl)
    _joint_args(fl)
    fl.set_defaults(func=_cmd_file)

    rd = sub.add_parser("readings", help="every reading of the paper's accuracy: raw, LKF, ideal 15-frame lag")
    _filter_args(rd)
    rd.set_defaults(func=_cmd_readings)

    ca = sub.add_parser("calibrate", help="re-derive the paper noise level or the paper LKF parameters")
    ca.add_argument("what", choices=("noise", "lkf"))
    ca.add_argument("--json", metavar="OUT")
    ca.set_defaults(func=_cmd_calibrate)

    po = sub.add_parser(
        "pose",
        help="pose fidelity: the robot's segments (FK of the commands sent) against the mocap's; KERAAL "
        "(--kinect and --mocap) or DHP19 with the noise model (--mocap alone)",
    )
    po.add_argument("--kinect", help="the Kinect recording (KERAAL); without it --mocap is DHP19 + noise")
    po.add_argument("--mocap", required=True, help="its Vicon file (KERAAL), or a DHP19 .mat")
    po.add_argument("--robot", default="robots/telebot.toml", help="robot file (default: %(default)s)")
    po.add_argument("--retarget", default="kinematic", choices=("kinematic", "paper"), help="the headline row")
    po.add_argument("--noise", default="paper", help="noise preset for DHP19 (none, kinect-v1, paper)")
    po.add_argument("--seed", type=int, default=0)
    p_f = po.add_argument_group("filter")
    p_f.add_argument("--filter", default=None, help="filter name (default: telearm, the pipeline's default)")
    p_f.add_argument("--param", action="append", metavar="K=V", help="filter parameter, repeatable")
    po.add_argument("--json", metavar="OUT", help="write the full result as JSON")
    po.set_defaults(func=_cmd_pose)

    rp = subparsers.add_parser("report", help="write the HTML evaluation report with figures")
    rp.add_argument("--out", default="report")
    rp.add_argument("--filter", default="paper-lkf")
    rp.add_argument("--param", action="append", metavar="K=V")
    rp.set_defaults(func=_cmd_report)
