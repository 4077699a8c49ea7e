"""One place where arrays are converted and shape-checked.

Every dataclass of the data model calls :func:`as_matrix` / :func:`as_vector`
once, at construction, so later code can trust shapes and dtypes.
"""

from __future__ import annotations

import numpy as np

from .errors import DimensionError


def _fmt(shape) -> str:
    return "×".join(str(s) for s in shape) if len(shape) else "scalar"


def as_matrix(value, rows: int | None = None, cols: int | None = None, name: str = "matrix") -> np.ndarray:
    """Return ``value`` as a C-contiguous float64 2-D array, checking its shape.

    ``rows``/``cols`` of ``None`` accept any size.  A 1-D input is read as a
    single row only when ``rows == 1``, as a column when ``cols == 1``.

    Raises
    ------
    DimensionError
        ``"<name>: expected 2×3, got 3×3"``.
    """
    arr = np.array(value, dtype=float)
    if arr.ndim == 0 and rows in (1, None) and cols in (1, None):
        arr = arr.reshape(1, 1)
    elif arr.ndim == 1:
        if rows == 1 and cols != 1:
            arr = arr.reshape(1, -1)
        elif cols == 1:
            arr = arr.reshape(-1, 1)
        elif arr.size == 0:
            arr = arr.reshape(0, cols or 0)
    if arr.ndim != 2:
        raise DimensionError(f"{name}: expected a matrix, got an array of {arr.ndim} dimensions")
    exp = (arr.shape[0] if rows is None else rows, arr.shape[1] if cols is None else cols)
    if arr.shape != exp:
        raise DimensionError(f"{name}: expected {_fmt(exp)}, got {_fmt(arr.shape)}")
    return np.ascontiguousarray(arr)


def as_vector(value, size: int | None = None, name: str = "vector") -> np.ndarray:
    """Return ``value`` as a 1-D float64 array of length ``size`` (any if None).

    Scalars are accepted for ``size == 1``; column/row matrices are flattened.
    """
    arr = np.array(value, dtype=float)
    if arr.ndim == 0:
        arr = arr.reshape(1)
    elif arr.ndim == 2 and 1 in arr.shape:
        arr = arr.reshape(-1)
    if arr.ndim != 1:
        raise DimensionError(f"{name}: expected a vector, got shape {_fmt(arr.shape)}")
    if size is not None and arr.shape[0] != size:
        raise DimensionError(f"{name}: expected length {size}, got {arr.shape[0]}")
    return np.ascontiguousarray(arr)


def freeze(arr: np.ndarray) -> np.ndarray:
    """Mark an array read-only so frozen dataclasses stay immutable."""
    arr.setflags(write=False)
    return arr
