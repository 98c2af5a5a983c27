"""The report's statistics: two-sided Mann-Whitney U on final values and pointwise along curves.

As in the paper: two-sided Mann-Whitney U (scipy), pointwise along the curve (alpha 0.01, no
family-wise correction) and on the final values; ``median [Q1, Q3]`` for the tables' cells.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.stats import mannwhitneyu

ALPHA = 0.01


def mann_whitney(a: list[float], b: list[float]) -> float:
    """Two-sided Mann-Whitney p-value; NaN when either sample is too small or all equal."""
    a = [x for x in a if math.isfinite(x)]
    b = [x for x in b if math.isfinite(x)]
    if len(a) < 2 or len(b) < 2:
        return math.nan
    if len(set(a) | set(b)) == 1:
        return 1.0
    return float(mannwhitneyu(a, b, alternative="two-sided").pvalue)


def smallest_p(n: int, m: int) -> float:
    """The smallest two-sided p that Mann-Whitney's exact test can give ``n`` values against
    ``m``: the p of two samples wholly apart, from scipy's exact null distribution (2 against
    2: 2 of the C(4, 2) = 6 orderings are as extreme, p = 1/3)."""
    if n < 1 or m < 1:
        raise ValueError(f"samples of {n} and {m} values: each needs at least one")
    return float(mannwhitneyu(np.arange(n), np.arange(n, n + m), alternative="two-sided",
                              method="exact").pvalue)


def seeds_for(alpha: float) -> int:
    """The fewest seeds per arm (equal arms) whose exact test can give p < ``alpha``."""
    if not 0.0 < alpha < 1.0:
        raise ValueError(f"alpha must be in (0, 1), got {alpha}")
    n = 1
    while smallest_p(n, n) >= alpha:
        n += 1
    return n


def median_iqr(values: list[float], fmt: str = ".4g") -> str:
    """``median [Q1, Q3]`` of the finite values (``n/a`` when there are none)."""
    v = [x for x in values if math.isfinite(x)]
    if not v:
        return "n/a"
    q1, med, q3 = np.percentile(v, [25, 50, 75])
    return f"{med:{fmt}} [{q1:{fmt}}, {q3:{fmt}}]"


def pointwise_pvalues(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Two-sided Mann-Whitney p-value at every column of two (runs x points) matrices."""
    if a.shape[1] != b.shape[1]:
        raise ValueError(f"different grids: {a.shape[1]} and {b.shape[1]} points")
    out = np.full(a.shape[1], math.nan)
    if a.shape[0] < 2 or b.shape[0] < 2:
        return out
    # One scipy call per kind of column rather than one per column (an attainment plot has
    # hundreds): scipy picks its exact or asymptotic method once per call, from the sample
    # sizes and whether *any* column has ties, so columns with and without ties go in separate
    # calls and each gets the method ``mann_whitney`` would pick for it alone.
    both = np.vstack([a, b])
    finite = np.isfinite(both).all(axis=0)
    ordered = np.sort(both, axis=0)
    equal_neighbours = ordered[1:] == ordered[:-1]
    constant = equal_neighbours.all(axis=0)
    tied = equal_neighbours.any(axis=0)
    for cols in (finite & ~tied, finite & tied & ~constant):
        if cols.any():
            out[cols] = mannwhitneyu(a[:, cols], b[:, cols], alternative="two-sided",
                                     axis=0).pvalue
    out[finite & constant] = 1.0
    for j in np.flatnonzero(~finite):  # runs without a value at a point drop out there
        out[j] = mann_whitney(list(a[:, j]), list(b[:, j]))
    return out


def median_curve(curves: list[np.ndarray]) -> np.ndarray:
    """Median over runs, defined where every run has a value (NaN elsewhere)."""
    m = np.array(curves, dtype=float)
    out = np.full(m.shape[1], np.nan)
    ok = np.isfinite(m).all(axis=0)
    if ok.any():
        out[ok] = np.median(m[:, ok], axis=0)
    return out
