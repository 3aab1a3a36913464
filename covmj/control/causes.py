"""Why a collision happened: a cause for every onset, from what the stack knew in the last time horizon.

The simulation fills a ``Diagnostics`` ring buffer once per control tick (cheap: a few numbers per agent)
and asks ``Diagnostics.explain`` at each collision onset. The rules are checked over the last
``ceil(τ / ctrl_dt)`` ticks (τ = ``avoidance.time_horizon``). Without avoidance the cause is
``no-avoidance``; otherwise it is whichever of ``infeasible``, ``sensing``, ``tracking`` went wrong first
in the window (ties: the one that held on more ticks, then that order), else ``noncooperative``, else
``unexplained``:

=================  ============================================================================================
cause              rule (agents a, b of the pair; a wall contact has one agent)
=================  ============================================================================================
no-avoidance       the run has avoidance off: preferred velocities went straight to tracking
infeasible         LP2 was infeasible for a or b on some tick of the window (LP3 ran), or their hard lines
                   (velocity polygon, border) conflicted
sensing            an estimate of a or b (any observer's) was off by more than the radius' noise inflation
tracking           a or b left the holonomic plan by more than its allowance: ε (``tracking_error``, for
                   differential drives in nonholonomic mode) plus ``safety_margin``; the deviation of a tick
                   is ``|p(t) - (p(t0) + v_safe(t0) (t - t0))|``, p(t0) the pose at the tick's start.
                   Against a wall both limits are the border margin (the border radius has no ε, noise
                   or safety margin)
noncooperative     a ignores b (α_ab = 0) and drove into it (closing speed > ``CLOSING_SPEED``), and b could
                   not have been expected to avoid it: b ignores a too, or a's velocity changed by more than
                   ``VELOCITY_CHANGE`` in the window (ORCA assumes it constant), or a came within b's
                   neighbour distance less than the window before (b had less than τ of warning);
                   for a wall contact: a does not react to anything (an obstacle)
unexplained        none of these: a defect of covmj's, to be fixed
=================  ============================================================================================

Agents that do not react (obstacles) are left out of the LP and tracking rules: their ORCA result is
overridden by their own velocity. The rules and thresholds are documented in docs/algorithms.md,
"Collision causes". Nothing here touches the physics: the simulation hands in arrays.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

#: Every cause, in the order of precedence in which ``explain`` reports the first that holds.
CAUSES: tuple[str, ...] = ("no-avoidance", "infeasible", "sensing", "tracking", "noncooperative", "unexplained")

#: m/s: a non-cooperative agent "drove into" the other when it closed in faster than this.
CLOSING_SPEED = 0.005
#: m/s: a velocity change larger than this breaks ORCA's constant-velocity assumption about an agent.
VELOCITY_CHANGE = 0.01


@dataclass(frozen=True)
class Allowances:
    """What the avoidance radii were enlarged by, per agent (m): the limits the rules compare against.

    ``tracking`` = ε + safety margin, ``sensing`` = the noise inflation (0 when the radii are not inflated);
    against a wall the border radius carries neither: ``wall`` = the border margin (>= 0) is all there is.
    """

    tracking: np.ndarray
    sensing: np.ndarray
    neighbor_dist: float
    wall: float = 0.0


@dataclass(frozen=True)
class Explanation:
    """The cause of one collision and the evidence it was decided on.

    ``holds`` lists every rule that held (``cause`` is its first); ``lp3_ticks`` / ``max_tracking_m`` /
    ``max_sensing_m`` are per agent of the pair over the window, ``window_s`` its length.
    """

    cause: str
    holds: tuple[str, ...]
    window_s: float
    lp3_ticks: tuple[int, ...]
    max_tracking_m: tuple[float, ...]
    max_sensing_m: tuple[float, ...]

    def as_dict(self) -> dict[str, Any]:
        return {"holds": list(self.holds), "window_s": round(self.window_s, 6), "lp3_ticks": list(self.lp3_ticks),
                "max_tracking_m": [round(x, 6) for x in self.max_tracking_m],
                "max_sensing_m": [round(x, 6) for x in self.max_sensing_m]}


class Diagnostics:
    """Per-agent flags of the last ``ticks`` control ticks, and the cause of a collision from them.

    Args:
        n: number of agents.
        ticks: window length in control ticks (``ceil(τ / ctrl_dt)``), >= 1.
        ctrl_dt: control period (s).
        allowances: the per-agent limits of the tracking and sensing rules.
        avoidance: False for a run without collision avoidance (every onset is ``no-avoidance``).
    """

    def __init__(self, n: int, ticks: int, ctrl_dt: float, allowances: Allowances, avoidance: bool = True) -> None:
        if isinstance(ticks, bool) or not isinstance(ticks, (int, np.integer)) or ticks < 1:
            raise ValueError(f"ticks: expected an integer >= 1, got {ticks!r}")
        if not (isinstance(ctrl_dt, (int, float)) and math.isfinite(ctrl_dt) and ctrl_dt > 0):
            raise ValueError(f"ctrl_dt: expected a number > 0 s, got {ctrl_dt!r}")
        for name in ("tracking", "sensing"):
            value = np.asarray(getattr(allowances, name), dtype=float)
            if value.shape != (n,) or not np.all(value >= 0):
                raise ValueError(f"allowances.{name}: expected ({n},) values >= 0, got {value!r}")
        self.n, self.ticks, self.ctrl_dt = int(n), int(ticks), float(ctrl_dt)
        self.allowances = allowances
        self.avoidance = bool(avoidance)
        w = self.ticks
        self.outcome = np.zeros((w, n), dtype=np.int8)  # ORCA's LP outcome (0: LP2 solved)
        self.tracking = np.zeros((w, n))  # largest deviation from the tick's holonomic plan (m)
        self.sensing = np.zeros((w, n))  # largest estimate error of the agent (m)
        self.positions = np.zeros((w, n, 2))  # true positions at the tick's start
        self.velocities = np.zeros((w, n, 2))  # true velocities at the tick's start
        self.filled = 0  # ticks recorded so far (saturates at the window)
        self.slot = -1  # the slot of the current tick
        self._start = np.zeros((n, 2))
        self._plan = np.zeros((n, 2))
        self._t0 = 0.0
        self._reacts = np.ones(n, dtype=bool)

    def begin_tick(self, t: float, positions: np.ndarray, velocities: np.ndarray, sensing_error: np.ndarray,
                   v_safe: np.ndarray, outcome: np.ndarray | None, reacts: np.ndarray) -> None:
        """Open a tick's slot: poses at its start, the velocities planned, ORCA's outcome (None: not run).

        ``sensing_error`` (n,) is the largest error of any estimate of each agent; ``reacts`` (n,) is false
        for agents whose velocity ORCA's was overridden by their own (obstacles).
        """
        self.slot = (self.slot + 1) % self.ticks
        self.filled = min(self.filled + 1, self.ticks)
        s = self.slot
        self.outcome[s] = 0 if outcome is None else np.where(reacts, outcome, 0)
        self.tracking[s] = 0.0
        self.sensing[s] = sensing_error
        self.positions[s] = positions
        self.velocities[s] = velocities
        self._start[:] = positions
        self._plan[:] = v_safe
        self._t0 = float(t)
        self._reacts = reacts

    def track(self, t: float, positions: np.ndarray) -> None:
        """Record the deviation from the tick's holonomic plan at time ``t`` (call at the tick's end, and
        before ``explain`` at an onset)."""
        if self.slot < 0:
            return
        d = positions - (self._start + self._plan * (t - self._t0))
        dev = np.where(self._reacts, np.hypot(d[:, 0], d[:, 1]), 0.0)
        np.maximum(self.tracking[self.slot], dev, out=self.tracking[self.slot])

    def _window(self) -> np.ndarray:
        """Slots of the window, oldest first."""
        return (self.slot - np.arange(self.filled)[::-1]) % self.ticks

    def explain(self, agents: tuple[int, int], positions: np.ndarray, velocities: np.ndarray,
                cooperates: np.ndarray) -> Explanation:
        """The cause of an onset between ``agents`` (i, j), j < 0 for a wall, from the window and the state
        at the onset (true ``positions`` and ``velocities`` (n, 2), the tick's ``cooperates`` (n, n))."""
        i, j = agents
        pair = (i,) if j < 0 else (i, j)
        idx = list(pair)
        slots = self._window()
        lp3 = (self.outcome[slots][:, idx] > 0).sum(axis=0) if len(slots) else np.zeros(len(idx), int)
        track = self.tracking[slots][:, idx].max(axis=0) if len(slots) else np.zeros(len(idx))
        sense = self.sensing[slots][:, idx].max(axis=0) if len(slots) else np.zeros(len(idx))
        # The first tick (oldest = 0) at which each of the stack's own mechanisms went wrong, if it did.
        allow = self.allowances
        sensing_limit = allow.sensing[idx] if j >= 0 else np.full(1, allow.wall)
        tracking_limit = allow.tracking[idx] if j >= 0 else np.full(1, allow.wall)
        flags = {"infeasible": self.outcome[slots][:, idx] > 0,
                 "sensing": self.sensing[slots][:, idx] > sensing_limit + 1e-12,
                 "tracking": self.tracking[slots][:, idx] > tracking_limit}
        first = {c: _first(f) for c, f in flags.items()}
        ticks = {c: int(f.any(axis=1).sum()) for c, f in flags.items()}
        holds = {c for c, k in first.items() if k is not None}
        if not self.avoidance:
            holds.add("no-avoidance")
        if self._noncooperative(i, j, slots, positions, velocities, cooperates):
            holds.add("noncooperative")
        ordered = tuple(c for c in CAUSES if c in holds)
        if not self.avoidance:
            cause = "no-avoidance"
        elif any(k is not None for k in first.values()):
            # What went wrong first; one often follows from another (bad estimates or a jerk off the plan
            # make LP2 infeasible, LP3's jumps leave the plan), so the earliest is the cause. Ties (e.g. both
            # already at the window's start): the one that held on more ticks, then CAUSES order.
            cause = min((k, -ticks[c], CAUSES.index(c), c) for c, k in first.items() if k is not None)[3]
        else:
            cause = "noncooperative" if "noncooperative" in holds else "unexplained"
        return Explanation(cause=cause, holds=ordered,
                           window_s=len(slots) * self.ctrl_dt, lp3_ticks=tuple(int(x) for x in lp3),
                           max_tracking_m=tuple(float(x) for x in track), max_sensing_m=tuple(float(x) for x in sense))

    def _noncooperative(self, i: int, j: int, slots: np.ndarray, positions: np.ndarray, velocities: np.ndarray,
                        cooperates: np.ndarray) -> bool:
        if j < 0:  # a wall: only an agent that reacts to nothing drives into it unopposed
            return not bool(cooperates[i].any())
        return self._drove_into(i, j, slots, positions, velocities, cooperates) or \
            self._drove_into(j, i, slots, positions, velocities, cooperates)

    def _drove_into(self, a: int, b: int, slots: np.ndarray, positions: np.ndarray, velocities: np.ndarray,
                    cooperates: np.ndarray) -> bool:
        """a ignores b, closed in on it, and b had no fair chance to avoid it (see the module docstring)."""
        if cooperates[a, b]:
            return False
        gap = positions[b] - positions[a]
        dist = math.hypot(gap[0], gap[1])
        if dist == 0.0 or float(velocities[a] @ gap) / dist <= CLOSING_SPEED:
            return False
        if not cooperates[b, a]:
            return True
        if len(slots) == 0:
            return True
        change = np.hypot(*(self.velocities[slots, a] - velocities[a]).T)
        if float(change.max()) > VELOCITY_CHANGE:
            return True
        rel = self.positions[slots, b] - self.positions[slots, a]
        in_range = np.hypot(rel[:, 0], rel[:, 1]) < self.allowances.neighbor_dist
        return len(slots) < self.ticks or not bool(in_range.all())


def _first(flags: np.ndarray) -> int | None:
    """Index of the first row (tick) of ``flags`` (ticks, agents) with a true entry; None if none."""
    rows = np.flatnonzero(flags.any(axis=1)) if flags.size else ()
    return int(rows[0]) if len(rows) else None


def window_ticks(time_horizon: float, ctrl_dt: float) -> int:
    """Control ticks in one time horizon (at least 1)."""
    return max(1, int(math.ceil(time_horizon / ctrl_dt - 1e-9)))


def sensing_errors(positions: np.ndarray, estimates: np.ndarray, views: np.ndarray | None) -> np.ndarray:
    """The largest error (m) of any estimate of each agent: the shared one, or every observer's view."""
    d = estimates - positions
    err = np.hypot(d[:, 0], d[:, 1])
    if views is not None:
        dv = views - positions[None, :, :]
        err = np.maximum(err, np.hypot(dv[..., 0], dv[..., 1]).max(axis=0))
    return err


def diagnostics_for(radii: Any, neighbor_dist: float, time_horizon: float, ctrl_dt: float,
                    enabled: bool) -> Diagnostics:
    """The ``Diagnostics`` of a run from what its avoidance radii are made of (``covmj.control.avoidance.Radii``):
    the tracking allowance ε + safety margin, the noise inflation, the border margin against walls."""
    n = len(radii.footprint)
    allowances = Allowances(tracking=radii.tracking_allowance, sensing=np.full(n, radii.sensing),
                            neighbor_dist=float(neighbor_dist), wall=max(float(radii.border_margin), 0.0))
    return Diagnostics(n, window_ticks(time_horizon, ctrl_dt), ctrl_dt, allowances, avoidance=enabled)
