"""``covmj falsify``: settings checked at the door, the folder held, the search run, what it found written.

The folder ``DIR`` is new, empty or one that ``covmj falsify`` wrote (``falsify.json``); one search at a time
holds it (``flock``, as a sweep folder). Ctrl-C or SIGTERM stops the workers; every run stored so far stays,
and the same command again resumes (``FalsifyInterrupted`` says how many runs are there).
"""

from __future__ import annotations

import json
import os
import sys
import time
from dataclasses import asdict, dataclass, field
from datetime import datetime, timezone
from pathlib import Path
from typing import Any, Sequence

from covmj import atomic, checks
from covmj.falsify import emit, report
from covmj.falsify.search import METHODS, OBJECTIVES, SIGMA, Evaluation, Runs, search
from covmj.falsify.space import SEEDS, Space, space_of
from covmj.falsify.toml_file import scenario_text

MARKER = "falsify.json"
MAX_BUDGET = 100_000  # runs of one search (each is a file in DIR/candidates)
CONFIRM = 5  # best kinematic runs re-run under MuJoCo by default


class FalsifyInterrupted(Exception):
    """Ctrl-C or SIGTERM during a search; the runs stored so far stay in the folder."""


@dataclass(frozen=True)
class Settings:
    scenario: str  # a file or a bundled name
    case: str | None = None
    objective: str = "clearance"
    budget: int = 200
    method: str = "cmaes"
    physics: str | None = None  # None: the file's physics.plant
    seed: int = 0
    seeds: int = SEEDS  # start placement seeds searched
    noise: tuple[float, float] | None = None  # m; None: the file's levels
    confirm: int = CONFIRM
    sigma: float = SIGMA  # CMA-ES's initial step size, a fraction of every coordinate's range

    def checked(self) -> "Settings":
        """These settings, each checked (one-line ``ValueError`` naming the option); nothing is loaded."""
        from covmj.plant import PLANTS

        checks.require(self.objective in OBJECTIVES, "--objective",
                       f"expected one of {', '.join(OBJECTIVES)}, got {self.objective!r}")
        checks.require(self.method in METHODS, "--method", f"expected one of {', '.join(METHODS)}, got {self.method!r}")
        checks.require(self.physics is None or self.physics in PLANTS, "--physics",
                       f"expected one of {', '.join(PLANTS)}, got {self.physics!r}")
        checks.integer(self.budget, "--budget", low=1, high=MAX_BUDGET)
        checks.seed(self.seed, "--seed")
        checks.integer(self.seeds, "--seeds", low=1)
        checks.require(self.seed + self.seeds - 1 < checks.SEED_LIMIT, "--seeds",
                       f"expected seeds below 2^63: --seed {self.seed} + --seeds {self.seeds} goes past it")
        checks.integer(self.confirm, "--confirm", low=0, high=self.budget)
        checks.in_range(self.sigma, "--sigma", 0.0, 1.0, low_open=True)
        if self.noise is not None:
            lo, hi = (checks.non_negative(v, "--noise", most=1000.0, unit=" m") for v in self.noise)
            checks.require(lo <= hi, "--noise", f"expected LO <= HI, got {lo:g},{hi:g}")
        return self


def parse_noise(text: str | None) -> tuple[float, float] | None:
    """``"0.01,0.05"`` -> (0.01, 0.05); one number is a fixed level."""
    if text is None:
        return None
    parts = text.split(",")
    try:
        values = [float(p) for p in parts]
    except ValueError:
        values = []
    checks.require(len(values) in (1, 2), "--noise", f"expected LO,HI in m (e.g. 0.01,0.05), got {text!r}")
    return (values[0], values[-1])


@dataclass
class Outcome:
    """What a search left: the report (``worst.json``'s content), its evaluations and where it is."""

    report: dict[str, Any]
    evals: list[Evaluation] = field(default_factory=list)
    out: Path = Path()

    @property
    def failed(self) -> int:
        return self.report["search"]["failed"]


def check_folder(out: Path) -> None:
    """Raise ``ValueError`` unless ``out`` is absent, empty or a folder ``covmj falsify`` wrote."""
    if out.exists() and not out.is_dir():
        raise ValueError(f"--out {out}: is a file, not a folder")
    if out.is_dir() and any(not atomic.is_leftover(p.name) and p.name != ".covmj-sweep.pid" for p in out.iterdir()) \
            and not (out / MARKER).is_file():
        raise ValueError(f"--out {out}: not a falsify folder (no {MARKER}); expected a new or empty folder, or one "
                         "that covmj falsify wrote")


