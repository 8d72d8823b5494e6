"""The fair filter comparison: every filter tuned by the same search on TRAIN data, reported on TEST data.

    .venv/bin/python bench/filters.py [--json out.json] [--budget 64] [--jobs 2] [--vectorizer paper]
                                      [--write-docs [FILE]]
    .venv/bin/python bench/filters.py --cost 3     # only the per-step cost of each filter, 3 runs

``--write-docs`` writes the tables as Markdown to docs/generated/filters-bench.md (with ``--cost``,
docs/generated/filters-cost.md), the page the docs link to for every measured figure. ``--data DIR`` reads
the real recordings from DIR instead of ../shared/data beside the project. The code is the package
``bench/filterbench/`` (one module per job); this script is its command line.

Protocol (the numbers printed are only what this script measured in this run):

* Input: every filter input (``filterbench.context.Case.raw``) comes from ``--vectorizer`` (default
  ``paper``, the published VA; ``paper-geo`` gives the same angles with geometric precision weights in their
  confidences). References never depend on it: they come from the truth, the clean skeleton through the plain
  ``paper`` VA, or (MSR) the raw angles' values, which every vectorizer name shares.
* Data, split (nothing in a TEST part is ever seen by the search):

  - ``fig6``: the paper's Fig. 6 sweep (``telearm.evaluation.scenarios``), ``paper`` noise, scored on the
    primary channels (right/left alpha) against the exact truth. TRAIN seeds 0-4, TEST seeds 100-104
    (``telearm.evaluation.runner.SPLITS``).
  - ``fig6-k1``: the same sweep and seeds with the realistic ``kinect-v1`` noise instead (reported, not tuned on
    for the defaults: a triangle sweep rewards a rigid constant-velocity model that real motion does not).
  - ``dhp19``: DHP19 Vicon arm motion with the ``kinect-v1`` noise model (the realistic preset; ``paper`` is
    calibrated to the paper's Fig. 6 and is far noisier), against the clean VA angles where they are defined
    (``groundtruth.defined_angles``, the KERAAL rule; a channel defined on under 10 % of a take's frames is
    not scored there). TRAIN
    S1_1_1, S1_1_2 with noise seed 0; TEST S1_1_3, S1_1_4 with noise seed 100
    (``groundtruth.DHP19_SPLITS``).
  - ``keraal``: the one KERAAL pair, real Kinect v2 against Vicon (``groundtruth.keraal_truth``: functional
    joint centres from the targets' poses, aligned on hand height, only the frames where an angle is defined).
    Split in time: TRAIN = the first half of the frames, TEST = the second half. Causal filters run over the
    whole recording (the first half is their warm-up), only the second half is scored.
  - ``keraal-bp``: the same KERAAL take seen by BlazePose (MediaPipe, a webcam pose estimator) against the
    same Vicon truth, the same split. Its z is not metric (docs/formats.md): Alpha, Gamma and Delta carry
    that error, which no filter removes; what differs between filters is still measured on identical input.
  - ``msr``: real Kinect v1 (MSR Action3D, 15 frames/s, ``confidence="tracked"``) against a zero-phase
    Butterworth reference of the raw angles themselves (2 Hz, ``groundtruth.zero_phase_reference``): no truth,
    so this measures smoothing and lag only. TRAIN a01_s01_e01, a05_s01_e01; TEST a01_s03_e01, a05_s03_e01,
    a09_s03_e01.

* ``holt-joints`` is the Kinect SDK's smoothing where the SDK applies it, on the joint positions before the VA
  (``HoltJointSmoother``, radii in metres; ``Case.skeleton`` is what the VA saw), with no angle filter after.
* Search: the same for every filter. Objective (lower is better), on the TRAIN part:
  ``J = RMSE + 2 * max(0, mean |added lag| - 1)`` (degrees): RMSE, with a penalty of 2 degrees per frame of
  lag beyond one frame, so that a filter cannot buy RMSE with latency. The added lag is, per channel, the
  filter's cross-correlation lag against the reference minus the raw VA's (KERAAL's alignment leaves the raw
  angles several frames off zero, differently per channel; what a filter controls is the delay it adds).
  Lags (both columns and the penalty) are taken only on channels where the raw VA's cross-correlation peak
  against the reference is at least ``LAG_MIN_PEAK`` (0.5): where the reference barely moves under the noise
  the peak is noise, and its lag anything up to the search window. No such channel in a case set: no lag, no
  penalty (``filterbench.scoring``).
  Stage 1: ``budget`` (default 64) random points from the filter's stated ranges
  (``filterbench.search.SPACES``; log-uniform for scales) with one fixed seed, plus the filter's defaults;
  stage 2: ``budget / 2`` points perturbed around the best so far (``perturb``): ``1 + budget + budget / 2``
  evaluations per filter and data set. Parameters that do nothing at a point (``meaningful``: ``lead`` with
  the CP model, ``gate_reset`` without a gate) are dropped first.
  The offline smoothers (``rts``, ``zero-phase``) are tuned the same way: they are the bound.
* Reported on TEST: strict accuracy (``1 - sum|x - r| / sum|r|``), RMSE, lag (frames and ms), jitter, and
  excursion (``metrics.excursion``: how far the output leaves the reference's range within +-5 frames; it
  shows overshoot on real references, where reversals are not clean). Excursion is reported, not tuned on.
  Jitter is ``metrics.jitter_residual`` (RMS second difference of the error, degrees): the Fig. 6 truth never
  holds still, so ``metrics.jitter`` is undefined there; one jitter for every data set.
* Equal jitter (Casiez et al. 2012's method): among each filter's searched points, the one with the least
  |lag| whose TRAIN jitter is at most the tuned paper LKF's TRAIN jitter; its TEST lag and jitter are shown.
* Peers, same inputs, same run: PyPI ``OneEuroFilter`` against ``one-euro`` and ``filterpy`` against
  ``kalman`` (no gating, lead or adaptation: the algorithm both implement), with the max difference and the
  per-sample cost of each (8 channels; ratios from one run, machines are noisy).
"""


