"""The filter registry's errors and labels: each names what was asked for and lists what exists."""

from __future__ import annotations

import pytest

from telearm.filters import filter_class, make_filter, make_joint_smoother, smoothing_label


def test_an_unknown_filter_lists_every_known_one_sorted() -> None:
    known = "holt, kalman, none, one-euro, paper-lkf, rts, telearm, zero-phase"
    with pytest.raises(ValueError, match=rf"^unknown filter 'lkf'; known: {known}$"):
        filter_class("lkf")
    with pytest.raises(ValueError, match=rf"^unknown filter 'lkf'; known: {known}$"):
        make_filter("lkf")


def test_an_unknown_parameter_lists_the_parameters_the_filter_takes() -> None:
    with pytest.raises(
        ValueError,
        match=r"^filter 'one-euro' has no parameter 'cutoff', 'gain'; it takes: min_cutoff, beta, d_cutoff, freq$",
    ):
        make_filter("one-euro", gain=2.0, cutoff=1.0, beta=0.1)
    with pytest.raises(ValueError, match=r"^filter 'none' has no parameter 'q'; it takes: none$"):
        make_filter("none", q=1.0)


def test_joint_smoother_none_takes_neither_a_preset_nor_parameters() -> None:
    for spec, params in (("none:heavy", {}), ("none", {"smoothing": 0.5})):
        with pytest.raises(ValueError, match=r"^joint smoother 'none' takes no preset or parameters$"):
            make_joint_smoother(spec, **params)


def test_an_unknown_joint_smoother_lists_none_first_then_the_others() -> None:
    with pytest.raises(ValueError, match=r"^unknown joint smoother 'kalman'; known: none, holt$"):
        make_joint_smoother("kalman")


def test_a_bad_joint_smoother_parameter_names_the_smoother() -> None:
    with pytest.raises(ValueError, match=r"^joint smoother 'holt': .*'ExpM'"):
        make_joint_smoother("holt", ExpM=2.0)


def test_smoothing_label_names_the_joint_stage_before_the_angle_filter() -> None:
    assert smoothing_label("telearm") == "telearm"
    assert smoothing_label("telearm", "none") == "telearm"
    assert smoothing_label("none", "holt") == "holt on the joints"
    assert smoothing_label("one-euro", "holt:heavy") == "holt:heavy on the joints + one-euro"
