"""Seeded random initial poses: uniform in an area with a minimum separation (pure numpy).

Random sequential placement jams at about 54.7 % of the plane covered by the discs of
diameter min_separation (2D random sequential adsorption): past that it can never finish, so
``capacity`` bounds what a config may ask for before anything is drawn.
"""

from __future__ import annotations

import math

import numpy as np

JAMMING = 0.547
MAX_DRAWS = 200_000
MAX_MISSES = 10_000  # consecutive rejections: the free area left is under 1/10 000 of the draw area; give up


def capacity(area, separation: float) -> float:
    """About how many robots random placement fits in area (xmin, xmax, ymin, ymax)."""
    x0, x1, y0, y1 = area
    return JAMMING * (x1 - x0 + separation) * (y1 - y0 + separation) / (math.pi * separation * separation / 4)


def draw(area, separation: float, heading, n: int, seed: int) -> tuple[np.ndarray, np.ndarray] | None:
    """(positions (n, 2), headings (n,)) by rejection sampling, or None if MAX_DRAWS did not
    place them all or MAX_MISSES draws in a row found no room."""
    rng = np.random.default_rng(seed)
    x0, x1, y0, y1 = area
    pts = np.empty((n, 2))
    m = 0
    s2 = separation ** 2
    misses = 0
    for _ in range(MAX_DRAWS):
        p = rng.uniform([x0, y0], [x1, y1])
        if m == 0 or np.min(np.sum((pts[:m] - p) ** 2, axis=1)) >= s2:
            pts[m] = p
            m += 1
            misses = 0
            if m == n:
                break
        else:
            misses += 1
            if misses > MAX_MISSES:  # jammed short of n (the same draws as before, up to here)
                return None
    else:
        return None
    return pts, rng.uniform(heading[0], heading[1], size=n)


def first_overlap(points, distance: float) -> tuple[int, int, float] | None:
    """The first pair (i, j, their distance) of points closer than distance, or None."""
    pts = np.asarray(points, float).reshape(-1, 2)
    if distance <= 0 or len(pts) < 2:
        return None
    d = np.hypot(*(pts[:, None, :] - pts[None, :, :]).transpose(2, 0, 1))
    i, j = np.triu_indices(len(pts), 1)
    close = np.flatnonzero(d[i, j] < distance)
    if not len(close):
        return None
    k = close[0]
    return int(i[k]), int(j[k]), float(d[i[k], j[k]])
