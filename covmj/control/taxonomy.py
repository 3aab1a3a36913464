"""The paper's taxonomy of collision scenarios, as data: responsibilities and event labels.

- **cooperative**: ``cooperates[i, j]`` says that i takes part in avoiding j.
- **responsibility** α_ij (paper Assumption 4): 0.5 between two cooperating agents, 1 toward an agent
  that does not cooperate with i (i avoids it fully), 0 when i itself does not cooperate with j (i
  ignores j: no ORCA half-plane at all).
- **phase**: 1 during deployment (before the coverage team first converges), 2 after.
- **relation**: ``intragroup`` when both agents belong to the same team at that moment, else
  ``intergroup`` (an on-off member away from its team is external to it).
"""

from __future__ import annotations

import numpy as np


def responsibility(cooperates: np.ndarray, alpha_cooperative: float = 0.5,
                   alpha_noncooperative: float = 1.0) -> np.ndarray:
    """Return α (n, n) from the cooperation matrix; the diagonal is 0.

    Args:
        cooperates: (n, n) bool, ``[i, j]`` true when i takes part in avoiding j.
        alpha_cooperative: α_ij when both cooperate with each other (0.5 = reciprocal).
        alpha_noncooperative: α_ij when i cooperates with j but j not with i (1 = full).
    """
    cooperates = np.asarray(cooperates, dtype=bool)
    if cooperates.ndim != 2 or cooperates.shape[0] != cooperates.shape[1]:
        raise ValueError(f"cooperates: expected a square (n, n) matrix, got shape {cooperates.shape}")
    mutual = cooperates & cooperates.T
    alpha = np.where(mutual, alpha_cooperative, np.where(cooperates, alpha_noncooperative, 0.0))
    np.fill_diagonal(alpha, 0.0)
    return alpha


def relation(group_i: str, group_j: str) -> str:
    """Return ``intragroup`` for agents of one group, ``intergroup`` otherwise."""
    return "intragroup" if group_i == group_j else "intergroup"
