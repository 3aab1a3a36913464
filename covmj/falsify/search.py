"""The search: candidates as runs on a backend, cached by content, chosen by CMA-ES or at random.

Every candidate is a real run (``covmj.experiments.worker.execute`` on the pool or on Ray). A finished run is
stored as ``DIR/candidates/<id>.json`` (its task and summary, written atomically), where ``<id>`` hashes all
that the run depends on (the scenario file's bytes, case, plant, overrides, seed). The methods are
deterministic given ``--seed`` and the values they are told, so the same command again replays the search from
the stored runs and runs only what is missing: an interrupted search resumes to the identical result.

``random`` evaluates ``budget`` points drawn uniformly from the unit cube. ``cmaes`` evaluates the first quarter
of those same points (paired with the random search of the same seed), then runs CMA-ES (``cmaes.CMA``) on the
obstacle schedule from the best of them: its mean starts there with a small step size (``SIGMA`` of every range:
it refines the closest encounter found rather than searching anew), the noise level and the start seed stay the
start's (they act on every tick, and seeds are categories: a neighbouring seed is an unrelated start). After
``PATIENCE`` generations without a better run of its own it restarts from the next best warm-up point. A space
without a schedule to refine (recharging: a noise level and a seed) gets the rest of the random points.
"""

from __future__ import annotations

import hashlib
import itertools
import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Sequence

import numpy as np

from covmj import atomic
from covmj.falsify.space import Candidate, Space

OBJECTIVES = ("clearance", "collisions", "cost")
METHODS = ("cmaes", "random")
WARM_FRACTION = 0.25  # of the budget: uniform points before CMA-ES starts from the best of them
SIGMA = 0.01  # CMA-ES's initial step size, as a fraction of every coordinate's range (why: docs/falsify.md)
PATIENCE = 3  # generations without a better run of its own before CMA-ES restarts from the next warm-up point
PENALTY = 1e9  # the value of a run that failed (minimised: never the best)
CANDIDATES = "candidates"


def value(objective: str, summary: dict[str, Any] | None) -> float:
    """What the search minimises for ``objective``: the minimum clearance (m); minus the collision onsets, a
    run closer to contact first among equal counts; minus the final coverage cost H."""
    if summary is None:
        return PENALTY
    clearance = summary.get("min_clearance_m")
    clearance = PENALTY if clearance is None else float(clearance)
    if objective == "clearance":
        return clearance
    if objective == "collisions":
        return -float(summary["collisions"]["total"]) + 0.5 * math.tanh(clearance / 0.05)
    cost = summary.get("coverage_cost_final")
    return PENALTY if cost is None else -float(cost)


@dataclass
class Evaluation:
    """One candidate run as the search saw it."""

    index: int  # 0 ... budget - 1, in the order the search asked for them
    phase: str  # "random", "warm-up" or "cmaes g<k>"; "confirm" for the MuJoCo re-runs
    candidate: Candidate
    id: str
    physics: str
    value: float = PENALTY
    summary: dict[str, Any] | None = None
    error: str | None = None
    task_cpu_s: float = 0.0

    def figures(self) -> dict[str, Any]:
        """The run's headline figures (for tables and the report)."""
        s = self.summary or {}
        col = s.get("collisions", {})
        return {"min_clearance_m": s.get("min_clearance_m"), "collisions": col.get("total"),
                "by_cause": {k: v for k, v in col.get("by_cause", {}).items() if v},
                "by_kind": {k: v for k, v in col.get("by_kind", {}).items() if v},
                "coverage_cost_final": s.get("coverage_cost_final"),
                "coverage_ratio_final": s.get("coverage_ratio_final")}


