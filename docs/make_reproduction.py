"""Regenerate docs/reproduction.md: the paper's study at its counts, for both methods, in one sweep.

    python docs/make_reproduction.py [--runs N] [--workers K] [--ray [ADDRESS]] [--sweep DIR]

Runs (as ``covmj sweep`` would, into one resumable folder, default ``/tmp/covmj-reproduction``) the
paper's counts — recharging 10 with and 10 without avoidance, perturbation 6 cases x 15, push-through
10, sweeping 10 — once with covmj's defaults and once with the ``paper`` preset; then ``covmj report``
into ``docs/figures/reproduction/``, and replaces the part of docs/reproduction.md between the
``GENERATED`` markers with the report's tables, the figures and how long it took. The hand-written
text around the markers is kept. ``--runs N`` runs N seeds of every setting instead (a quick check);
the same command again resumes, skipping finished runs.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import re
import shutil
import subprocess
import sys
import time
from datetime import datetime, timezone
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from covmj.experiments import backends, store, tasks  # noqa: E402
from covmj.experiments.report import make_report  # noqa: E402
from covmj.experiments.sweep import run_sweep  # noqa: E402

DOC = ROOT / "docs" / "reproduction.md"
OUT = ROOT / "docs" / "figures" / "reproduction"
BEGIN, END = "<!-- GENERATED: begin (docs/make_reproduction.py) -->", "<!-- GENERATED: end -->"
PRESETS = ("covmj", "paper")
# (scenario, cases, avoidance, runs per setting as the paper has them)
STUDY = (("recharging", [None], "both", 10), ("perturbation", ["all"], "on", 15),
         ("push_through", [None], "on", 10), ("sweeping", [None], "on", 10))


def study_tasks(runs: int | None, duration: float | None = None) -> list[tasks.Task]:
    """Every task of the study, longest runs first (a pool then ends with short runs, not one long one)."""
    todo = []
    for scenario, cases, avoidance, n in STUDY:
        todo += tasks.expand(scenario, cases=cases, preset_names=PRESETS, avoidance=avoidance,
                             runs=runs if runs is not None else n, duration=duration)
    durations = {t.scenario: tasks.load_scenario(t.scenario).duration for t in todo}
    return sorted(todo, key=lambda t: -durations[t.scenario])


def timing(sweep: Path, wall: float, workers: int, backend: str, load: tuple[float, float]) -> dict:
    """What the study cost: wall time, CPU and wall time inside the runs, per-run overhead, the idle estimate."""
    recs = [json.loads(p.read_text()) for p in (sweep / "runs").glob("*/task.json")]
    summaries = [json.loads(p.read_text()) for p in (sweep / "runs").glob("*/summary.json")]
    task_wall = sum(r["task_wall_s"] for r in recs)
    task_cpu = sum(r.get("task_cpu_s", 0.0) for r in recs)
    loop = sum(s["wall_time_s"] for s in summaries)
    return {"runs": len(recs), "backend": backend, "workers": workers, "wall_s": round(wall, 1),
            "task_wall_s": round(task_wall, 1), "task_cpu_s": round(task_cpu, 1), "loop_wall_s": round(loop, 1),
            # Driver-side cost per run: the workers' time not spent inside a task (dispatch, transfer, writing).
            "driver_overhead_per_run_s": round((wall * workers - task_wall) / max(len(recs), 1), 3),
            # Inside a task, what is not the simulation loop: loading the scenario, building the world.
            "load_overhead_fraction": round((task_wall - loop) / task_wall, 4) if task_wall else None,
            "idle_estimate_s": round(task_cpu / workers, 1), "load_average": [round(x, 2) for x in load],
            "cpus": os.cpu_count(), "machine": platform.machine(),
            "date": datetime.now(timezone.utc).isoformat(timespec="minutes")}


def sweep_commit(sweep: Path, fresh: bool) -> str:
    """The covmj commit the sweep's runs ran on: recorded in the folder when they start, read back after."""
    path = sweep / "commit.txt"
    if fresh or not path.is_file():
        head = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=ROOT, capture_output=True, text=True)
        dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no", "covmj", "scenarios"],
                               cwd=ROOT, capture_output=True, text=True).stdout.strip()
        if not fresh:
            return head.stdout.strip() or "unknown"
        sweep.mkdir(parents=True, exist_ok=True)
        path.write_text((head.stdout.strip() or "unknown") + ("+modified" if dirty else "") + "\n")
        (sweep / "load.txt").write_text(f"{os.getloadavg()[0]:.2f}\n")  # the load when the runs started
    return path.read_text().strip()


def sweep_wall(sweep: Path) -> tuple[float, str]:
    """Wall time of the folder's last invocation (so far, while it still runs) and its backend."""
    last = json.loads((sweep / "manifest.json").read_text())["invocations"][-1]
    if "wall_s" in last:
        return last["wall_s"], last["backend"]
    started = datetime.fromisoformat(last["started"])
    return (datetime.now(timezone.utc) - started).total_seconds(), last["backend"]


