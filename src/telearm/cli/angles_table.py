"""The table ``telearm angles`` writes: its column names, and writers that take it a chunk at a time.

CSV keeps the text as it always was (fixed decimals, an empty cell for "no value"); Parquet (extra
``[parquet]``) keeps full float64 values, NaN for "no value", and is read back by any Arrow tool. Both append
chunk by chunk, so memory follows the chunk, not the recording.
"""

from __future__ import annotations

import csv
import io
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol

import numpy as np
from numpy.typing import NDArray

from telearm.errors import ExtraMissingError, ParameterError
from telearm.pipeline import BatchResult
from telearm.pose import direction_columns

FloatArray = NDArray[np.float64]

PARQUET_HINT = "Parquet output needs the 'parquet' extra: pip install 'telearm[parquet]' (or write a .csv)"
#: What ``--out-format`` accepts; ``auto`` picks Parquet for a ``.parquet`` file, CSV otherwise.
OUT_FORMATS = ("auto", "csv", "parquet")


@dataclass(frozen=True)
class AnglesChunk:
    """One chunk of rows: the pipeline's result and the pose columns of the same frames."""

    result: BatchResult
    operator: FloatArray  # (T, 12) the operator's segment directions
    robot: FloatArray  # (T, 12) the robot's, from FK of the commands sent (NaN: no arm chains)

    def counts(self) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
        """Rejected joints and unreachable arms per frame (zeros for a vectorizer that counts neither)."""
        n = len(self.result.raw.timestamps)
        zeros = np.zeros(n, dtype=np.int64)
        r = self.result
        return (r.rejected if len(r.rejected) else zeros), (r.unreachable if len(r.unreachable) else zeros)

    def texts(self) -> tuple[list[str], list[str]]:
        """Each frame's servo states (space-separated) and the line sent (without its newline)."""
        states = [" ".join(s) for s in self.result.states]
        lines = [d.decode("ascii").rstrip("\n") for d in self.result.data]
        return states, lines


def column_names(channels: tuple[str, ...], servo_ids: tuple[int, ...]) -> list[str]:
    """The header, in order. Other tools read these names: keep them."""
    return (
        ["t"]
        + [f"raw.{c}" for c in channels]
        + [f"conf.{c}" for c in channels]
        + [f"filtered.{c}" for c in channels]
        + [f"servo{i}.angle" for i in servo_ids]
        + [f"servo{i}.speed" for i in servo_ids]
        + direction_columns("operator")
        + direction_columns("robot")
        + ["rejected", "unreachable", "state", "bytes"]
    )


class TableWriter(Protocol):
    def write(self, chunk: AnglesChunk) -> None: ...

    def close(self) -> None: ...


class CsvWriter:
    """The CSV: each chunk's numbers formatted one row at a time by one ``%`` format (C speed), the text cells
    quoted by the csv module, rows ended by ``\\r\\n`` as the csv module ends them."""

    def __init__(self, path: str | Path, channels: tuple[str, ...], servo_ids: tuple[int, ...]) -> None:
        self._fh = open(path, "w", newline="")  # noqa: SIM115 (closed by close(), chunk after chunk)
        self._csv = csv.writer(self._fh)
        self._csv.writerow(column_names(channels, servo_ids))
        k, s = len(channels), len(servo_ids)
        specs = ["%.6f"] + ["%.3f"] * k + ["%.2f"] * k + ["%.3f"] * (k + 2 * s) + ["%.5f"] * 24 + ["%d"] * 2
        self._row = ",".join(specs)

    def write(self, chunk: AnglesChunk) -> None:
        r = chunk.result
        rejected, unreachable = chunk.counts()
        table = np.column_stack(
            [
                r.raw.timestamps, r.raw.values, r.raw.confidence, r.filtered.values, r.servo, r.speeds,
                chunk.operator, chunk.robot, rejected, unreachable,
            ]
        )  # fmt: skip
        fmt = self._row
        text = "\n".join([fmt % tuple(row) for row in table.tolist()])
        # "no value" is an empty cell; only the columns that can lack a value can hold a NaN or an infinity
        text = text.replace("-inf", "").replace("inf", "").replace("nan", "")
        numbers = text.split("\n")
        states, lines = chunk.texts()
        texts = io.StringIO()  # the two text cells of each row, quoted by the csv module
        csv.writer(texts, lineterminator="\n").writerows(zip(states, lines, strict=True))
        pairs = texts.getvalue().split("\n")[:-1]
        if len(pairs) == len(numbers):
            self._fh.write("".join([f"{a},{b}\r\n" for a, b in zip(numbers, pairs, strict=True)]))
        else:  # a line break inside a cell: let the csv module write whole rows
            self._csv.writerows([*a.split(","), st, ln] for a, st, ln in zip(numbers, states, lines, strict=True))

    def close(self) -> None:
        self._fh.close()


class ParquetWriter:
    """Parquet through pyarrow, one row group per chunk: float64 values (NaN: none), int64 counts, text."""

    def __init__(self, path: str | Path, channels: tuple[str, ...], servo_ids: tuple[int, ...]) -> None:
        try:
            import pyarrow as pa
            import pyarrow.parquet as pq
        except ImportError:
            raise ExtraMissingError(PARQUET_HINT) from None
        self._pa = pa
        names = column_names(channels, servo_ids)
        fields = [pa.field(n, pa.float64()) for n in names[:-4]]
        fields += [pa.field(n, pa.int64()) for n in names[-4:-2]] + [pa.field(n, pa.string()) for n in names[-2:]]
        self._schema = pa.schema(fields)
        # dictionary pages only for the text columns (few states; lines that repeat while servos hold): on the
        # float columns they cost more time than they save space
        self._writer: Any = pq.ParquetWriter(str(path), self._schema, use_dictionary=names[-2:])

    def write(self, chunk: AnglesChunk) -> None:
        r = chunk.result
        rejected, unreachable = chunk.counts()
        states, lines = chunk.texts()
        floats = np.column_stack(
            [r.raw.timestamps, r.raw.values, r.raw.confidence, r.filtered.values, r.servo, r.speeds,
             chunk.operator, chunk.robot]
        )  # fmt: skip
        columns = np.ascontiguousarray(floats.T)  # each column one contiguous run: pyarrow takes it as it is
        arrays = [self._pa.array(c) for c in columns]
        arrays += [self._pa.array(rejected), self._pa.array(unreachable)]
        arrays += [self._pa.array(states, self._pa.string()), self._pa.array(lines, self._pa.string())]
        self._writer.write_table(self._pa.Table.from_arrays(arrays, schema=self._schema))

    def close(self) -> None:
        self._writer.close()


def open_writer(
    path: str | Path, out_format: str, channels: tuple[str, ...], servo_ids: tuple[int, ...]
) -> TableWriter:
    """The writer for ``out_format`` (``auto``: by the file's suffix)."""
    if out_format not in OUT_FORMATS:
        raise ParameterError(f"--out-format must be one of {', '.join(OUT_FORMATS)}, got {out_format!r}")
    if out_format == "parquet" or (out_format == "auto" and Path(path).suffix.lower() == ".parquet"):
        return ParquetWriter(path, channels, servo_ids)
    return CsvWriter(path, channels, servo_ids)
