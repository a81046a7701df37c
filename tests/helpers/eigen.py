"""Eigenvalue lists compared as multisets, within a tolerance."""

from __future__ import annotations

import numpy as np


def _same_multiset(a: np.ndarray, b: np.ndarray, tol: float) -> bool:
    """Greedy matching of two eigenvalue lists (repeated roots of a defective matrix move by
    ~sqrt(eps), so sorting is not reliable)."""
    rest = list(b)
    for x in a:
        k = int(np.argmin([abs(x - y) for y in rest]))
        if abs(x - rest[k]) > tol:
            return False
        rest.pop(k)
    return not rest
