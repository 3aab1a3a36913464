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
from typing import Any, Mapping, Protocol, Sequence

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
    cause: str = "unexplained"  # one of covmj.control.causes.CAUSES
    evidence: Mapping[str, Any] | None = None  # what the cause was decided on (causes.Explanation.as_dict)

    @property
    def class_name(self) -> str:
        """The event's taxonomy class, one of ``CLASSES``."""
        return class_name(self.phase, self.relation, self.cooperative)

    def as_dict(self) -> dict[str, Any]:
        e = self.event
        out = {"t": round(float(e.t), 6), "agents": list(e.names), "kind": e.kind, "phase": self.phase,
               "relation": self.relation, "cooperative": self.cooperative, "depth_m": round(float(e.depth), 6),
               "cause": self.cause}
        if self.evidence is not None:
            out["evidence"] = dict(self.evidence)
        return out


RELATIONS = ("intragroup", "intergroup", "agent-wall")


def class_name(phase: int, relation: str, cooperative: bool) -> str:
    """``phase<k>/<relation>/cooperative|noncooperative``."""
    return f"phase{phase}/{relation}/{'cooperative' if cooperative else 'noncooperative'}"


#: Every taxonomy class, in a fixed order: phase (1, 2) x relation x cooperative (walls: noncooperative).
CLASSES: tuple[str, ...] = tuple(class_name(p, r, c) for p in (1, 2) for r in RELATIONS for c in (True, False)
                                 if not (r == "agent-wall" and c))


def label(event: Contact, groups: Sequence[str], cooperates: np.ndarray | Cooperation, phase: int,
          cause: str = "unexplained", evidence: Mapping[str, Any] | None = None) -> LabelledEvent:
    """Label ``event`` with the groups and the cooperation matrix of the tick it happened in, and its
    cause (``covmj.control.causes``) with the evidence for it."""
    i, j = event.agents
    if j < 0:  # the physics numbers walls below zero
        return LabelledEvent(event=event, phase=phase, relation="agent-wall", cooperative=False, cause=cause,
                             evidence=evidence)
    return LabelledEvent(event=event, phase=phase, relation=relation(groups[i], groups[j]),
                         cooperative=bool(cooperates[i, j] and cooperates[j, i]), cause=cause, evidence=evidence)


class Cooperation:
    """``cooperates[i, j]`` (i takes part in avoiding j) for n agents, stored as the blocks set to False.

    Every agent cooperates with every other until a behaviour removes cooperation with the (n, n)
    matrix's indexing, ``coop[rows, cols] = False`` (``rows``/``cols``: an index, an index array, ``:``,
    or ``np.ix_(rows, cols)``). A team where all cooperate then costs nothing per tick: no (n, n) array
    exists unless some block does (``matrix()``), and ``responsibility`` is then one number.
    """

    def __init__(self, n: int) -> None:
        self.n = int(n)
        self._blocks: list[tuple[np.ndarray | None, np.ndarray | None]] = []  # (rows, cols); None = all
        self._matrix: np.ndarray | None = None  # matrix(), made once after the last block (read-only)
        self._non_reactive: np.ndarray | None = None

    def _index(self, key: Any) -> np.ndarray | None:
        if isinstance(key, slice) and key == slice(None):
            return None
        return np.arange(self.n)[key].reshape(-1)

    def _pair(self, key: Any) -> tuple[np.ndarray | None, np.ndarray | None]:
        if not isinstance(key, tuple) or len(key) != 2:
            raise ValueError(f"cooperates: expected [rows, cols], got {key!r}")
        return self._index(key[0]), self._index(key[1])

    def __setitem__(self, key: Any, value: Any) -> None:
        if np.any(np.asarray(value)):
            raise ValueError("cooperates: behaviours can only remove cooperation (assign False)")
        self._blocks.append(self._pair(key))
        self._matrix = self._non_reactive = None

    def __getitem__(self, key: tuple[int, int]) -> bool:
        i, j = (int(k) for k in key)
        return not any((rows is None or i in rows) and (cols is None or j in cols) for rows, cols in self._blocks)

    @property
    def uniform(self) -> bool:
        """True when every agent cooperates with every other."""
        return not self._blocks

    def matrix(self) -> np.ndarray:
        """The (n, n) bool matrix (read-only: made once per set of blocks, a tick asks for it several times)."""
        if self._matrix is None:
            out = np.ones((self.n, self.n), dtype=bool)
            for rows, cols in self._blocks:
                out[(slice(None) if rows is None else rows[:, None]), (slice(None) if cols is None else cols)] = False
            out.flags.writeable = False
            self._matrix = out
        return self._matrix

    def non_reactive(self) -> np.ndarray:
        """(n,) bool: agents that cooperate with nobody (they follow their own velocity); read-only."""
        if self._non_reactive is None:
            out = np.zeros(self.n, dtype=bool) if self.uniform else ~self.matrix().any(axis=1)
            out.flags.writeable = False
            self._non_reactive = out
        return self._non_reactive


def responsibility(cooperates: np.ndarray | Cooperation, alpha_cooperative: float = 0.5,
                   alpha_noncooperative: float = 1.0) -> np.ndarray | float:
    """Return α (n, n) from the cooperation matrix; the diagonal is 0.

    A ``Cooperation`` in which all cooperate gives the number ``alpha_cooperative`` instead of a matrix
    (ORCA reads α_ij only for neighbours j != i, so the two agree).

    Args:
        cooperates: (n, n) bool, ``[i, j]`` true when i takes part in avoiding j, or a ``Cooperation``.
        alpha_cooperative: α_ij when both cooperate with each other (0.5 = reciprocal).
        alpha_noncooperative: α_ij when i cooperates with j but j not with i (1 = full).
    """
    if isinstance(cooperates, Cooperation):
        if cooperates.uniform:
            return float(alpha_cooperative)
        cooperates = cooperates.matrix()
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
