"""Regenerate docs/reproduction.md: the whole reproduction, one command, every table and explanation from its runs.

    python docs/make_reproduction.py [--runs N] [--duration S] [--workers K] [--ray [ADDRESS]] [--sweep DIR]
                                     [--physics kinematic mujoco] [--plan] [--report-only [--from DIR]]

Runs (as ``covmj sweep`` would, into one resumable folder, default ``/tmp/covmj-reproduction``) the studies of
``STUDY``: the paper's counts for §4.1-§4.4 (recharging with 15 paired seeds, the paper's 10 plus 5), the §3.3
dense team, §4.4 with the obstacles after convergence (phase 2, as the paper frames it), (i) and (vi) run for
80 s, and the sensitivity of §4.4 to the square's size and the obstacles' speed; each under the columns of the
claims ledger: (paper method, kinematic), (paper method, MuJoCo), (covmj's method, MuJoCo). The kinematic
columns run once the kinematic plant exists (``physics.plant = "kinematic"``); until then they read "pending
plant". Then it archives the runs (``docs/data/runs.csv`` and ``curves.jsonl``, from which ``covmj report
docs/data`` regenerates every table), writes ``covmj report`` into ``docs/figures/reproduction/`` and replaces
the generated parts of docs/reproduction.md: the claims ledger at the top, the results and the explanations,
and the collision study's tables (from ``docs/data/collision_study.jsonl``). ``--runs N`` / ``--duration S``
make a quick check (written to the sweep folder only, not to docs/); ``--plan`` prints the tasks and their
estimated CPU time and stops; the same command again resumes, skipping finished runs.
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
from collections import Counter
from dataclasses import dataclass
from datetime import datetime, timezone
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from covmj.experiments import archive, backends, explain, ledger, presets, store, tasks  # noqa: E402
from covmj.experiments.labels import label_groups  # noqa: E402
from covmj.experiments.report import make_report  # noqa: E402
from covmj.experiments.sweep import SweepInterrupted, run_sweep  # noqa: E402

DOC = ROOT / "docs" / "reproduction.md"
OUT = ROOT / "docs" / "figures" / "reproduction"
DATA = ROOT / "docs" / "data"
STUDY_JSONL = DATA / "collision_study.jsonl"
BLOCKS = {  # name -> (begin, end) markers in docs/reproduction.md
    "ledger": ("<!-- LEDGER: begin (docs/make_reproduction.py) -->", "<!-- LEDGER: end -->"),
    "results": ("<!-- GENERATED: begin (docs/make_reproduction.py) -->", "<!-- GENERATED: end -->"),
    "study": ("<!-- STUDY: begin (docs/make_reproduction.py) -->", "<!-- STUDY: end -->"),
}
PAPER_KIN, PAPER_MJ, COVMJ_MJ = ledger.COLUMNS
ALL = ledger.COLUMNS
SQUARE_12 = "mission_space.polygon=[[0.0, 0.0], [1.2, 0.0], [1.2, 1.2], [0.0, 1.2]]"


@dataclass(frozen=True)
class Study:
    """One block of runs: a scenario's cases, avoidance, seeds, swept keys and duration, under some columns."""

    scenario: str
    cases: tuple[str | None, ...]
    avoidance: str
    runs: int
    columns: tuple[tuple[str, str], ...] = ALL
    sets: tuple[str, ...] = ()
    duration: float | None = None
    why: str = ""


