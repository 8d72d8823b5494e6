"""What one bench run shares, passed to every function that needs it instead of living in module globals."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from telearm.angles import AngleSequence
from telearm.skeleton import SkeletonSequence
from telearm.vectorize import Vectorizer, make_vectorizer

FloatArray = NDArray[np.float64]
#: The real recordings by others, beside the project's folder (developer machines and CI only).
SHARED_DATA = Path(__file__).resolve().parents[3] / "shared" / "data"


@dataclass(frozen=True)
class Case:
    """One filter input (cached VA output) and what to score it against."""

    name: str
    raw: AngleSequence
    truth: FloatArray  # (T, K) reference angles
    channels: tuple[int, ...]  # scored channel indices
    mask: NDArray[np.bool_]  # scored frames
    fps: float
    skeleton: SkeletonSequence | None = None  # what the VA saw: joint smoothers ("holt-joints") start here


#: data set name -> "train" / "test" -> its cases
CaseSets = dict[str, dict[str, list[Case]]]


@dataclass
class BenchContext:
    """The input vectorizer every ``Case.raw`` comes from (references never depend on it), where the real data
    are, the cases once built, what the KERAAL truth reported about itself, and the raw-lag cache.

    Worker processes get their copy when the pool forks; nothing in it changes once the cases are built but
    the cache, which only ever holds what it would compute again."""

    vectorizer: str = "paper"
    vectorizer_params: dict[str, Any] = field(default_factory=dict)
    data_dir: Path = SHARED_DATA
    cases: CaseSets = field(default_factory=dict)
    keraal_info: dict[str, Any] = field(default_factory=dict)
    raw_lag_cache: dict[int, tuple[Case, FloatArray]] = field(default_factory=dict, repr=False)

    def input_va(self) -> Vectorizer:
        """A fresh vectorizer of the run's input kind (``--vectorizer``, ``--vectorizer-param``)."""
        return make_vectorizer(self.vectorizer, **self.vectorizer_params)
