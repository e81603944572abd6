"""Contact segmentation off a grid: the neighbour graph of the taxels and its components.

On a grid, contacts are connected components of the thresholded image
(``scipy.ndimage.label``); for an arbitrary layout they are components of the neighbour graph
built here once per array and labelled per frame with whole-array union-find steps.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray
from scipy.spatial import cKDTree

from forcesense._validate import FloatArray
from forcesense.errors import GeometryError

__all__ = ["IntArray", "component_roots", "neighbour_edges"]

IntArray = NDArray[np.intp]
"""An array of taxel indices."""


def neighbour_edges(positions: FloatArray, distance: float | None) -> tuple[IntArray, float]:
    """The neighbour graph of an arbitrary layout: (2, m) edges ``i < j`` and the spacing [m].

    Args:
        positions: (n, 3) taxel centres [m].
        distance: taxels closer than this [m] are neighbours; ``None``: 1.5 × the median
            nearest-neighbour distance (the spacing).

    Raises:
        GeometryError: taxel positions coincide.
    """
    n = positions.shape[0]
    if n < 2:
        return np.empty((2, 0), np.intp), float(distance or 1.0)
    tree = cKDTree(positions)
    nn = tree.query(positions, k=2)[0][:, 1]
    spacing = float(np.median(nn))
    if spacing <= 0:
        raise GeometryError("taxel positions coincide", field="positions")
    radius = 1.5 * spacing if distance is None else distance
    pairs = tree.query_pairs(radius, output_type="ndarray").astype(np.intp)
    return np.ascontiguousarray(pairs.reshape(-1, 2).T), spacing


def component_roots(n: int, ea: IntArray, eb: IntArray) -> IntArray:
    """Component of each of ``n`` nodes joined by edges ``(ea, eb)``: its smallest node index.

    Union-find in whole-array steps: hook the larger of the two roots of every edge onto the
    smaller, then jump pointers until every node points at its root; repeat until no edge
    joins two roots. A handful of rounds for contact-sized blobs.
    """
    roots = np.arange(n)
    while True:
        ru, rv = roots[ea], roots[eb]
        differ = ru != rv
        if not differ.any():
            return roots
        ru, rv = ru[differ], rv[differ]
        np.minimum.at(roots, np.maximum(ru, rv), np.minimum(ru, rv))
        while True:
            jumped = roots[roots]
            if np.array_equal(jumped, roots):
                break
            roots = jumped