STUDY = (
    Study("recharging", (None,), "both", 15, why="§4.1: the paper's 10 runs each with and without avoidance, "
          "plus 5: 15 paired seeds (the same seed is the same start) for Fig. 3f and the physics question"),
    Study("perturbation", ("i", "ii", "iii", "iv", "v", "vi"), "on", 15, why="§4.4, Fig. 5: the paper's 15 runs "
          "per case"),
    Study("push_through", (None,), "on", 10, why="§4.2 (the paper gives no count)"),
    Study("sweeping", (None,), "on", 10, why="§4.3 (the paper gives no count)"),
    Study("dense_holonomic", (None,), "both", 15, why="§3.3's bound where ORCA binds; without avoidance to show "
          "that it does"),
    Study("perturbation", ("i", "iii", "iv", "v", "vi"), "on", 15, sets=("obstacles.after_convergence_of=robots",),
          duration=80.0, why="§4.4 as the paper frames it (phase 2): the same injection, starting once the team "
          "converged (about 35 s in), 20 s of it, then settling"),
    Study("perturbation", ("i", "vi"), "on", 15, duration=80.0, why="the run-length question: (vi) against (i) at "
          "40 s and at 80 s"),
    Study("perturbation", ("i", "vi"), "on", 15, sets=(SQUARE_12,), why="sensitivity: the 1.2 m square of §4.1 and "
          "§4.3 (the paper gives none for §4.4; covmj's is 2 m)"),
    Study("perturbation", ("i", "vi"), "on", 15, sets=("obstacles.speed=0.06,0.24",), why="sensitivity: obstacles "
          "at half and twice covmj's 0.12 m/s (the robots' top speed is the e-puck's 0.13 m/s, so the robots are "
          "faster, then slower than the obstacles)"),
)

#: CPU seconds per simulated second of one run on MuJoCo (measured on this machine, one core, covmj at the
#: commit that added this table; load 8: an idle core is not slower; the 730 MuJoCo runs of the reproduction at
#: 4c92191 took 1050 CPU-s against 1262 estimated), and what a kinematic run costs against a MuJoCo one: 0.65 is
#: the issue's bound (its plant at most a tenth of MuJoCo's, which is 35-40 % of a tick); a 3-seed, 20 s check
#: on main's plant measured 0.32 (perturbation), 0.37 (dense), 0.56 (recharging), so the estimate is high.
CPU_PER_SIM_S = {"recharging": 0.024, "perturbation": 0.024, "push_through": 0.035, "sweeping": 0.032,
                 "dense_holonomic": 0.017}
KINEMATIC_FACTOR = 0.65


def expand(study: Study, preset: str, physics: str, runs: int | None, duration: float | None) -> list[tasks.Task]:
    """The study's tasks under one column. Physics is a swept key (``physics.plant``) for plants other than
    MuJoCo, so MuJoCo's runs keep the ids they had before a plant was chosen."""
    sets = list(study.sets) + ([f"physics.plant={physics}"] if physics != "mujoco" else [])
    return tasks.expand(study.scenario, cases=list(study.cases), preset_names=[preset], avoidance=study.avoidance,
                        sets=sets, runs=runs or study.runs, duration=duration or study.duration)


def study_tasks(runs: int | None, duration: float | None, plants: set[str]) -> tuple[list[tasks.Task], list[str]]:
    """Every task of the study (longest first, so a pool ends with short runs) and the columns skipped."""
    todo, skipped = [], []
    for study in STUDY:
        for preset, physics in study.columns:
            if physics not in plants:
                skipped.append(f"{study.scenario} {'/'.join(c or 'base' for c in study.cases)} ({preset}, {physics})")
                continue
            todo += expand(study, preset, physics, runs, duration)
    seen: dict[str, tasks.Task] = {}
    for t in todo:  # two studies may share a setting (e.g. (i) at 40 s): one run each
        seen.setdefault(t.id, t)
    return sorted(seen.values(), key=lambda t: -estimate(t)), skipped


def estimate(t: tasks.Task) -> float:
    """Estimated CPU seconds of a task (``CPU_PER_SIM_S``, ``KINEMATIC_FACTOR``)."""
    seconds = t.duration or tasks.load_scenario(t.scenario).duration
    factor = KINEMATIC_FACTOR if t.params.get("physics.plant") == "kinematic" else 1.0
    return CPU_PER_SIM_S.get(t.name, 0.03) * seconds * factor


def plan(todo: list[tasks.Task], workers: int) -> str:
    by = Counter()
    runs = Counter()
    for t in todo:
        key = (t.name, t.preset, t.params.get("physics.plant", "mujoco"))
        by[key] += estimate(t)
        runs[key] += 1
    lines = [f"{n:>4} runs {s:>7.0f} CPU-s  {k[0]} ({k[1]}, {k[2]})" for k, s in sorted(by.items()) for n in [runs[k]]]
    total = sum(by.values())
    lines.append(f"{len(todo)} runs, about {total:.0f} CPU-s: {total / workers / 60:.1f} min on {workers} idle cores")
    return "\n".join(lines)


