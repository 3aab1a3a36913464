"""Fewer trapped robots: two optional changes to the paper's ORCA inputs, each a scenario switch.

A robot evading a non-cooperative agent (it avoids the agent fully, α = 1, which does not avoid it) is
often pushed into its cooperative neighbours, which keep pulling toward their Voronoi centroids and take
only half of the avoidance (α = 0.5): the robot ends squeezed between them, the obstacle and the border,
LP2 infeasible (seed 515 of perturbation (vi)). The two switches of ``[avoidance]``:

- ``share_evasion``: a cooperative neighbour j of an evading robot i takes the larger share
  ``evasion_share`` of their pair's avoidance (α_ji = share, α_ij = 1 - share; the paper: 0.5 each), so
  the evader keeps room to get away. Both stay > 0: neither ignores the other.
- ``yield_in_lp3``: the cooperative neighbours within ``reach`` (the simulation passes four avoidance
  radii) of a robot whose ORCA solve needed LP3 last tick get no preferred velocity this tick (their
  coverage pull is relaxed): ORCA then only moves them out of its way.

Details and measurements: docs/algorithms.md, "Collision causes". Nothing here touches the physics.
"""

from __future__ import annotations

import numpy as np


def evading(cooperates: np.ndarray, parked: np.ndarray, positions: np.ndarray, neighbor_dist: float) -> np.ndarray:
    """(n,) bool: agents that avoid some non-cooperative, unparked agent within ``neighbor_dist``."""
    one_sided = cooperates & ~cooperates.T & ~parked[None, :]
    if not one_sided.any():
        return np.zeros(len(cooperates), dtype=bool)
    rows, cols = np.nonzero(one_sided)
    d = positions[rows] - positions[cols]
    near = np.hypot(d[:, 0], d[:, 1]) < neighbor_dist
    out = np.zeros(len(cooperates), dtype=bool)
    out[rows[near]] = True
    return out


def share_evasion(alpha: np.ndarray, cooperates: np.ndarray, evaders: np.ndarray, share: float) -> None:
    """In place: between a mutually cooperating evader i and non-evader j, α_ji = share, α_ij = 1 - share."""
    if not evaders.any():
        return
    mutual = cooperates & cooperates.T
    pairs = mutual & evaders[:, None] & ~evaders[None, :]  # [i, j]: i evades, j does not
    np.fill_diagonal(pairs, False)
    alpha[pairs] = 1.0 - share
    alpha[pairs.T] = share


def yielders(lp3: np.ndarray, cooperates: np.ndarray, positions: np.ndarray, reach: float) -> np.ndarray:
    """(n,) bool: the cooperating neighbours within ``reach`` (m) of agents that needed LP3 last tick (the
    LP3 robot itself keeps its pull, so that it still leaves a crowded place)."""
    out = np.zeros(len(lp3), dtype=bool)
    if not lp3.any():
        return out
    mutual = cooperates & cooperates.T
    for i in np.flatnonzero(lp3):
        d = positions - positions[i]
        near = mutual[i] & (np.hypot(d[:, 0], d[:, 1]) < reach)
        near[i] = False
        out |= near
    return out
