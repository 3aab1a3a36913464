"""Collision study: how often covmj's defaults and the paper's method touch, and why.

Perturbation (iii)-(vi) and recharging (away robots at full and at half speed), over seeds that no test
uses (default 1000-1099), each run with covmj's defaults (``covmj``) and with the paper's method (``paper``:
the whole ``presets/paper.toml``, the one preset the sweep and the report use; a case's own overrides, such
as the half speed of away robots, go on top). Per case, method and physics: runs with any contact and with
robot-robot contact (each with its exact Clopper-Pearson interval), onsets by kind and by cause, encounters
(one pair's onsets within ``--window`` s merged), the deepest penetration, runs where a robot's centre left
the mission space, the largest footprint overhang; then covmj's targets judged on the intervals.
A process pool runs the seeds; ``--out`` appends every run's figures as JSON lines, with the overrides it ran
with, and resumes: a run already in the file under the same overrides is skipped, one recorded under other
overrides (an older preset) is run again and the report reads the latest row of each run.

    python benchmarks/collision_study.py --cases vi iv --seeds 1000 1100 --jobs 2 --out study.jsonl
    python benchmarks/collision_study.py --report study.jsonl [--window 2]   # the tables of docs/reproduction.md
"""

from __future__ import annotations

import argparse
import json
import sys
from collections import Counter, defaultdict
from concurrent.futures import ProcessPoolExecutor, as_completed
from pathlib import Path
from typing import Any

from covmj.experiments import presets
from covmj.experiments.stats import clopper_pearson, rate_target
from covmj.metrics.encounters import encounters, onsets_of

#: The cases of the study: name -> (scenario, case, overrides).
CASES: dict[str, tuple[str, str | None, dict]] = {
    "iii": ("perturbation", "iii", {}),
    "iv": ("perturbation", "iv", {}),
    "v": ("perturbation", "v", {}),
    "vi": ("perturbation", "vi", {}),
    "recharging-full": ("recharging", None, {"recharging": {"travel_fraction": 1.0}}),
    "recharging-half": ("recharging", None, {"recharging": {"travel_fraction": 0.5}}),
}

#: The methods compared: name -> preset (``covmj/experiments/presets/<name>.toml``).
METHODS = ("covmj", "paper")

#: covmj's targets for its own defaults: (what, the largest rate, how a run counts).
TARGETS = (("runs with any contact", 0.02, lambda r: r["total"] > 0),
           ("runs with robot-robot contact", 0.01, lambda r: r["by_kind"].get("robot-robot", 0) > 0))


def overrides(case: str, method: str, physics: str = "mujoco") -> dict[str, Any]:
    """What a run of ``case`` under ``method`` and ``physics`` is loaded with: the preset, then the case."""
    from covmj.experiments.tasks import merge
    from covmj.scenario import load_scenario

    name, sub, extra = CASES[case]
    out = merge(presets.for_scenario(method, load_scenario(name, case=sub)), presets.physics(physics))
    return merge(out, extra)


def run_one(case: str, method: str, seed: int, physics: str = "mujoco") -> dict[str, Any]:
    """One run's collision figures (a JSON-ready dict)."""
    from covmj.scenario import load_scenario
    from covmj.sim import run

    name, sub, _ = CASES[case]
    extra = overrides(case, method, physics)
    summary = run(load_scenario(name, case=sub, **extra), seed=seed).summary
    col = summary["collisions"]
    return {"case": case, "method": method, "physics": physics, "seed": seed, "overrides": extra,
            "total": col["total"], "by_kind": col["by_kind"], "by_cause": col["by_cause"],
            "max_depth_m": max((e["depth_m"] for e in col["events"]), default=0.0),
            "boundary_violations": summary["boundary_violations"],
            "max_border_excursion_m": summary["max_border_excursion_m"],
            "events": [{k: e[k] for k in ("t", "agents", "kind", "cause", "depth_m")} for e in col["events"]]}


def _key(r: dict[str, Any]) -> tuple[str, str, str, int]:
    return r["case"], r["method"], r.get("physics", "mujoco"), r["seed"]