def timing(sweep: Path, wall: float, workers: int, backend: str, load: tuple[float, float]) -> dict:
    """What the study cost: wall time, CPU and wall time inside the runs, per-run overhead, the idle estimate."""
    recs = [json.loads(p.read_text()) for p in (sweep / "runs").glob("*/task.json")]
    summaries = [json.loads(p.read_text()) for p in (sweep / "runs").glob("*/summary.json")]
    task_wall = sum(r["task_wall_s"] for r in recs)
    task_cpu = sum(r.get("task_cpu_s", 0.0) for r in recs)
    loop = sum(s["wall_time_s"] for s in summaries)
    return {"runs": len(recs), "backend": backend, "workers": workers, "wall_s": round(wall, 1),
            "task_wall_s": round(task_wall, 1), "task_cpu_s": round(task_cpu, 1), "loop_wall_s": round(loop, 1),
            "driver_overhead_per_run_s": round((wall * workers - task_wall) / max(len(recs), 1), 3),
            "load_overhead_fraction": round((task_wall - loop) / task_wall, 4) if task_wall else None,
            "idle_estimate_s": round(task_cpu / workers, 1), "load_average": [round(x, 2) for x in load],
            "cpus": os.cpu_count(), "machine": platform.machine(),
            "date": datetime.now(timezone.utc).isoformat(timespec="minutes")}


def sweep_commit(sweep: Path, fresh: bool) -> str:
    """The covmj commit the sweep's runs run on: HEAD (``+modified`` when covmj/ or scenarios/ differ from it)
    for a fresh run, else what ``record_start`` wrote into the folder when they ran."""
    path = sweep / "commit.txt"
    if fresh or not path.is_file():
        head = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=ROOT, capture_output=True, text=True)
        dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no", "covmj", "scenarios"],
                               cwd=ROOT, capture_output=True, text=True).stdout.strip()
        return (head.stdout.strip() or "unknown") + ("+modified" if dirty and fresh else "")
    return path.read_text().strip()


def record_start(sweep: Path, commit: str, load: float) -> None:
    """Keep the commit and the load of a run's start in its folder (once ``covmj sweep`` made it a sweep folder,
    which refuses to start in a folder holding other files)."""
    (sweep / "commit.txt").write_text(commit + "\n")
    (sweep / "load.txt").write_text(f"{load:.2f}\n")


def sweep_wall(sweep: Path) -> tuple[float, str, int]:
    """Wall time of the folder's last invocation (so far, while it still runs), its backend, the runs it skipped."""
    last = json.loads((sweep / "manifest.json").read_text())["invocations"][-1]
    if "wall_s" in last:
        return last["wall_s"], last["backend"], int(last.get("skipped", 0))
    started = datetime.fromisoformat(last["started"])
    return (datetime.now(timezone.utc) - started).total_seconds(), last["backend"], int(last.get("skipped", 0))


def splice(doc: str, block: str, part: str) -> str:
    """Replace the text between a block's markers (or add the block: the ledger first, the others last)."""
    begin, end = BLOCKS[block]
    part = f"{begin}\n\n{part.strip()}\n\n{end}"
    if begin in doc and end in doc:
        head, rest = doc.split(begin, 1)
        return head + part + rest.split(end, 1)[1]
    if block == "ledger":
        title, _, rest = doc.partition("\n")
        return f"{title}\n\n{part}\n{rest}"
    return doc.rstrip() + "\n\n" + part + "\n"


def ledger_part(groups: list, commit: str, info: dict, kinematic: bool, scale: str) -> str:
    return "\n".join([
        "## Claims ledger", "",
        f"Generated by `python docs/make_reproduction.py` from its runs at covmj commit `{commit}` ({scale}; "
        f"{info['date']}): every claim of §3.3 and §4.1–§4.4 as the paper states it, with the paper's number, ours "
        "under the paper's method on the paper's kinematic physics and on MuJoCo, and under covmj's method on "
        "MuJoCo, the statistic, and a verdict per column (where the columns differ the verdict names them). "
        "Orderings are paired on seeds (the same seed is the same start), counts exact; \"not reproduced\" "
        "includes \"no difference shown\" where the paper reports one. The runs are archived in "
        "[data/runs.csv](data/runs.csv) (`covmj report docs/data` regenerates every table)."
        + ("" if kinematic else " **The kinematic plant has not landed yet: its column reads \"pending plant\".**"),
        "", ledger.ledger(groups, kinematic_available=kinematic)])


