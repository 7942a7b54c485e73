"""Sensing graphs: who each robot's camera sees at an instant (pure numpy).

Robot i sees robot j when j is within ``range`` of i, within the field of view ``fov``
centred on i's heading (|beta_ij| <= fov / 2, with beta_ij the bearing of eq. (19)), and, with
occlusion on, not hidden behind a nearer robot k: j is hidden when l_ik < l_ij and the
bearing of j lies within k's angular half-width asin(body_radius / l_ik) as seen from i.
The result is a directed adjacency A[i, j] = 1 if i sees j (i may see j while j does not see
i), evaluated anew at every tick: a switching graph. The paper's laws sum over the rows of
A, so the same law functions run on it unchanged. ``range`` inf and ``fov`` 2 pi give the
complete graph.
"""

from __future__ import annotations

import math

import numpy as np


def visible(xy, theta, sense_range=math.inf, fov=2 * math.pi, body_radius: float | None = None) -> np.ndarray:
    """Directed visibility (..., n, n) as floats 0/1 (diagonal 0).

    xy (..., n, 2) [m], theta (..., n) [rad]; sense_range [m] and fov [rad] are scalars or
    broadcast against (..., n, n) (a batch: shape (B, 1, 1)); body_radius [m] turns occlusion on.
    """
    xy = np.asarray(xy, float)
    theta = np.asarray(theta, float)
    r = xy[..., None, :, :] - xy[..., :, None, :]  # r[i, j] = p_j - p_i
    dist = np.hypot(r[..., 0], r[..., 1])
    n = theta.shape[-1]
    sees = ~np.eye(n, dtype=bool) & (dist <= sense_range)
    # a full circle needs no bearing at all (and no rounding at the seam)
    if np.any(np.asarray(fov) < 2 * math.pi):
        bearing = np.angle(np.exp(1j * (np.arctan2(r[..., 1], r[..., 0]) - theta[..., :, None])))
        sees &= (np.abs(bearing) <= 0.5 * np.asarray(fov)) | (np.asarray(fov) >= 2 * math.pi)
    if body_radius is not None and n > 2:
        sees &= ~occluded(r, dist, body_radius)
    return sees.astype(float)


def occluded(r, dist, body_radius: float) -> np.ndarray:
    """hidden[..., i, j]: some robot k != i, j is nearer to i than j is and covers j's
    bearing from i (within asin(body_radius / l_ik)). r, dist as in visible()."""
    ang = np.arctan2(r[..., 1], r[..., 0])  # (..., i, j) world bearing of j from i
    n = dist.shape[-1]
    with np.errstate(divide="ignore", invalid="ignore"):
        half = np.arcsin(np.minimum(1.0, body_radius / dist))  # (..., i, k) half-width of k from i
    # sep[..., i, j, k] = angle between j and k as seen from i
    sep = np.abs(np.angle(np.exp(1j * (ang[..., :, :, None] - ang[..., :, None, :]))))
    nearer = dist[..., :, None, :] < dist[..., :, :, None]  # l_ik < l_ij
    covers = nearer & (sep < half[..., :, None, :])
    eye = np.eye(n, dtype=bool)
    covers &= ~eye[:, None, :] & ~eye[None, :, :]  # k is neither i nor j
    return covers.any(axis=-1)


def switches(previous, current) -> int | np.ndarray:
    """Directed edges that appeared or vanished between two adjacencies (per experiment)."""
    return np.sum(np.asarray(previous) != np.asarray(current), axis=(-2, -1))


def seen_by(sensing, adjacency, xy, theta) -> np.ndarray:
    """The adjacency in force at one instant: ``adjacency`` itself with no sensing, else the
    part of it the cameras see (``sensing``: a fleet.config.Sensing). What the tracker sends,
    the viewer draws and the plots show; fleet sim evaluates the same (batched, Params)."""
    if sensing is None:
        return np.asarray(adjacency, float)
    return adjacency * visible(xy, theta, sensing.sense_range(), sensing.fov(),
                               sensing.body_radius if sensing.occlusion else None)


def edge_list(a) -> list[tuple[int, int]]:
    """The directed edges (i, j), i sees j, of an adjacency."""
    return [(int(i), int(j)) for i, j in zip(*np.nonzero(np.asarray(a)))]
