"""Which filters the bench compares, in which roles, and what the default is."""

from __future__ import annotations

from typing import Any

FILTERS = ("none", "paper-lkf", "one-euro", "holt", "holt-joints", "kalman", "telearm", "telearm-proj", "rts",
           "zero-phase", "zero-phase-joints")  # fmt: skip
BOUNDS = ("rts", "zero-phase", "zero-phase-joints")  # offline: what a causal filter could at best do
TUNED = FILTERS[1:]
PEERS = ("paper-lkf", "one-euro", "holt", "holt-joints", "kalman", "telearm")  # causal: what the default must beat
#: Candidates measured beside the peers, not in the product (docs/filters.md, "telearm-proj").
CANDIDATES = ("telearm-proj",)

#: What the CLI runs with no --filter (telearm.cli.options.DEFAULT_FILTER): the shipped parameters, never
#: searched here, so every data set's TEST part is data it was not tuned on.
DEFAULT: tuple[str, dict[str, Any]] = ("telearm", {})

#: The data sets one-for-all parameter sets are chosen on: DHP19 (real human motion from Vicon with the
#: realistic kinect-v1 noise model, an exact truth) and KERAAL (a real Kinect v2 against Vicon functional joint
#: centres, defined angles only: the only real sensor error here). The others are reported on, not chosen on:
#: the Fig. 6 sweep's ``paper`` noise is calibrated to the paper's raw score and far noisier than a real Kinect
#: (and the sweep, under either noise, rewards a rigid constant-velocity model that real motion does not);
#: MSR's reference is the raw angles' own 2 Hz low-pass, which rewards a 2 Hz low-pass by construction;
#: KERAAL's BlazePose has a non-metric z, whose channels correlate too poorly with Vicon for its lags to mean
#: much (a filter can win there by offsetting a per-channel delay).
JOINT_SETS = ("dhp19", "keraal")
