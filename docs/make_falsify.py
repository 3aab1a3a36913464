"""The paired study of docs/falsify.md: CMA-ES against random search at the same budget, restart by restart.

    python docs/make_falsify.py perturbation --case vi --budget 200 --restarts 5 --out runs/falsify-vi
    python docs/make_falsify.py recharging --noise 0.01,0.05 --budget 50 --restarts 5 --out runs/falsify-recharging

Restart k runs `covmj falsify ... --method random --seed k` and `... --method cmaes --seed k`. CMA-ES starts from
the first quarter of the random search's points (the same seed draws the same points), so its folder starts with a
copy of the random search's stored runs: those are not run twice. Prints the table of the docs and writes
OUT/study.json. Other options go to every `covmj falsify` call (e.g. `--workers 2`).
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
import time
from pathlib import Path


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("scenario")
    p.add_argument("--case")
    p.add_argument("--budget", type=int, default=200)
    p.add_argument("--restarts", type=int, default=5)
    p.add_argument("--physics", default="kinematic")
    p.add_argument("--noise")
    p.add_argument("--confirm", type=int, default=5)
    p.add_argument("--out", type=Path, required=True)
    args, extra = p.parse_known_args()
    rows = []
    for k in range(args.restarts):
        found = {}
        for method in ("random", "cmaes"):
            out = args.out / f"{method}-{k}"
            if method == "cmaes" and not out.exists():
                (out / "candidates").mkdir(parents=True)
                for f in (args.out / f"random-{k}" / "candidates").glob("*.json"):
                    shutil.copy2(f, out / "candidates" / f.name)
                shutil.copy2(args.out / f"random-{k}" / "falsify.json", out / "falsify.json")
            cmd = [sys.executable, "-m", "covmj", "falsify", args.scenario, "--budget", str(args.budget), "--physics",
                   args.physics, "--method", method, "--seed", str(k), "--quiet", "--out", str(out),
                   "--confirm", str(args.confirm if method == "cmaes" else 0)]
            cmd += (["--case", args.case] if args.case else []) + (["--noise", args.noise] if args.noise else [])
            start, load = time.perf_counter(), os.getloadavg()[0]
            done = subprocess.run(cmd + extra, capture_output=True, text=True)
            if done.returncode not in (0, 1):
                print(done.stderr, file=sys.stderr)
                return done.returncode
            rep = json.loads((out / "worst.json").read_text())
            found[method] = {"min_clearance_m": rep["worst"]["min_clearance_m"], "collisions": rep["worst"]["collisions"],
                             "by_cause": rep["worst"]["by_cause"], "reproduced": rep["replay"]["reproduced"],
                             "wall_s": round(time.perf_counter() - start, 1), "ran": rep["search"]["ran"],
                             "cpu_s": rep["search"]["cpu_s"], "load": round(load, 1),
                             "runs_with_contact": sum(1 for line in (out / "search.csv").read_text().splitlines()[1:]
                                                      if line.split(",")[1] != "confirm" and line.split(",")[6] not in ("", "0")),
                             "confirmed": rep["confirmed"]}
            print(f"restart {k} {method}: {found[method]['min_clearance_m']:.4g} m, {found[method]['collisions']} "
                  f"onsets, {found[method]['wall_s']} s (load {load:.1f})", file=sys.stderr, flush=True)
        rows.append(found)
    (args.out / "study.json").write_text(json.dumps(rows, indent=2) + "\n")
    print(table(rows))
    return 0


def table(rows: list[dict]) -> str:
    lines = ["| restart (seed) | random: min clearance, onsets (runs with contact) | CMA-ES: min clearance, onsets "
             "(runs with contact) | lower | best CMA-ES runs with contact under MuJoCo |",
             "|---|---|---|---|---|"]
    wins = 0
    for k, r in enumerate(rows):
        a, b = r["random"], r["cmaes"]
        win = b["min_clearance_m"] < a["min_clearance_m"]
        wins += win
        lower = "CMA-ES" if win else ("tie" if b["min_clearance_m"] == a["min_clearance_m"] else "random")
        survive = sum(1 for c in b["confirmed"] if c["mujoco"].get("collisions"))
        lines.append(f"| {k} | {a['min_clearance_m'] * 1000:.1f} mm, {a['collisions']} ({a['runs_with_contact']}) | "
                     f"{b['min_clearance_m'] * 1000:.1f} mm, {b['collisions']} ({b['runs_with_contact']}) | "
                     f"{lower} | {survive} of {len(b['confirmed'])} |")
    lines.append(f"\nCMA-ES lower in {wins} of {len(rows)} restarts.")
    return "\n".join(lines)


if __name__ == "__main__":
    sys.exit(main())
