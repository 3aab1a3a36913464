"""The paper's taxonomy of collision scenarios, as data: responsibilities and event labels.

- **cooperative**: ``cooperates[i, j]`` says that i takes part in avoiding j.
- **responsibility** α_ij (paper Assumption 4): 0.5 between two cooperating agents, 1 toward an agent
  that does not cooperate with i (i avoids it fully), 0 when i itself does not cooperate with j (i
  ignores j: no ORCA half-plane at all).
- **phase**: 1 during deployment (before the coverage team first converges), 2 after.
- **relation**: ``intragroup`` when both agents belong to the same team at that moment, else
  ``intergroup`` (an on-off member away from its team is external to it); ``agent-wall`` for a wall.

- **class**: ``phase<k>/<relation>/cooperative|noncooperative``, e.g. ``phase1/intragroup/cooperative``;
  ``CLASSES`` lists every class a labelled event can have (a wall never cooperates).

``label`` turns a physical collision (any object with ``t``, ``agents``, ``names``, ``kind``, ``depth``, such
as ``covmj.physics.collisions.CollisionEvent``) into a ``LabelledEvent``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Protocol, Sequence

import numpy as np


class Contact(Protocol):
    """A collision as the physics reports it: ``agents`` is (i, j), j negative for a wall."""

    t: float
    agents: tuple[int, int]
    names: tuple[str, str]
    kind: str
    depth: float


@dataclass(frozen=True)
class LabelledEvent:
    """A collision with the paper's taxonomy: coverage phase, relation, cooperativeness."""

    event: Contact
    phase: int
    relation: str  # "intragroup", "intergroup" or "agent-wall"
    cooperative: bool

    @property
    def class_name(self) -> str:
        """The event's taxonomy class, one of ``CLASSES``."""
        return class_name(self.phase, self.relation, self.cooperative)

    def as_dict(self) -> dict[str, Any]:
        e = self.event
        return {"t": round(float(e.t), 6), "agents": list(e.names), "kind": e.kind, "phase": self.phase,
                "relation": self.relation, "cooperative": self.cooperative, "depth_m": round(float(e.depth), 6)}


RELATIONS = ("intragroup", "intergroup", "agent-wall")


def class_name(phase: int, relation: str, cooperative: bool) -> str:
    """``phase<k>/<relation>/cooperative|noncooperative``."""
    return f"phase{phase}/{relation}/{'cooperative' if cooperative else 'noncooperative'}"


#: Every taxonomy class, in a fixed order: phase (1, 2) x relation x cooperative (walls: noncooperative).
CLASSES: tuple[str, ...] = tuple(class_name(p, r, c) for p in (1, 2) for r in RELATIONS for c in (True, False)
                                 if not (r == "agent-wall" and c))


def label(event: Contact, groups: Sequence[str], cooperates: np.ndarray, phase: int) -> LabelledEvent:
    """Label ``event`` with the groups and the cooperation matrix of the tick it happened in."""
    i, j = event.agents
    if j < 0:  # the physics numbers walls below zero
        return LabelledEvent(event=event, phase=phase, relation="agent-wall", cooperative=False)
    return LabelledEvent(event=event, phase=phase, relation=relation(groups[i], groups[j]),
                         cooperative=bool(cooperates[i, j] and cooperates[j, i]))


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