from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

from filterbench.context import SHARED_DATA, BenchContext
from filterbench.data import build_data, fig6_cases
from filterbench.peers import cost_only
from filterbench.report import (
    BENCH_DOC,
    COST_DOC,
    ROOT,
    code_revision,
    cost_lines,
    cost_markdown,
    markdown,
    payload,
    table_lines,
)
from filterbench.run import run
from telearm.cli.options import parse_params
from telearm.errors import TelearmError
from telearm.evaluation.runner import SPLITS
from telearm.vectorize import VECTORIZERS


def _rel(path: Path) -> Path:
    return path.relative_to(ROOT)


def _parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(description=(__doc__ or "").splitlines()[0])
    ap.add_argument("--json", type=Path, help="write every number to this JSON file")
    ap.add_argument("--budget", type=int, default=64, help="random points per filter (plus its defaults)")
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--vectorizer", default="paper", choices=sorted(VECTORIZERS),
                    help="what computes the filters' input angles and confidences (references never change)")
    ap.add_argument("--vectorizer-param", action="append", default=[], metavar="K=V",
                    help="a field of that vectorizer, e.g. geometric_floor=0.1; repeatable")
    ap.add_argument("--cost", type=int, metavar="RUNS", help="only the per-step cost of each filter, RUNS times")
    ap.add_argument("--write-docs", nargs="?", const="", metavar="FILE",
                    help=f"write the tables as Markdown to FILE (default {_rel(BENCH_DOC)}, "
                    f"with --cost {_rel(COST_DOC)})")
    ap.add_argument("--data", type=Path, default=SHARED_DATA,
                    help="the real recordings folder (default: ../shared/data beside the project)")
    return ap  # fmt: skip


def _command(args: argparse.Namespace) -> str:
    """The command that reproduces this run's tables, for the generated page's header."""
    parts = [".venv/bin/python bench/filters.py"]
    if args.cost:
        parts.append(f"--cost {args.cost}")
    else:
        parts.append(f"--budget {args.budget}")
        if args.vectorizer != "paper":
            parts.append(f"--vectorizer {args.vectorizer}")
        parts += [f"--vectorizer-param {p}" for p in args.vectorizer_param]
    parts.append("--write-docs")
    return " ".join(parts)


def main(argv: list[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    try:
        params = parse_params(args.vectorizer_param, "--vectorizer-param")
    except TelearmError as e:
        raise SystemExit(str(e)) from None
    revision = code_revision()  # the code that runs, even if the tree changes before the run ends
    if args.cost:
        raw = fig6_cases(BenchContext(), SPLITS["test"][:1])[0].raw  # the paper VA, as live runs by default
        costs = cost_only(raw, args.cost)
        print("\n".join(cost_lines(costs)))
        if args.json:
            args.json.write_text(json.dumps({"us_per_step_defaults": costs}, indent=1))
        if args.write_docs is not None:
            _write(Path(args.write_docs or COST_DOC), cost_markdown(costs, _command(args), revision))
        return 0
    ctx = BenchContext(vectorizer=args.vectorizer, vectorizer_params=params, data_dir=args.data)
    t0 = time.perf_counter()
    ctx.cases, ctx.keraal_info = build_data(ctx)
    print(f"data built in {time.perf_counter() - t0:.1f} s", file=sys.stderr)
    res = run(ctx, args.budget, args.jobs, t0)
    print("\n".join(table_lines(ctx, res)))
    seconds = time.perf_counter() - t0
    print(f"\ntotal {seconds:.1f} s", file=sys.stderr)
    if args.json:
        args.json.write_text(json.dumps(payload(ctx, res), indent=1, default=str))
    if args.write_docs is not None:
        _write(Path(args.write_docs or BENCH_DOC), markdown(ctx, res, _command(args), seconds, revision))
    return 0


def _write(path: Path, text: str) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(text)
    print(f"wrote {path}", file=sys.stderr)


if __name__ == "__main__":
    raise SystemExit(main())
