"""Angle filters, by name. ``make_filter("paper-lkf", ExpM=2.0)`` builds one with its parameters.

The registry maps each command-line name to ``module:Class``; modules are imported only when asked for, so a
filter's optional dependency never slows or breaks the others.
"""

from __future__ import annotations

import inspect
from importlib import import_module
from typing import Any

from telearm.filters.base import Filter, JointSmoother, Passthrough

#: name -> "module:Class" under telearm.filters
FILTERS: dict[str, str] = {
    "none": "base:Passthrough",
    "paper-lkf": "paper_lkf:PaperLKF",
    "one-euro": "one_euro:OneEuroFilter",
    "kalman": "kalman:KalmanFilter",
    "rts": "smoother:RTSSmoother",
    "zero-phase": "smoother:ZeroPhaseButterworth",
    "holt": "holt:HoltFilter",
    "telearm": "fold_kalman:FoldKalman",
}


def filter_class(name: str) -> type[Filter]:
    try:
        target = FILTERS[name]
    except KeyError:
        raise ValueError(f"unknown filter {name!r}; known: {', '.join(sorted(FILTERS))}") from None
    module, cls = target.split(":")
    return getattr(import_module(f"telearm.filters.{module}"), cls)  # type: ignore[no-any-return]


def make_filter(name: str, **params: Any) -> Filter:
    """A fresh filter ``name`` with ``params`` (unknown parameters are an error, not ignored)."""
    cls = filter_class(name)
    known = [p for p in inspect.signature(cls.__init__).parameters if p != "self"]
    unknown = sorted(set(params) - set(known))
    if unknown:
        takes = ", ".join(known) or "none"
        raise ValueError(f"filter {name!r} has no parameter {', '.join(map(repr, unknown))}; it takes: {takes}")
    return cls(**params)


#: joint smoother name -> "module:Class" (they take ``preset`` and their own parameters)
JOINT_SMOOTHERS: dict[str, str] = {"holt": "holt:HoltJointSmoother"}


def smoothing_label(filter_name: str, joint_filter: str = "none") -> str:
    """How a run names its smoothing: the angle filter, after the joint stage when there is one."""
    if joint_filter == "none":
        return filter_name
    return f"{joint_filter} on the joints" + (f" + {filter_name}" if filter_name != "none" else "")


def make_joint_smoother(spec: str, **params: Any) -> JointSmoother | None:
    """``"none"`` (None: no joint stage), ``"holt"`` or ``"holt:PRESET"`` (the Kinect SDK's smoothing on the
    joints; presets in docs/filters.md), with ``params`` overriding the preset's values."""
    name, _, preset = spec.partition(":")
    if name == "none":
        if preset or params:
            raise ValueError("joint smoother 'none' takes no preset or parameters")
        return None
    try:
        module, cls_name = JOINT_SMOOTHERS[name].split(":")
    except KeyError:
        known = ", ".join(["none", *sorted(JOINT_SMOOTHERS)])
        raise ValueError(f"unknown joint smoother {name!r}; known: {known}") from None
    cls = getattr(import_module(f"telearm.filters.{module}"), cls_name)
    try:
        return cls(preset or "default", **params)  # type: ignore[no-any-return]
    except TypeError as e:
        raise ValueError(f"joint smoother {name!r}: {e}") from None


__all__ = ["FILTERS", "JOINT_SMOOTHERS", "Filter", "JointSmoother", "Passthrough", "filter_class", "make_filter",
           "make_joint_smoother", "smoothing_label"]  # fmt: skip