def generated(report: str, info: dict, commit: str, runs: int | None) -> str:
    """The generated part of reproduction.md: how it was made, then the report's sections."""
    body = report.split("\n", 1)[1]  # drop the report's title
    body = re.sub(r"^## ", "### ", body, flags=re.M)
    body = body.replace("](figures/", "](figures/reproduction/figures/")
    scale = "the paper's counts" if runs is None else f"{runs} runs per setting (a reduced check)"
    if info.get("complete", info["runs"]) < info.get("of", info["runs"]):
        scale += f", **{info['complete']} of {info['of']} runs complete** (the sweep was still running)"
    return "\n".join([
        BEGIN, "",
        f"Generated by `python docs/make_reproduction.py` on {info['date']} at covmj commit `{commit}`: "
        f"{info['runs']} runs at {scale}, both methods (preset `covmj` = covmj's defaults, `paper` = the paper's "
        f"method). {info['backend']} with {info['workers']} workers on {info['cpus']} CPUs: "
        f"**{info['wall_s'] / 60:.1f} min** wall, load average {info['load_average'][0]} at the start and "
        f"{info['load_average'][1]} at the end or when this was written (the machine was shared). "
        f"The {info['runs']} runs took {info['task_cpu_s'] / 60:.1f} CPU-min, so an idle {info['workers']}-core "
        f"machine needs about "
        f"{info['idle_estimate_s'] / 60:.1f} min for them (the whole study: docs/experiments.md, \"Speed\"); "
        f"per run beyond the simulation loop: {info['driver_overhead_per_run_s']:.2f} s in the driver and "
        f"{100 * (info['load_overhead_fraction'] or 0):.1f} % of the task for loading. Figures and the full report: "
        f"[figures/reproduction/report.md](figures/reproduction/report.md); timing in "
        f"[figures/reproduction/timing.json](figures/reproduction/timing.json).", "",
        body.strip(), "", END])


def splice(doc: str, part: str) -> str:
    """Replace the text between the markers (or append it) and keep everything else."""
    if BEGIN in doc and END in doc:
        head, rest = doc.split(BEGIN, 1)
        return head + part + rest.split(END, 1)[1]
    return doc.rstrip() + "\n\n" + part + "\n"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--runs", type=int, default=None, help="runs per setting (default: the paper's counts)")
    parser.add_argument("--workers", type=int, default=os.cpu_count() or 1)
    parser.add_argument("--ray", nargs="?", const="", default=None, metavar="ADDRESS")
    parser.add_argument("--duration", type=float, default=None, help="simulated seconds of every run "
                        "(default: each scenario's; shorter only to check the command)")
    parser.add_argument("--report-only", action="store_true",
                        help="no runs: regenerate the report and the document from the folder's complete runs")
    parser.add_argument("--sweep", type=Path, default=Path("/tmp/covmj-reproduction"), help="the sweep folder")
    parser.add_argument("--quiet", action="store_true")
    args = parser.parse_args(argv)
    todo = study_tasks(args.runs, args.duration)
    commit = sweep_commit(args.sweep, fresh=not args.report_only)
    where = backends.backend(args.workers, ray=args.ray is not None, address=args.ray or None)
    load0 = os.getloadavg()[0]
    start = time.perf_counter()
    if args.report_only:
        wall, backend = sweep_wall(args.sweep)
        done_runs = sum(store.is_done(args.sweep, t.id) for t in todo)
        started = args.sweep / "load.txt"
        load_start = float(started.read_text()) if started.is_file() else load0
        info = {**timing(args.sweep, wall, args.workers, backend, (load_start, load0)), "complete": done_runs,
                "of": len(todo)}
        failed = 0
    else:
        command = ["python", "docs/make_reproduction.py", *(["--runs", str(args.runs)] if args.runs else []),
                   *(["--duration", f"{args.duration:g}"] if args.duration else []), "--sweep", str(args.sweep)]
        done = run_sweep(todo, args.sweep, where, quiet=args.quiet, command=command)
        wall = time.perf_counter() - start
        info = timing(args.sweep, wall, args.workers, type(where).__name__, (load0, os.getloadavg()[0]))
        info.update(skipped=done.skipped, failed=done.failed, complete=done.total - done.failed, of=done.total)
        failed = done.failed
    shutil.rmtree(OUT / "figures", ignore_errors=True)  # no figure left from an earlier, different sweep
    make_report(args.sweep, OUT)
    (OUT / "timing.json").write_text(json.dumps(info, indent=2) + "\n")
    report = (OUT / "report.md").read_text()
    DOC.write_text(splice(DOC.read_text(), generated(report, info, commit, args.runs)))
    print(f"{info['complete']} of {info['of']} runs complete ({failed} failed) in {wall / 60:.1f} min; "
          f"wrote {DOC.relative_to(ROOT)} and {OUT.relative_to(ROOT)}/")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