def results_part(report: str, groups: list, info: dict, commit: str, scale: str, kinematic: bool,
                 skipped: list[str]) -> str:
    body = report.split("\n", 1)[1]
    body = re.sub(r"^## Claims ledger\n.*?(?=^## )", "", body, flags=re.M | re.S)  # at the top already
    body = re.sub(r"^## ", "### ", body, flags=re.M)
    body = body.replace("](figures/", "](figures/reproduction/figures/")
    studies = "\n".join(f"- `{s.scenario}` {', '.join(c or 'base' for c in s.cases)}"
                        f"{' with ' + ', '.join(s.sets) if s.sets else ''}{f', {s.duration:g} s' if s.duration else ''}"
                        f", {s.runs} seeds, avoidance {s.avoidance}: {s.why}" for s in STUDY)
    parts = [
        f"Generated by `python docs/make_reproduction.py` on {info['date']} at covmj commit `{commit}`: "
        f"{info['runs']} runs at {scale}. {info['backend']} with {info['workers']} workers on {info['cpus']} CPUs: "
        f"**{info['wall_s'] / 60:.1f} min** wall"
        + (f" for the last invocation, which ran {info['runs'] - info['skipped']} of them (the others were complete "
           "from an earlier one)" if info.get("skipped") else "")
        + f", load average {info['load_average'][0]} at the start and "
        f"{info['load_average'][1]} at the end (the machine was shared). The runs took "
        f"{info['task_cpu_s'] / 60:.1f} CPU-min: an idle {info['workers']}-core machine needs about "
        f"{info['idle_estimate_s'] / 60:.1f} min for them. Figures and the full report: "
        f"[figures/reproduction/report.md](figures/reproduction/report.md); timing in "
        f"[figures/reproduction/timing.json](figures/reproduction/timing.json).", "",
        "What ran (each under the ledger's three columns unless skipped below):", "", studies, ""]
    if skipped:
        parts += ["Not run: " + "; ".join(skipped) + (" (the kinematic plant has not landed)." if not kinematic else
                                                      "."), ""]
    parts += ["### Why recharging's Fig. 3f ordering differs", "",
              explain.recharging_physics(groups, kinematic), "",
              "### §4.4: does the ordering need a longer run?", "", explain.run_length(groups), "",
              "### §4.4 across variants: phase 2, the square, the obstacles' speed", "",
              explain.orderings_by_variant(groups), "", body.strip()]
    return "\n".join(parts)


