"""What the shared table parser does at its edges: numbers only Python reads, bad bytes, NaN confidences."""

from __future__ import annotations

from pathlib import Path

import pytest

from telearm.formats import FormatError, read_msr_action3d


def _msr(tmp_path: Path, text: bytes) -> Path:
    p = tmp_path / "a01_s01_e01_skeleton3D.txt"
    p.write_bytes(text)
    return p


def test_numbers_python_reads_but_numpy_does_not_are_refused_for_the_whole_table(tmp_path: Path) -> None:
    rows = b"".join(b"0.1 0.2 2.0 1\n" for _ in range(19)) + b"1_000 0.2 2.0 1\n"  # float() takes 1_000
    p = _msr(tmp_path, rows)
    with pytest.raises(FormatError) as e:
        read_msr_action3d(p)
    assert (e.value.path, e.value.where, e.value.found) == (str(p), "lines 1-20", "unparseable numbers")
    assert e.value.expected == 'rows of "x y z confidence"'


def test_a_bad_byte_is_reported_on_its_own_line(tmp_path: Path) -> None:
    p = _msr(tmp_path, b"0 0 0 1\n0 0 0 1\n0 0 \xfe 1\n0 0 0 1\n")
    with pytest.raises(FormatError) as e:
        read_msr_action3d(p)
    assert (e.value.path, e.value.where, e.value.found) == (str(p), "line 3", "byte 0xfe")
    p = _msr(tmp_path, b"\xfe")
    with pytest.raises(FormatError) as e:
        read_msr_action3d(p)
    assert e.value.where == "line 1"


def test_a_nan_confidence_from_the_file_means_untracked(tmp_path: Path) -> None:
    rows = b"0.1 0.2 2.0 nan\n" + b"".join(b"0.1 0.2 2.0 1\n" for _ in range(19))
    seq = read_msr_action3d(_msr(tmp_path, rows), confidence="file")
    assert seq.confidence[0, 0] == 0.0 and seq.confidence[0, 1] == 1.0
