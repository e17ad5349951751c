"""Weights that turn equally spaced past samples of a signal into input values for a step.

A signal sampled at times ``t_k + s_j*h`` (offsets ``s_j`` in steps) is replaced by the
polynomial through those samples. Its value and derivatives at the step start ``t_k``, or
its value at the step midpoint, are then fixed linear combinations of the samples.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np


def _monomial_coefficients(offsets: Sequence[float]) -> np.ndarray:
    """Matrix C with p(theta) = sum_i theta**i * (C @ samples)[i] for theta in steps."""
    vandermonde = np.vander(np.asarray(offsets, dtype=float), increasing=True)
    return np.linalg.inv(vandermonde)


def start_derivative_weights(offsets: Sequence[float], terms: int, step_size: float) -> np.ndarray:
    """Weights (terms, len(offsets)): row d gives the d-th time derivative at t_k (unit/s**d).

    Rows beyond the polynomial degree ``len(offsets) - 1`` are zero.
    """
    coefficients = _monomial_coefficients(offsets)
    weights = np.zeros((terms, len(offsets)))
    for order in range(min(terms, len(offsets))):
        weights[order] = math.factorial(order) * coefficients[order] / step_size**order
    return weights


def midpoint_weights(offsets: Sequence[float]) -> np.ndarray:
    """Weights (1, len(offsets)) giving the polynomial's value at t_k + h/2."""
    coefficients = _monomial_coefficients(offsets)
    powers = 0.5 ** np.arange(len(offsets))
    return (powers @ coefficients)[np.newaxis, :]
