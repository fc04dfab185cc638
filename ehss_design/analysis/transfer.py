"""Helpers for SISO :class:`control.TransferFunction` objects: evaluation, limits, coefficients, JSON.

The analysis layer's transfer functions are python-control's; these functions
read them the way the analyses need (numerator and denominator arrays, the
value at complex points, the limits at ``s = 0`` and ``s -> inf``).
"""

import math

import control
import numpy as np

__all__ = ["numerator", "denominator", "evaluate", "statespace_response", "feedthrough", "tf_dict", "make_tf"]


def numerator(tf) -> np.ndarray:
    """Numerator coefficients of a SISO transfer function, highest power first (leading zeros removed)."""
    num = np.trim_zeros(np.asarray(tf.num[0][0], dtype=float), "f")
    return num if num.size else np.zeros(1)


def denominator(tf) -> np.ndarray:
    """Denominator coefficients, highest power first."""
    return np.trim_zeros(np.asarray(tf.den[0][0], dtype=float), "f")


def evaluate(tf, s) -> np.ndarray:
    """``G(s)`` at complex points ``s`` (scalar or array; the result has the shape of ``s``).

    python-control's evaluation (Horner's rule); division by zero at a pole gives
    ``inf`` and underflow of tiny terms is ignored.
    """
    s = np.asarray(s, dtype=complex)
    flat = np.atleast_1d(s)
    with np.errstate(divide="ignore", invalid="ignore", under="ignore"):
        values = np.asarray(tf(flat, warn_infinite=False), dtype=complex).reshape(flat.shape)
    return values.reshape(s.shape)


def statespace_response(sys, s) -> np.ndarray:
    """``C (sI - A)^-1 B + D`` of a :class:`control.StateSpace` at the complex points ``s``: ``(outputs, inputs, len(s))``.

    The same arithmetic as python-control's evaluation without Slycot (one LU
    solve of ``sI - A`` per point, then ``C x + D``), as one batched
    :func:`numpy.linalg.solve`: the numbers are python-control's (the tests
    compare them exactly), about five times faster on the frequency grid of the
    margins. A grid that hits a pole is handed to python-control, which
    returns ``inf`` there.
    """
    s = np.atleast_1d(np.asarray(s, dtype=complex))
    A, B, C, D = (np.asarray(m, dtype=float) for m in (sys.A, sys.B, sys.C, sys.D))
    if A.shape[0] < 2:
        return np.asarray(sys.horner(s), dtype=complex)
    shifted = s[:, None, None] * np.eye(A.shape[0]) - A
    try:
        x = np.linalg.solve(shifted, np.broadcast_to(B, (s.size,) + B.shape))
    except np.linalg.LinAlgError:
        return np.asarray(sys.horner(s), dtype=complex)
    return np.moveaxis(C @ x + D, 0, -1)


def feedthrough(tf) -> float:
    """``lim_{s->inf} G(s)`` (0 for a strictly proper ``G``; ``inf`` for an improper one)."""
    num, den = numerator(tf), denominator(tf)
    if len(num) > len(den):
        return math.inf
    return float(num[0] / den[0]) if len(num) == len(den) else 0.0


def make_tf(num, den, *, normalise: bool = True, **names) -> control.TransferFunction:
    """:func:`control.tf` from coefficient arrays (trailing zeros kept), with a monic denominator by default."""
    num = np.trim_zeros(np.asarray(num, dtype=float), "f")
    den = np.trim_zeros(np.asarray(den, dtype=float), "f")
    if normalise:
        num, den = num / den[0], den / den[0]
    return control.tf(num if num.size else [0.0], den, **names)


def tf_dict(tf) -> dict:
    """``{"num": [...], "den": [...]}``: JSON-safe coefficients, highest power first."""
    return {"num": [float(v) for v in numerator(tf)], "den": [float(v) for v in denominator(tf)]}
