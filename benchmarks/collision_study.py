"""Collision study: how often covmj's defaults and the paper's method touch, and why.

Perturbation (iii)-(vi) and recharging (away robots at full and at half speed), over seeds that no test
uses (default 1000-1099), each run with covmj's defaults and with the paper's method (presets/paper.toml's
[avoidance]: the evasion planner, its count of cooperative neighbours, the soft border and the
anti-squeeze switches off; and recharging's ``away_share`` = 0). Per case and method: runs with any
contact, runs with robot-robot contact, onsets by kind and by cause, deepest penetration, runs where a
robot's centre left the mission space, largest footprint overhang. A process pool runs the seeds;
``--out`` writes every run's summary of these as JSON lines (resumable: runs already in the file are skipped).

    python benchmarks/collision_study.py --cases vi iv --seeds 1000 1100 --jobs 2 --out study.jsonl
    python benchmarks/collision_study.py --report study.jsonl      # the table of docs/reproduction.md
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

#: The cases of the study: name -> (scenario, case, overrides).
CASES: dict[str, tuple[str, str | None, dict]] = {
    "iii": ("perturbation", "iii", {}),
    "iv": ("perturbation", "iv", {}),
    "v": ("perturbation", "v", {}),
    "vi": ("perturbation", "vi", {}),
    "recharging-full": ("recharging", None, {"recharging": {"travel_fraction": 1.0}}),
    "recharging-half": ("recharging", None, {"recharging": {"travel_fraction": 0.5}}),
}

_PAPER = presets.load("paper")
#: The methods compared: name -> overrides by section (a section the scenario lacks is skipped). The
#: paper's method is the paper preset's avoidance: its [avoidance] switches and recharging's away_share,
#: not its coverage law or its travel fraction (the cases set the speed of away robots).
METHODS: dict[str, dict[str, dict[str, Any]]] = {
    "covmj": {},
    "paper": {"avoidance": _PAPER["avoidance"], "recharging": {"away_share": _PAPER["recharging"]["away_share"]}},
}


def run_one(case: str, method: str, seed: int) -> dict[str, Any]:
    """One run's collision figures (a JSON-ready dict)."""
    from covmj.scenario import load_scenario
    from covmj.sim import run

    name, sub, overrides = CASES[case]
    extra = {section: dict(keys) for section, keys in overrides.items()}
    for section, keys in METHODS[method].items():
        if section == "avoidance" or name == "recharging":  # [recharging] only where the scenario has it
            extra[section] = {**extra.get(section, {}), **keys}
    summary = run(load_scenario(name, case=sub, **extra), seed=seed).summary
    col = summary["collisions"]
    return {"case": case, "method": method, "seed": seed, "total": col["total"], "by_kind": col["by_kind"],
            "by_cause": col["by_cause"],
            "max_depth_m": max((e["depth_m"] for e in col["events"]), default=0.0),
            "boundary_violations": summary["boundary_violations"],
            "max_border_excursion_m": summary["max_border_excursion_m"],
            "events": [{k: e[k] for k in ("t", "agents", "kind", "cause", "depth_m")} for e in col["events"]]}


def _done(out: Path | None) -> set[tuple[str, str, int]]:
    if out is None or not out.exists():
        return set()
    rows = [json.loads(line) for line in out.read_text().splitlines() if line.strip()]
    return {(r["case"], r["method"], r["seed"]) for r in rows}


def report(rows: list[dict[str, Any]]) -> str:
    """A markdown table: per case and method, runs, runs with contact, robot-robot runs, kinds, causes, depth,
    and what the border saw: runs where a robot's centre left the mission space, the largest footprint overhang."""
    groups: dict[tuple[str, str], list[dict]] = defaultdict(list)
    for r in rows:
        groups[(r["case"], r["method"])].append(r)
    lines = ["| case | method | runs (seeds) | runs with contact | runs with robot-robot contact | onsets by kind "
             "| onsets by cause | deepest (mm) | runs with a centre outside | largest overhang (mm) |",
             "|---|---|---|---|---|---|---|---|---|---|"]
    order = {c: k for k, c in enumerate(CASES)}
    for (case, method), rs in sorted(groups.items(), key=lambda kv: (order[kv[0][0]], kv[0][1])):
        seeds = sorted(r["seed"] for r in rs)
        kinds, causes = Counter(), Counter()
        for r in rs:
            kinds.update(r["by_kind"])
            causes.update({k: v for k, v in r["by_cause"].items() if v})
        contact = sum(r["total"] > 0 for r in rs)
        rr = sum(r["by_kind"].get("robot-robot", 0) > 0 for r in rs)
        depth = max((r["max_depth_m"] for r in rs), default=0.0)
        outside = sum(r["boundary_violations"] > 0 for r in rs)
        overhang = max((r["max_border_excursion_m"] for r in rs), default=0.0)
        fmt = lambda c: ", ".join(f"{k} {v}" for k, v in sorted(c.items())) or "-"  # noqa: E731
        span = f"{seeds[0]}-{seeds[-1]}" if seeds == list(range(seeds[0], seeds[-1] + 1)) else \
            f"{len(seeds)} of {seeds[0]}-{seeds[-1]}"
        lines.append(f"| {case} | {method} | {len(rs)} ({span}) | {contact} | {rr} | {fmt(kinds)} "
                     f"| {fmt(causes)} | {1000 * depth:.3f} | {outside} | {1000 * overhang:.1f} |")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cases", nargs="+", default=list(CASES), choices=list(CASES))
    parser.add_argument("--methods", nargs="+", default=list(METHODS), choices=list(METHODS))
    parser.add_argument("--seeds", nargs=2, type=int, default=(1000, 1100), metavar=("FIRST", "END"))
    parser.add_argument("--jobs", type=int, default=2)
    parser.add_argument("--out", type=Path, default=None, help="JSON lines file (appended; resumes)")
    parser.add_argument("--report", type=Path, default=None, help="print the table of a JSON lines file and exit")
    args = parser.parse_args(argv)
    if args.report is not None:
        print(report([json.loads(line) for line in args.report.read_text().splitlines() if line.strip()]))
        return 0
    if args.jobs < 1:
        parser.error(f"--jobs: expected an integer >= 1, got {args.jobs}")
    done = _done(args.out)
    # Seeds first, then cases and methods: a study cut short still compares the methods on the same seeds.
    jobs = [(c, m, s) for s in range(*args.seeds) for c in args.cases for m in args.methods if (c, m, s) not in done]
    rows = []
    with ProcessPoolExecutor(args.jobs) as pool:
        futures = [pool.submit(run_one, *job) for job in jobs]
        for future in as_completed(futures):
            row = future.result()
            rows.append(row)
            if args.out is not None:
                with args.out.open("a") as f:
                    f.write(json.dumps(row) + "\n")
            print(f"{row['case']} {row['method']} seed {row['seed']}: {row['total']} collisions "
                  f"{row['by_cause'] if row['total'] else ''}", file=sys.stderr, flush=True)
    print(report(rows))
    return 0


if __name__ == "__main__":
    sys.exit(main())
