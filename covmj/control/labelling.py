"""Collision onsets labelled after each control period: the paper's taxonomy class and covmj's cause.

The plant reports each onset with the world's state at its physics step (``covmj.contacts.Onset``); the
``Labeller`` turns them into ``taxonomy.LabelledEvent``s from the tick's plan (groups, cooperation, phase)
and from what the last time horizon of ticks knew (``causes.Diagnostics``). Nothing calls back into the
loop while the physics runs: the simulation hands the period over once it has ended.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from covmj.control import causes, taxonomy
from covmj.control.stack import TickPlan
from covmj.plant import Period, PlantState

__all__ = ["Labeller"]


class Labeller:
    """Label a run's collisions tick by tick; ``events`` holds every ``taxonomy.LabelledEvent`` so far."""

    def __init__(self, diagnostics: causes.Diagnostics) -> None:
        self.diagnostics = diagnostics
        self.events: list[taxonomy.LabelledEvent] = []

    def begin_tick(self, state: PlantState, plan: TickPlan) -> None:
        """Open the tick's diagnostics: the state at its start and what the stack planned."""
        positions = state.poses[:, :2]
        self.diagnostics.begin_tick(state.t, positions, state.velocities,
                                    causes.sensing_errors(positions, plan.estimates, plan.views), plan.v_safe,
                                    plan.outcome, ~plan.cooperates.non_reactive())

    def label(self, period: Period, plan: TickPlan) -> list[taxonomy.LabelledEvent]:
        """Label the period's onsets in order (each explained from the state at its step); return them."""
        d = self.diagnostics
        new = []
        for onset in period.onsets:
            d.track(onset.event.t, onset.positions)  # the deviation from the plan up to the onset
            why = d.explain(onset.event.agents, onset.positions, onset.velocities, plan.cooperates.matrix())
            new.append(taxonomy.label(onset.event, plan.groups, plan.cooperates, plan.phase, why.cause, why.as_dict()))
        if period.diverged is None:
            d.track(period.state.t, period.state.poses[:, :2])
        self.events.extend(new)
        return new

    def set_sensing_allowance(self, sensing: float) -> None:
        """From the next tick on, an estimate is to blame when off by more than ``sensing`` (m): the noise
        inflation of the radii changed with the noise."""
        d = self.diagnostics
        d.allowances = dataclasses.replace(d.allowances, sensing=np.full(d.n, float(sensing)))