def latest(rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """The last row of each (case, method, physics, seed): a rerun under a newer preset replaces an older one."""
    out: dict[tuple, dict[str, Any]] = {}
    for r in rows:
        out[_key(r)] = r
    return list(out.values())


#: What rows written before rows carried their overrides ran with: the case's, and for the paper's method the
#: avoidance switches of the preset then (evasion planner, its cooperative count, soft border, anti-squeeze
#: switches off) and recharging's away_share = 0, with covmj's coverage law, radii and sweeping rules.
_LEGACY_PAPER = {"avoidance": {"evade_noncooperative": False, "share_evasion": False, "yield_in_lp3": False,
                               "evasion_counts_cooperative": False, "soft_border": False},
                 "recharging": {"away_share": 0.0}}


def recorded_overrides(r: dict[str, Any]) -> dict[str, Any]:
    """The overrides a row ran with: its own record, or for a row without one what the study used then."""
    from covmj.experiments.tasks import merge

    if "overrides" in r:
        return r["overrides"]
    name, _, extra = CASES[r["case"]]
    if r["method"] == "covmj":
        return extra
    legacy = {k: v for k, v in _LEGACY_PAPER.items() if k == "avoidance" or name == "recharging"}
    return merge(legacy, extra)


def stale(r: dict[str, Any]) -> bool:
    """True when a row was recorded with other overrides than its case and method load today (an older preset)."""
    if r["case"] not in CASES or r["method"] not in METHODS:
        return False
    return recorded_overrides(r) != overrides(r["case"], r["method"], r.get("physics", "mujoco"))


def _done(out: Path | None) -> set[tuple[str, str, str, int]]:
    if out is None or not out.exists():
        return set()
    rows = [json.loads(line) for line in out.read_text().splitlines() if line.strip()]
    return {_key(r) for r in latest(rows) if not stale(r)}


def _rate(k: int, n: int) -> str:
    iv = clopper_pearson(k, n)
    return f"{k} [{100 * iv.low:.1f}, {100 * iv.high:.1f} %]"


def report(rows: list[dict[str, Any]], window: float = 2.0) -> str:
    """Markdown: per case, method and physics, runs with contact (k [95 % Clopper-Pearson, %]), robot-robot
    runs, onsets by kind and by cause, encounters within ``window`` s, depth, what the border saw; a line on
    rows recorded with an older preset; then covmj's targets judged on the intervals."""
    rows = latest(rows)
    groups: dict[tuple[str, str, str], list[dict]] = defaultdict(list)
    for r in rows:
        groups[(r["case"], r["method"], r.get("physics", "mujoco"))].append(r)
    lines = ["| case | method | physics | runs (seeds) | runs with contact [95 % CI] | runs with robot-robot contact "
             f"[95 % CI] | onsets by kind | onsets by cause | encounters ({window:g} s) | deepest (mm) "
             "| runs with a centre outside | largest overhang (mm) |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|"]
    order = {c: k for k, c in enumerate(CASES)}
    for (case, method, physics), rs in sorted(groups.items(), key=lambda kv: (order.get(kv[0][0], 99), kv[0][1:])):
        seeds = sorted(r["seed"] for r in rs)
        kinds, causes = Counter(), Counter()
        for r in rs:
            kinds.update({k: v for k, v in r["by_kind"].items() if v})  # those that occur
            causes.update({k: v for k, v in r["by_cause"].items() if v})
        contact = sum(r["total"] > 0 for r in rs)
        rr = sum(r["by_kind"].get("robot-robot", 0) > 0 for r in rs)
        met = sum(len(encounters(onsets_of(r["events"]), window)) for r in rs)
        depth = max((r["max_depth_m"] for r in rs), default=0.0)
        outside = sum(r["boundary_violations"] > 0 for r in rs)
        overhang = max((r["max_border_excursion_m"] for r in rs), default=0.0)
        fmt = lambda c: ", ".join(f"{k} {v}" for k, v in sorted(c.items())) or "-"  # noqa: E731
        span = f"{seeds[0]}-{seeds[-1]}" if seeds == list(range(seeds[0], seeds[-1] + 1)) else \
            f"{len(seeds)} of {seeds[0]}-{seeds[-1]}"
        lines.append(f"| {case} | {method} | {physics} | {len(rs)} ({span}) | {_rate(contact, len(rs))} "
                     f"| {_rate(rr, len(rs))} | {fmt(kinds)} | {fmt(causes)} | {met} | {1000 * depth:.3f} "
                     f"| {outside} | {1000 * overhang:.1f} |")
    old = [r for r in rows if stale(r)]
    if old:
        which = Counter((r["case"], r["method"]) for r in old)
        lines += ["", f"{len(old)} of {len(rows)} rows were recorded with other overrides than their method loads "
                  "today (an older preset: " + ", ".join(f"{c} {m} ({n})" for (c, m), n in sorted(which.items()))
                  + "); `--out` on the file runs them again."]
    return "\n".join(lines) + "\n\n" + targets(rows)


def targets(rows: list[dict[str, Any]], method: str = "covmj") -> str:
    """covmj's targets for its defaults, judged on the exact interval: met (its upper bound at or below the
    target), exceeded (its lower bound above) or undecided (the runs are compatible with either)."""
    lines = ["| case | physics | runs | " + " | ".join(f"{what} (target ≤ {100 * top:g} %)" for what, top, _ in TARGETS)
             + " | unexplained onsets |", "|---|---|---|" + "---|" * len(TARGETS) + "---|"]
    groups: dict[tuple[str, str], list[dict]] = defaultdict(list)
    for r in rows:
        if r["method"] == method:
            groups[(r["case"], r.get("physics", "mujoco"))].append(r)
    order = {c: k for k, c in enumerate(CASES)}
    for (case, physics), rs in sorted(groups.items(), key=lambda kv: (order.get(kv[0][0], 99), kv[0][1])):
        cells = []
        for _, top, counts in TARGETS:
            k = sum(bool(counts(r)) for r in rs)
            cells.append(f"{_rate(k, len(rs))}: {rate_target(k, len(rs), top)}")
        unexplained = sum(r["by_cause"].get("unexplained", 0) for r in rs)
        lines.append(f"| {case} | {physics} | {len(rs)} | " + " | ".join(cells) + f" | {unexplained} |")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cases", nargs="+", default=list(CASES), choices=list(CASES))
    parser.add_argument("--methods", nargs="+", default=list(METHODS), choices=list(METHODS))
    parser.add_argument("--physics", nargs="+", default=["mujoco"], help="plants to run (mujoco; kinematic once it exists)")
    parser.add_argument("--seeds", nargs=2, type=int, default=(1000, 1100), metavar=("FIRST", "END"))
    parser.add_argument("--jobs", type=int, default=2)
    parser.add_argument("--out", type=Path, default=None, help="JSON lines file (appended; resumes)")
    parser.add_argument("--report", type=Path, default=None, help="print the tables of a JSON lines file and exit")
    parser.add_argument("--window", type=float, default=2.0, help="s within which one pair's onsets are one encounter")
    args = parser.parse_args(argv)
    if args.report is not None:
        print(report([json.loads(line) for line in args.report.read_text().splitlines() if line.strip()], args.window))
        return 0
    if args.jobs < 1:
        parser.error(f"--jobs: expected an integer >= 1, got {args.jobs}")
    for p in args.physics:  # a plant the scenario format does not know yet is one line, before any run
        from covmj.scenario import load_scenario

        name, sub, _ = CASES[args.cases[0]]
        try:
            load_scenario(name, case=sub, **overrides(args.cases[0], args.methods[0], p))
        except ValueError as err:
            parser.error(f"--physics {p}: {err}")
    done = _done(args.out)
    # Seeds first, then cases and methods: a study cut short still compares the methods on the same seeds.
    jobs = [(c, m, s, p) for s in range(*args.seeds) for c in args.cases for m in args.methods for p in args.physics
            if (c, m, p, s) not in done]
    rows = []
    with ProcessPoolExecutor(args.jobs) as pool:
        futures = [pool.submit(run_one, *job) for job in jobs]
        for future in as_completed(futures):
            row = future.result()
            rows.append(row)
            if args.out is not None:
                with args.out.open("a") as f:
                    f.write(json.dumps(row) + "\n")
            print(f"{row['case']} {row['method']} {row['physics']} seed {row['seed']}: {row['total']} collisions "
                  f"{row['by_cause'] if row['total'] else ''}", file=sys.stderr, flush=True)
    print(report(rows, args.window))
    return 0


if __name__ == "__main__":
    sys.exit(main())