def study_part() -> str:
    from benchmarks import collision_study

    if not STUDY_JSONL.is_file():
        return "No collision study archived (docs/data/collision_study.jsonl)."
    rows = [json.loads(line) for line in STUDY_JSONL.read_text().splitlines() if line.strip()]
    return ("The tables below are `python benchmarks/collision_study.py --report docs/data/collision_study.jsonl`, "
            "generated from the archived rows.\n\n" + collision_study.report(rows))


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--runs", type=int, default=None, help="seeds per setting (default: each study's)")
    parser.add_argument("--workers", type=int, default=os.cpu_count() or 1)
    parser.add_argument("--ray", nargs="?", const="", default=None, metavar="ADDRESS")
    parser.add_argument("--duration", type=float, default=None, help="simulated seconds of every run "
                        "(default: each study's; shorter only to check the command)")
    parser.add_argument("--physics", nargs="+", default=list(presets.PLANTS), choices=presets.PLANTS,
                        help="the plants to run (default both; a plant that has not landed is skipped)")
    parser.add_argument("--plan", action="store_true", help="print the tasks' estimated CPU time and stop")
    parser.add_argument("--report-only", action="store_true",
                        help="no runs: regenerate the report and the document from the folder's complete runs")
    parser.add_argument("--from", dest="source", type=Path, default=None,
                        help="with --report-only: the folder to read (a sweep folder or docs/data)")
    parser.add_argument("--sweep", type=Path, default=Path("/tmp/covmj-reproduction"), help="the sweep folder")
    parser.add_argument("--quiet", action="store_true")
    args = parser.parse_args(argv)
    check = args.runs is not None or args.duration is not None
    kinematic = presets.plant_available("kinematic")
    plants = {p for p in args.physics if presets.plant_available(p)}
    todo, skipped = study_tasks(args.runs, args.duration, plants)
    if args.plan:
        print(plan(todo, args.workers) + ("\nskipped: " + "; ".join(skipped) if skipped else ""))
        return 0
    source = args.source or args.sweep
    commit = sweep_commit(args.sweep, fresh=not args.report_only)
    if args.report_only and args.source is not None and (args.source / archive.TABLE).is_file():
        recorded = {str(r.get("commit")) for r in archive.read_table(args.source / archive.TABLE) if r.get("commit")}
        commit = ", ".join(sorted(recorded)) or commit  # what the archived runs ran on
    load0 = os.getloadavg()[0]
    start = time.perf_counter()
    failed = 0
    if args.report_only:
        wall, backend, skipped_runs = sweep_wall(args.sweep) if (args.sweep / "manifest.json").is_file() else \
            (0.0, "archive", 0)
        started = args.sweep / "load.txt"
        load_start = float(started.read_text()) if started.is_file() else load0
        info = timing(args.sweep, wall, args.workers, backend, (load_start, load0))
        info.update(complete=sum(store.is_done(args.sweep, t.id) for t in todo), of=len(todo), skipped=skipped_runs)
    else:
        where = backends.backend(args.workers, ray=args.ray is not None, address=args.ray or None)
        command = ["python", "docs/make_reproduction.py", *(["--runs", str(args.runs)] if args.runs else []),
                   *(["--duration", f"{args.duration:g}"] if args.duration else []), "--sweep", str(args.sweep)]
        try:
            done = run_sweep(todo, args.sweep, where, quiet=args.quiet, command=command)
        except SweepInterrupted as err:  # the sweep folder keeps what is complete; the same command resumes
            print(f"make_reproduction: {err}", file=sys.stderr)
            return 130
        finally:
            if (args.sweep / "manifest.json").is_file():
                record_start(args.sweep, commit, load0)
        wall = time.perf_counter() - start
        info = timing(args.sweep, wall, args.workers, type(where).__name__, (load0, os.getloadavg()[0]))
        info.update(skipped=done.skipped, failed=done.failed, complete=done.total - done.failed, of=done.total)
        failed = done.failed
        if not check:  # the archive holds the reproduction, never a quick check
            archive.write(args.sweep, DATA, extra={"commit": commit})
    scale = "each study's counts" if not check else (
        (f"{args.runs} seeds per setting" if args.runs else "each study's seeds")
        + (f", {args.duration:g} s runs" if args.duration else "") + " (a reduced check)")
    if info.get("complete", info["runs"]) < info.get("of", info["runs"]):
        scale += f", {info['complete']} of {info['of']} runs complete"
    out = OUT if not check else args.sweep / "report"
    shutil.rmtree(out / "figures", ignore_errors=True)  # no figure left from an earlier, different sweep
    make_report(source, out)
    if out == OUT:  # the repository keeps the PNGs the documents show, not their SVG twins (twice the size)
        for svg in (out / "figures").glob("*.svg"):
            svg.unlink()
    (out / "timing.json").write_text(json.dumps(info, indent=2) + "\n")
    groups, _ = archive.load(source)
    label_groups(groups)
    report = (out / "report.md").read_text()
    doc = DOC.read_text()
    doc = splice(doc, "ledger", ledger_part(groups, commit, info, kinematic, scale))
    doc = splice(doc, "results", results_part(report, groups, info, commit, scale, kinematic, skipped))
    doc = splice(doc, "study", study_part())
    target = DOC if not check else args.sweep / "reproduction.md"
    target.write_text(doc)
    print(f"{info.get('complete', info['runs'])} of {info.get('of', info['runs'])} runs complete ({failed} failed) "
          f"in {wall / 60:.1f} min; wrote {target} and {out}/")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