@dataclass
class Runs:
    """Candidates -> runs: the stored ones read back, the others run on ``backend`` and stored as they end."""

    out: Path
    backend: Any  # covmj.experiments.backends.PoolBackend | RayBackend, entered
    scenario: str  # absolute path
    case: str | None
    fingerprint: str  # covmj.experiments.tasks.fingerprint of the scenario file
    objective: str
    done: Callable[[Evaluation], None] = lambda e: None  # called for every evaluation as it is known
    ran: int = 0  # runs this call ran (not read back)
    failed: int = 0
    cpu_s: float = 0.0

    def task(self, candidate: Candidate, physics: str) -> dict[str, Any]:
        """The sweep task of ``candidate`` under ``physics`` (what ``worker.execute`` runs)."""
        overrides = {**candidate.overrides(), "physics": {"plant": physics}}
        key = json.dumps([self.fingerprint, self.case, overrides, candidate.seed], sort_keys=True)
        run_id = hashlib.sha256(key.encode()).hexdigest()[:16]
        return {"id": run_id, "scenario": self.scenario, "name": Path(self.scenario).stem, "case": self.case,
                "preset": "covmj", "avoidance": None, "params": {}, "seed": candidate.seed, "duration": None,
                "overrides": overrides, "fingerprint": self.fingerprint}

    def evaluate(self, candidates: Sequence[Candidate], phases: Sequence[str], start: int,
                 physics: str) -> list[Evaluation]:
        """Evaluate ``candidates`` (indices from ``start``); return them in order, each with its value."""
        from covmj.experiments.worker import Outcome

        evals = []
        for k, (cand, phase) in enumerate(zip(candidates, phases)):
            task = self.task(cand, physics)
            evals.append(Evaluation(start + k, phase, cand, task["id"], physics))
        by_id: dict[str, list[Evaluation]] = {}
        todo: list[dict[str, Any]] = []
        for e in evals:
            stored = self._read(e.id)
            if stored is not None:
                self._fill(e, stored["summary"], None, stored.get("task_cpu_s", 0.0))
                self.done(e)
            else:
                if e.id not in by_id:
                    todo.append(self.task(e.candidate, physics))
                by_id.setdefault(e.id, []).append(e)
        if todo:
            outcome: Outcome
            for outcome in self.backend.map(todo):
                with atomic.deferred_interrupts():  # a run being stored is stored (and counted) first
                    summary = self._store(outcome)
                    self.ran += 1
                    self.failed += outcome.error is not None
                    self.cpu_s += outcome.task_cpu_s
                for e in by_id[outcome.task["id"]]:
                    self._fill(e, summary, outcome.error, outcome.task_cpu_s)
                    self.done(e)
        return evals

    def _fill(self, e: Evaluation, summary: dict[str, Any] | None, error: str | None, cpu: float) -> None:
        e.summary, e.error, e.task_cpu_s = summary, error, cpu
        e.value = value(self.objective, summary) if error is None else PENALTY

    def _path(self, run_id: str) -> Path:
        return self.out / CANDIDATES / f"{run_id}.json"

    def _read(self, run_id: str) -> dict[str, Any] | None:
        path = self._path(run_id)
        if not path.is_file():
            return None
        try:
            data = json.loads(path.read_text())
            if isinstance(data, dict) and isinstance(data.get("summary"), dict):
                return data
        except (OSError, UnicodeDecodeError, json.JSONDecodeError):
            pass
        import warnings

        warnings.warn(f"{path}: unreadable; its run runs again", stacklevel=2)
        path.unlink(missing_ok=True)
        return None

    def _store(self, outcome: Any) -> dict[str, Any] | None:
        """Store a finished run (not a failed one: a failure may be a lost worker, so it runs again next time);
        return its summary as stored (strict JSON, read back: a resumed search sees the same numbers)."""
        from covmj.recorder import strict_json

        if outcome.error is not None:
            return None
        data = strict_json({"task": outcome.task, "summary": outcome.summary,
                            "task_wall_s": round(outcome.task_wall_s, 4), "task_cpu_s": round(outcome.task_cpu_s, 4)})
        text = json.dumps(data, indent=1, allow_nan=False) + "\n"
        (self.out / CANDIDATES).mkdir(parents=True, exist_ok=True)
        atomic.write_text(self._path(outcome.task["id"]), text)
        return json.loads(text)["summary"]


def search(space: Space, runs: Runs, *, method: str, budget: int, seed: int, physics: str,
           sigma: float = SIGMA) -> list[Evaluation]:
    """Run the search; return its ``budget`` evaluations in order (``sigma``: CMA-ES's initial step size)."""
    rng = np.random.default_rng(seed)
    points = rng.random((budget, space.dims))
    if method == "random":
        return runs.evaluate([space.candidate(p) for p in points], ["random"] * budget, 0, physics)
    warm = max(1, min(budget, round(WARM_FRACTION * budget)))
    evals = runs.evaluate([space.candidate(p) for p in points[:warm]], ["warm-up"] * warm, 0, physics)
    free = space.slots * space.per_slot  # the schedule moves; the noise and the seed (last) stay the start's
    if free < 2:  # no schedule to refine (a noise level and a seed): the rest of the random points
        rest = range(warm, budget)
        return evals + runs.evaluate([space.candidate(points[k]) for k in rest], ["random"] * len(rest), warm, physics)
    from cmaes import CMA

    starts = itertools.cycle(sorted(range(warm), key=lambda k: (evals[k].value, k)))  # warm-up points, best first
    restart = 0
    while len(evals) < budget:
        start = points[next(starts)]
        opt = CMA(mean=start[:free].copy(), sigma=sigma, bounds=np.tile([0.0, 1.0], (free, 1)), seed=seed + restart)
        best, stale, generation = np.inf, 0, 0
        while len(evals) < budget and stale < PATIENCE:
            asked = [opt.ask() for _ in range(opt.population_size)]
            k = min(len(asked), budget - len(evals))
            cands = [space.candidate(np.concatenate([p, start[free:]])) for p in asked[:k]]
            evals += runs.evaluate(cands, [f"cmaes r{restart} g{generation}"] * k, len(evals), physics)
            if k == len(asked):
                opt.tell([(p, e.value) for p, e in zip(asked, evals[-k:])])
            now = min(e.value for e in evals[-k:])
            best, stale = (now, 0) if now < best else (best, stale + 1)
            generation += 1
        restart += 1
    return evals
