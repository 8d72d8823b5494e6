"""The batch taken in chunks: the fast chunked CSV reader, Pipeline.run_chunks, and `telearm angles` output
(CSV and Parquet) give what the whole-recording path gives, whatever the chunk size."""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np
import pytest

from telearm.cli import DEMO_RECORDING, main
from telearm.cli import batch as batch_cli
from telearm.cli.options import PipelineSpec, build_pipeline
from telearm.formats import FormatError, csv_generic, read_skeletons, write_csv
from telearm.formats.csv_generic import read_csv, read_csv_chunks
from telearm.skeleton import SkeletonSequence

ROOT = Path(__file__).resolve().parents[1]
ROBOT = str(ROOT / "robots" / "telebot.toml")


@pytest.fixture(scope="module")
def demo_csv(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("rec") / "demo.csv"
    write_csv(path, read_skeletons(DEMO_RECORDING))
    return path


def _joined(chunks: list[SkeletonSequence]) -> dict[str, np.ndarray]:
    return {a: np.concatenate([getattr(c, a) for c in chunks]) for a in ("timestamps", "positions", "confidence")}


@pytest.fixture(params=["pyarrow", "numpy"])
def parser(request: pytest.FixtureRequest, monkeypatch: pytest.MonkeyPatch) -> str:
    """The chunked reader with each of its parsers: pyarrow's (the parquet extra) and numpy's (the core)."""
    if request.param == "pyarrow":
        pytest.importorskip("pyarrow.csv", reason="pyarrow's CSV parser comes with the [parquet] extra")
    else:
        monkeypatch.setattr(csv_generic, "_arrow_csv", lambda: None)
    return str(request.param)


@pytest.mark.parametrize("frames", [1, 10, 64, 100_000])
def test_chunked_reader_gives_read_csv_arrays(demo_csv: Path, frames: int, parser: str) -> None:
    whole = read_csv(demo_csv)
    chunks = list(read_csv_chunks(demo_csv, frames))
    assert all(len(c) <= frames for c in chunks)
    assert {c.joint_set.name for c in chunks} == {whole.joint_set.name}
    for name, joined in _joined(chunks).items():
        np.testing.assert_array_equal(joined, getattr(whole, name))


def test_blank_lines_after_the_last_row_stay_on_the_fast_path(
    demo_csv: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch, parser: str
) -> None:
    """A chunk of nothing but blank lines (a file's trailing ones) is no reason to read the file again whole."""
    padded = tmp_path / "padded.csv"
    padded.write_text(demo_csv.read_text() + "\n" * 150 + "  \n")
    whole = read_csv(padded)

    def refuse(path: object) -> None:
        raise AssertionError("read_csv was asked: the fast path gave up")

    monkeypatch.setattr(csv_generic, "read_csv", refuse)
    for name, joined in _joined(list(read_csv_chunks(padded, 64))).items():
        np.testing.assert_array_equal(joined, getattr(whole, name))


@pytest.mark.parametrize(
    "edit",
    [
        lambda cells: cells[:1] + ["1.5x"] + cells[2:],  # a bad number
        lambda cells: cells[:-1],  # a row one cell short
        lambda cells: ["0.0"] + cells[1:],  # time goes back, past a chunk boundary
        lambda cells: cells[:4] + ["1.5"] + cells[5:],  # a confidence out of [0, 1] (SpineBase_c)
        lambda cells: cells[:1] + [" "] + cells[2:],  # a blank cell with a space: read_csv's NaN
        lambda cells: cells[:1] + [f'"{cells[1]}"'] + cells[2:],  # a quoted number: read_csv has no quoting
        lambda cells: cells[:1] + ["1_0"] + cells[2:],  # Python's float() reads it, numpy's parsers do not
        lambda cells: cells[:1] + ["+.5", "5.", "NAN", "-iNf", "1e400", "-nan"] + cells[7:],  # odd but numbers
        lambda cells: cells[:1] + ["0x10"] + cells[2:],
        lambda cells: cells[:-1] + [cells[-1] + "\r"],  # CRLF on one line
        lambda cells: cells[:3] + [cells[3] + "\r" + cells[0]] + cells[4:],  # a line ended by CR alone
        lambda cells: cells[:1] + ["1.5\x0c"] + cells[2:],  # a form feed: a line break to read_csv
    ],
)
@pytest.mark.parametrize("newline", ["\n", "\r\n"], ids=["LF", "CRLF"])
def test_chunked_reader_raises_or_reads_as_read_csv(  # type: ignore[no-untyped-def]
    demo_csv: Path, tmp_path: Path, edit, newline: str, parser: str
) -> None:
    lines = demo_csv.read_text().splitlines()
    row = 150  # past the first chunks of 64
    lines[row] = ",".join(edit(lines[row].split(",")))
    bad = tmp_path / "edited.csv"
    bad.write_bytes((newline.join(lines) + newline).encode("utf-8"))
    try:
        expected = read_csv(bad)
    except FormatError as e:
        with pytest.raises(FormatError) as got:
            list(read_csv_chunks(bad, 64))
        assert str(got.value) == str(e)
        # read_csv names the line, but for a number only Python's float() reads (it names the rows then)
        assert f"line {row + 1}" in str(e) or "unparseable numbers" in str(e)
    else:
        for name, joined in _joined(list(read_csv_chunks(bad, 64))).items():
            np.testing.assert_array_equal(joined, getattr(expected, name))


@pytest.mark.parametrize(
    "spec",
    [
        PipelineSpec(robot=ROBOT),  # the default: kinematic retargeter with its gate, telearm filter
        PipelineSpec(robot=ROBOT, retarget="paper", filter="paper-lkf"),
        PipelineSpec(robot=ROBOT, retarget="paper", filter="none", joint_filter="holt"),
    ],
    ids=["default", "paper-lkf", "holt-joints"],
)
def test_run_chunks_equals_run_batch(spec: PipelineSpec) -> None:
    seq = read_skeletons(DEMO_RECORDING)
    whole = build_pipeline(spec).run_batch(seq)
    pipe = build_pipeline(spec)
    parts = list(pipe.run_chunks(seq.slice(k, k + 37) for k in range(0, len(seq), 37)))
    assert [d for p in parts for d in p.data] == whole.data
    assert [s for p in parts for s in p.states] == whole.states
    np.testing.assert_array_equal(np.concatenate([p.servo for p in parts]), whole.servo)
    np.testing.assert_array_equal(np.concatenate([p.filtered.values for p in parts]), whole.filtered.values)
    np.testing.assert_array_equal(np.concatenate([p.rejected for p in parts]), whole.rejected)
    assert pipe.safety.counters == whole.counters


def test_run_chunks_refuses_an_offline_smoother() -> None:
    seq = read_skeletons(DEMO_RECORDING)
    pipe = build_pipeline(PipelineSpec(robot=ROBOT, retarget="paper", filter="rts"))
    with pytest.raises(ValueError, match="whole recording"):
        list(pipe.run_chunks([seq]))


def _angles(tmp_path: Path, monkeypatch: pytest.MonkeyPatch, src: Path, out: str, chunk: int, *opts: str) -> Path:
    monkeypatch.setattr(batch_cli, "CHUNK_FRAMES", chunk)
    path = tmp_path / out
    assert main(["angles", "--input", str(src), "--out", str(path), "--robot", ROBOT, *opts]) == 0
    return path


@pytest.mark.parametrize("opts", [(), ("--retarget", "paper", "--filter", "rts")], ids=["default", "offline"])
def test_angles_csv_is_the_same_whatever_the_chunk(
    demo_csv: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch, opts: tuple[str, ...]
) -> None:
    small = _angles(tmp_path, monkeypatch, demo_csv, "small.csv", 23, *opts)
    big = _angles(tmp_path, monkeypatch, demo_csv, "big.csv", 100_000, *opts)
    assert small.read_bytes() == big.read_bytes()
    rows = list(csv.reader(small.open(newline="")))
    assert len(rows) == 1 + 197 and len({len(r) for r in rows}) == 1
    # the same numbers as run_batch on the file read whole, formatted as before
    result = build_pipeline(PipelineSpec(robot=ROBOT, **_spec(opts))).run_batch(read_csv(demo_csv))
    header = rows[0]
    col = header.index("bytes")
    assert [r[col] for r in rows[1:]] == [d.decode("ascii").rstrip("\n") for d in result.data]
    servo = header.index(f"servo{result.servo_ids[0]}.angle")
    want = ["" if not np.isfinite(v) else f"{v:.3f}" for v in result.servo[:, 0]]
    assert [r[servo] for r in rows[1:]] == want


def _spec(opts: tuple[str, ...]) -> dict[str, str]:
    return {"retarget": "paper", "filter": "rts"} if opts else {}


def test_angles_parquet_holds_what_the_csv_holds(
    demo_csv: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    pq = pytest.importorskip("pyarrow.parquet", reason="Parquet output needs the [parquet] extra (pyarrow)")
    table = pq.read_table(_angles(tmp_path, monkeypatch, demo_csv, "out.parquet", 50))
    rows = list(csv.reader(_angles(tmp_path, monkeypatch, demo_csv, "out.csv", 50).open(newline="")))
    assert table.column_names == rows[0] and table.num_rows == len(rows) - 1
    for k, name in enumerate(rows[0]):
        got = table.column(name).to_pylist()
        cells = [r[k] for r in rows[1:]]
        if name in ("state", "bytes"):
            assert got == cells, name
        elif name in ("rejected", "unreachable"):
            assert got == [int(c) for c in cells], name
        else:
            decimals = len(next((c for c in cells if c), "0.000").partition(".")[2])
            text = ["" if not np.isfinite(v) else f"{v:.{decimals}f}" for v in got]
            assert text == cells, name


def test_csv_writer_quotes_a_line_break_inside_a_cell(tmp_path: Path) -> None:
    from dataclasses import replace

    from telearm.cli.angles_table import AnglesChunk, CsvWriter

    pipe = build_pipeline(PipelineSpec(robot=ROBOT, retarget="paper"))
    result = pipe.run_batch(read_skeletons(DEMO_RECORDING).slice(0, 5))
    two_lines = [b"<1,90,30>\n<2,45,30>\n"] * 5  # a protocol line that holds a line break
    chunk = AnglesChunk(replace(result, data=two_lines), np.zeros((5, 12)), np.full((5, 12), np.nan))
    writer = CsvWriter(tmp_path / "t.csv", pipe.vectorizer.channels, result.servo_ids)
    writer.write(chunk)
    writer.close()
    rows = list(csv.reader((tmp_path / "t.csv").open(newline="")))
    assert [r[-1] for r in rows[1:]] == ["<1,90,30>\n<2,45,30>"] * 5
    assert [r[-2] for r in rows[1:]] == [" ".join(s) for s in result.states]
    assert {len(r) for r in rows} == {len(rows[0])}


def test_a_bad_row_late_in_the_file_is_one_line_and_leaves_no_table(
    demo_csv: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    lines = demo_csv.read_text().splitlines()
    lines[180] = lines[180].replace(",", ",x", 1)  # a bad number, chunks after the first
    bad = tmp_path / "bad.csv"
    bad.write_text("\n".join(lines) + "\n")
    monkeypatch.setattr(batch_cli, "CHUNK_FRAMES", 50)
    out = tmp_path / "out.csv"
    assert main(["angles", "--input", str(bad), "--out", str(out), "--robot", ROBOT]) == 2
    assert "line 181" in capsys.readouterr().err
    assert not out.exists()
