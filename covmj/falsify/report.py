"""What a search found, written to be replayed: the scenario file, its run folder, the report, the table.

::

    DIR/worst.toml      the found run as a scenario file: explicit obstacle schedule, noise, seed and plant
    DIR/worst/          `covmj run DIR/worst.toml`'s folder (summary.json, run.npz; video.mp4 with --video)
    DIR/worst.json      the search (settings, space, best value after every run), the found run (its schedule,
                        figures, collision causes and events), its replay, and the MuJoCo re-runs of the best
    DIR/report.md       the same, short, for a person
    DIR/search.csv      one row per run of the search, in order
"""

from __future__ import annotations

import csv
import io
import json
from pathlib import Path
from typing import Any, Sequence

from covmj import atomic
from covmj.falsify.search import Evaluation

SCENARIO_FILE, RUN_FOLDER, REPORT, MARKDOWN, TABLE = "worst.toml", "worst", "worst.json", "report.md", "search.csv"
_COLUMNS = ("index", "phase", "id", "physics", "value", "min_clearance_m", "collisions", "coverage_cost_final",
            "entries", "dropped", "noise", "seed", "error")


def ranked(evals: Sequence[Evaluation]) -> list[Evaluation]:
    """Distinct runs that completed, best (lowest value) first; ties by the order they were asked for."""
    seen: set[str] = set()
    out = []
    for e in sorted(evals, key=lambda e: (e.value, e.index)):
        if e.summary is not None and e.id not in seen:
            seen.add(e.id)
            out.append(e)
    return out


def replay(scenario_file: Path, folder: Path) -> dict[str, Any]:
    """Run ``scenario_file`` as ``covmj run`` does (its own seed and plant) into ``folder``; return the summary."""
    import covmj
    from covmj.physics.divergence import quiet_mujoco
    from covmj.recorder import strict_json

    with quiet_mujoco():
        result = covmj.run(covmj.load_scenario(scenario_file))
    result.write(folder)
    return json.loads(json.dumps(strict_json(result.summary)))


def reproduced(found: dict[str, Any], again: dict[str, Any]) -> bool:
    """Whether a replay gave the found run's outcome exactly (clearance, onsets, their times, final cost)."""
    def key(s: dict[str, Any]) -> tuple:
        col = s["collisions"]
        return (s.get("min_clearance_m"), col["total"], [(e["t"], tuple(e["agents"])) for e in col.get("events", [])],
                s.get("coverage_cost_final"))

    return key(found) == key(again)


def confirmation(kinematic: Evaluation, mujoco: Evaluation, rank: int) -> dict[str, Any]:
    """A best kinematic run beside its MuJoCo re-run: does its contact survive real physics?"""
    k, m = kinematic.figures(), mujoco.figures()
    contact = bool(k["collisions"])
    return {"rank": rank, "id": kinematic.id, "mujoco_id": mujoco.id, "kinematic": k,
            "mujoco": m if mujoco.error is None else {"error": mujoco.error},
            "contact_survives": (bool(m["collisions"]) if mujoco.error is None else None) if contact else None}


def table_text(evals: Sequence[Evaluation]) -> str:
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(_COLUMNS)
    for e in evals:
        f = e.figures()
        w.writerow([e.index, e.phase, e.id, e.physics, _cell(e.value), _cell(f["min_clearance_m"]),
                    _cell(f["collisions"]), _cell(f["coverage_cost_final"]), e.candidate.entries(),
                    e.candidate.dropped, e.candidate.noise, e.candidate.seed, e.error or ""])
    return buf.getvalue()


def _cell(v: Any) -> str:
    return "" if v is None else (repr(v) if isinstance(v, float) else str(v))


def best_so_far(evals: Sequence[Evaluation]) -> list[float]:
    out, best = [], float("inf")
    for e in evals:
        best = min(best, e.value)
        out.append(best)
    return out


def write(out: Path, report: dict[str, Any], evals: Sequence[Evaluation]) -> None:
    """Write ``worst.json``, ``report.md`` and ``search.csv`` (atomically, each)."""
    atomic.write_text(out / REPORT, json.dumps(report, indent=2, allow_nan=False) + "\n")
    atomic.write_text(out / MARKDOWN, markdown(report))
    atomic.write_text(out / TABLE, table_text(evals))


def markdown(r: dict[str, Any]) -> str:
    w, s = r["worst"], r["search"]
    case = f" case {r['case']}" if r["case"] else ""
    causes = ", ".join(f"{k} {v}" for k, v in w["by_cause"].items()) or "none"
    lines = [f"# covmj falsify: {r['scenario_name']}{case}", "",
             f"`{' '.join(r['command'])}`", "",
             f"{s['method']} search, objective {s['objective']}, {s['budget']} runs under {s['physics']} "
             f"(seed {s['seed']}; {s['ran']} run by this call, {s['failed']} failed) in {s['wall_s']:.0f} s wall, "
             f"{s['cpu_s']:.0f} s of run CPU; load average {r['machine']['load_start']:.1f} at the start on "
             f"{r['machine']['cpus']} CPUs.", "",
             "| found run | |", "|---|---|",
             f"| min clearance | {_m(w['min_clearance_m'])} |",
             f"| collision onsets | {w['collisions']} ({causes}) |",
             f"| final coverage cost H / bound | {_num(w['coverage_ratio_final'])} |",
             f"| obstacle entries | {w['entries']} ({w['dropped']} slots left out) |",
             f"| noise, seed | {w['noise']:g} m, {w['seed']} |",
             f"| scenario file | `{r['scenario_file']}` (`covmj run` reproduces it: "
             f"{'yes, exactly' if r['replay']['reproduced'] else 'NO'}) |",
             f"| run folder | `{r['run_folder']}`" + (f", video `{r['video']}`" if r.get("video") else
                                                       f" (`covmj render {r['run_folder']}` draws its video)") + " |"]
    if w["events"]:
        lines += ["", "| t (s) | agents | kind | cause | depth at onset (mm) |", "|---|---|---|---|---|"]
        lines += [f"| {e['t']:.2f} | {' / '.join(e['agents'])} | {e['kind']} | {e.get('cause', '?')} | "
                  f"{1000 * e['depth_m']:.1f} |" for e in w["events"][:20]]
    if r["confirmed"]:
        lines += ["", f"Best {len(r['confirmed'])} runs again under MuJoCo:", "",
                  "| rank | kinematic clearance | onsets | MuJoCo clearance | onsets (causes) | contact survives |",
                  "|---|---|---|---|---|---|"]
        for c in r["confirmed"]:
            k, m = c["kinematic"], c["mujoco"]
            mc = ", ".join(f"{a} {b}" for a, b in m.get("by_cause", {}).items())
            survives = {None: "-", True: "yes", False: "no"}[c["contact_survives"]]
            lines.append(f"| {c['rank']} | {_m(k['min_clearance_m'])} | {k['collisions']} | "
                         f"{_m(m.get('min_clearance_m'))} | {m.get('collisions', m.get('error'))}"
                         f"{f' ({mc})' if mc else ''} | {survives} |")
    return "\n".join(lines) + "\n"


def _m(v: Any) -> str:
    return "n/a" if v is None else f"{v:.4g} m"


def _num(v: Any) -> str:
    return "n/a" if v is None else f"{v:.4g}"