def falsify(settings: Settings, out: Path, backend: Any, *, quiet: bool = False, command: Sequence[str] = (),
            emit_test: Path | None = None, video: bool = False) -> Outcome:
    """Search, confirm under MuJoCo (a kinematic search), write what was found; return it.

    Raises ``ValueError`` (one line) for bad settings, a scenario with nothing to search or a folder that is not
    a falsify folder; ``FalsifyInterrupted`` after Ctrl-C or SIGTERM.
    """
    from covmj.experiments import store
    from covmj.experiments.tasks import fingerprint
    from covmj.scenario import load_scenario, resolve_path

    settings = settings.checked()
    path = resolve_path(settings.scenario).resolve()
    base = load_scenario(path, case=settings.case)
    physics = settings.physics or base.physics.plant
    space = space_of(base, noise=settings.noise, seeds=settings.seeds)
    if settings.noise is not None:
        load_scenario(path, case=settings.case, sensing={"noise": settings.noise[1]})  # the top of the range loads
    check_folder(out)
    out.mkdir(parents=True, exist_ok=True)
    with store.locked(out):
        _remove_leftovers(out)
        started = time.perf_counter()
        load_start = os.getloadavg()[0]
        marker = {"command": list(command), "settings": asdict(settings), "scenario": str(path),
                  "started": datetime.now(timezone.utc).isoformat(timespec="seconds")}
        atomic.write_text(out / MARKER, json.dumps(marker, indent=2) + "\n")
        runs = Runs(out, backend, str(path), settings.case, fingerprint(path, "covmj"), settings.objective)
        confirm = settings.confirm if physics == "kinematic" else 0
        bar = _Bar(settings.budget + confirm, quiet)
        runs.done = bar.update
        backend.fit(settings.budget)  # the largest batch is no larger (a pool's workers wait between batches)
        if hasattr(backend, "keep"):
            backend.keep = True
        try:
            with backend:
                evals = search(space, runs, method=settings.method, budget=settings.budget, seed=settings.seed,
                               physics=physics, sigma=settings.sigma)
                best = report.ranked(evals)
                confirmed = runs.evaluate([e.candidate for e in best[:confirm]], ["confirm"] * len(best[:confirm]),
                                          settings.budget, "mujoco")
        except (Exception, SystemExit):
            raise
        except BaseException:  # Ctrl-C, SIGTERM (the command line raises its own exception for it)
            stored = len(list((out / "candidates").glob("*.json"))) if (out / "candidates").is_dir() else 0
            raise FalsifyInterrupted(f"interrupted: {stored} runs stored in {out} ({runs.ran} by this call); the same "
                                     "command again resumes") from None
        finally:
            bar.close()
        if not best:
            first = next((e.error for e in evals if e.error), "no run completed")
            raise RuntimeError(f"every run of the search failed: {first}")
        found = _write_found(out, base, best[0], physics, settings, video)
        rep = {"command": list(command), "covmj_version": _version(), "scenario": str(path),
               "scenario_name": base.name, "case": settings.case,
               "search": {"method": settings.method, "objective": settings.objective, "budget": settings.budget,
                          "seed": settings.seed, "physics": physics, "ran": runs.ran, "failed": runs.failed,
                          "wall_s": round(time.perf_counter() - started, 2),
                          "cpu_s": round(sum(e.task_cpu_s for e in evals) + sum(e.task_cpu_s for e in confirmed), 2),
                          "best_so_far": report.best_so_far(evals)},
               "machine": {"cpus": os.cpu_count(), "load_start": load_start, "load_end": os.getloadavg()[0]},
               "space": space.describe(), **found,
               "confirmed": [report.confirmation(k, m, r + 1) for r, (k, m) in enumerate(zip(best, confirmed))],
               "emitted_test": str(emit_test) if emit_test is not None else None}
        report.write(out, rep, evals + confirmed)
        if emit_test is not None:
            atomic.write_text(emit_test, _test_module(rep, base, best[0], confirmed[:1], command))
        marker["finished"] = datetime.now(timezone.utc).isoformat(timespec="seconds")
        atomic.write_text(out / MARKER, json.dumps(marker, indent=2) + "\n")
        return Outcome(rep, evals, out)


