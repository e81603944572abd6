"""What a taxel's read-out returns: counts with a saturation mask, and their checks.

Shared by the capacitive (:mod:`.capacitive`) and piezoresistive (:mod:`.piezoresistive`)
read-out chains.
"""

from __future__ import annotations

import numbers
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from forcesense._validate import FloatArray, as_float_array
from forcesense.errors import InputError

__all__ = ["TaxelReading", "check_bits", "check_codes"]


def check_bits(bits: int, name: str, lo: int, hi: int) -> int:
    """Return ``bits`` [bit] as int after checking it is an integer in ``lo..hi``.

    Raises:
        InputError: not an integer (``bool`` refused) or out of range.
    """
    if isinstance(bits, bool) or not isinstance(bits, numbers.Integral) or not lo <= bits <= hi:
        raise InputError(f"{name} must be an integer in {lo}..{hi}, got {bits!r}", field=name)
    return int(bits)


def check_codes(counts: ArrayLike, n_codes: int) -> FloatArray:
    """Return ``counts`` as a float array after checking they are integer codes in 0..n_codes − 1.

    Raises:
        NonFiniteError: NaN or Inf. InputError: a code that is not an integer or out of range.
    """
    c = as_float_array(counts, "counts")
    if np.any(c != np.round(c)) or np.any((c < 0) | (c > n_codes - 1)):
        raise InputError(f"counts must be integers in 0..{n_codes - 1}", field="counts")
    return c


@dataclass(frozen=True, eq=False)
class TaxelReading:
    """Counts of one acquisition, with the saturation mask (both read-only).

    Attributes:
        counts: counter or ADC codes [counts], int64, the shape of the load that was measured.
        saturated: True where the code was clipped at 0 or at the top code; those codes do not
            represent the load.
    """

    counts: NDArray[np.int64]
    saturated: NDArray[np.bool_]

    def __post_init__(self) -> None:
        for name, dtype in (("counts", np.int64), ("saturated", np.bool_)):
            arr = np.array(getattr(self, name), dtype=dtype)
            arr.setflags(write=False)
            object.__setattr__(self, name, arr)