def _remove_leftovers(out: Path) -> None:
    """Remove what a killed search's atomic writes left (covmj's own temporary names only)."""
    import shutil

    for folder in (out, out / "candidates"):
        for p in folder.iterdir() if folder.is_dir() else ():
            if atomic.is_leftover(p.name):
                shutil.rmtree(p, ignore_errors=True) if p.is_dir() and not p.is_symlink() else p.unlink(missing_ok=True)


def _scenario_of(base: Any, e: Evaluation, physics: str) -> Any:
    from covmj.scenario import load_scenario

    return load_scenario(base.path, case=base.case, physics={"plant": physics}, **e.candidate.overrides())


def _file_name(base: Any) -> str:
    return f"{base.name}{f'-{base.case}' if base.case else ''}-worst"


def _write_found(out: Path, base: Any, best: Evaluation, physics: str, settings: Settings, video: bool) -> dict:
    """The found run as ``worst.toml``, replayed into ``worst/`` (and drawn); its part of the report."""
    header = (f"Found by covmj falsify ({settings.method}, objective {settings.objective}, budget {settings.budget}, "
              f"seed {settings.seed}) on {Path(base.path).name}{f' case {base.case}' if base.case else ''}.\n"
              f"Replay: covmj run {report.SCENARIO_FILE}   (its seed, noise, obstacle schedule and plant are below)")
    text = scenario_text(_scenario_of(base, best, physics), name=_file_name(base), seed=best.candidate.seed,
                         header=header)
    atomic.write_text(out / report.SCENARIO_FILE, text)
    again = report.replay(out / report.SCENARIO_FILE, out / report.RUN_FOLDER)
    drawn = None
    if video:
        from covmj.render import render_run

        drawn = str(render_run(out / report.RUN_FOLDER).relative_to(out))
    s = best.summary or {}
    col = s.get("collisions", {})
    worst = {"id": best.id, "index": best.index, "phase": best.phase, "value": best.value, **best.figures(),
             "events": col.get("events", []), "noise": best.candidate.noise, "seed": best.candidate.seed,
             "entries": best.candidate.entries(), "dropped": best.candidate.dropped,
             "schedule": best.candidate.schedule}
    worst["by_cause"] = {k: v for k, v in col.get("by_cause", {}).items() if v}
    return {"worst": worst, "scenario_file": report.SCENARIO_FILE, "run_folder": report.RUN_FOLDER, "video": drawn,
            "replay": {"min_clearance_m": again.get("min_clearance_m"), "collisions": again["collisions"]["total"],
                       "reproduced": report.reproduced(s, again)}}


def _test_module(rep: dict[str, Any], base: Any, best: Evaluation, mujoco: list[Evaluation],
                 command: Sequence[str]) -> str:
    physics = rep["search"]["physics"]
    found = [_found(base, best, physics, "")]
    if mujoco and mujoco[0].summary is not None:
        k = best.figures()
        found[0] = _found(base, best, physics, f"under MuJoCo: {mujoco[0].figures()['collisions']} collision(s)")
        found.append(_found(base, mujoco[0], "mujoco", f"found under {physics}: {k['collisions']} collision(s)"))
    what = (f"{rep['search']['objective']} search on {base.name}{f' case {base.case}' if base.case else ''}, "
            f"{rep['search']['budget']} runs")
    return emit.module_text(found, what, " ".join(command))


def _found(base: Any, e: Evaluation, physics: str, note: str) -> emit.Found:
    f = e.figures()
    text = scenario_text(_scenario_of(base, e, physics), name=_file_name(base) + f"-{physics}", seed=e.candidate.seed)
    return emit.Found(name=physics, file=f"{_file_name(base)}-{physics}.toml", text=text, collisions=f["collisions"] or 0,
                      clearance=f["min_clearance_m"], by_cause=f["by_cause"], note=note)


def _version() -> str:
    import covmj

    return covmj.__version__


class _Bar:
    """The progress bar: runs done (stored ones count at once) and the best value so far."""

    def __init__(self, total: int, quiet: bool) -> None:
        self.best = float("inf")
        self.bar = None
        if not quiet:
            from tqdm import tqdm

            self.bar = tqdm(total=total, unit="run", desc="falsify", file=sys.stderr, dynamic_ncols=True)

    def update(self, e: Evaluation) -> None:
        if e.phase != "confirm":
            self.best = min(self.best, e.value)
        if self.bar is not None:
            self.bar.set_postfix(best=f"{self.best:.4g}", refresh=False)
            self.bar.update(1)

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()
