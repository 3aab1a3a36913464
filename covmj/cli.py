"""The ``covmj`` command line: run scenarios headless, write composed worlds, list what is bundled."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Sequence

from covmj.scenario import ScenarioError, bundled_scenarios, load_scenario


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="covmj", description="Multi-robot coverage with reciprocal collision "
                                     "avoidance on MuJoCo physics.")
    sub = parser.add_subparsers(dest="command", required=True)

    run = sub.add_parser("run", help="run a scenario headless and write summary.json + run.npz",
                         description="Run a scenario headless; print a summary table; write DIR/summary.json, "
                         "DIR/run.npz (and DIR/video.mp4 with --video; set MUJOCO_GL=egl when headless).")
    run.add_argument("scenario", help="a scenario file, or the name of a bundled one (see `covmj list`)")
    run.add_argument("--case", help="a named case of the scenario file ([cases.NAME])")
    run.add_argument("--seed", type=int, default=None, help="random seed (default: the file's scenario.seed)")
    run.add_argument("--duration", type=float, default=None, help="simulated seconds (default: the file's)")
    run.add_argument("--no-avoidance", action="store_true", help="send preferred velocities straight to tracking")
    run.add_argument("--out", type=Path, default=None, help="output folder (default: runs/<scenario>[-case]-s<seed>)")
    run.add_argument("--video", action="store_true", help="also render DIR/video.mp4 from the top camera")
    run.add_argument("--video-every", type=int, default=4,
                     help="render one frame per N control ticks (default 4: 20 fps at 4x real time)")
    run.add_argument("--quiet", action="store_true", help="no progress bar")

    mjcf = sub.add_parser("mjcf", help="write the composed MuJoCo world of a scenario (for python -m mujoco.viewer)")
    mjcf.add_argument("scenario")
    mjcf.add_argument("--case")
    mjcf.add_argument("--seed", type=int, default=None)
    mjcf.add_argument("-o", "--output", type=Path, required=True, help="the .xml file to write")

    sub.add_parser("list", help="list the bundled scenarios and their cases")
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    try:
        if args.command == "list":
            return _list()
        scenario = load_scenario(args.scenario, case=args.case)
        if args.command == "mjcf":
            return _mjcf(scenario, args)
        return _run(scenario, args)
    except (ScenarioError, ValueError) as err:
        print(f"covmj: error: {err}", file=sys.stderr)
        return 2


def _list() -> int:
    for path in bundled_scenarios():
        scenario = load_scenario(path)
        cases = f"  cases: {', '.join(scenario.cases)}" if scenario.cases else ""
        print(f"{path.stem:<20} {scenario.scenario.description}{cases}")
    return 0


def _mjcf(scenario, args) -> int:
    from covmj.sim import Simulation

    sim = Simulation(scenario, seed=args.seed)
    args.output.parent.mkdir(parents=True, exist_ok=True)
    args.output.write_text(sim.world.to_xml())
    print(f"wrote {args.output} ({sim.world.n} agents); view it with: python -m mujoco.viewer --mjcf={args.output}")
    return 0


def _run(scenario, args) -> int:
    from covmj.sim import Simulation

    sim = Simulation(scenario, seed=args.seed, avoidance=False if args.no_avoidance else None,
                     duration=args.duration)
    label = scenario.name + (f"-{scenario.case}" if scenario.case else "") + f"-s{sim.seed}"
    out = args.out if args.out is not None else Path("runs") / label
    video = None
    if args.video:
        from covmj.physics.render import VideoRecorder

        video = VideoRecorder(sim.world, out / "video.mp4", every=args.video_every)
        sim.listeners.append(video)
    try:
        result = sim.run(progress=not args.quiet)
    finally:
        if video is not None:
            video.close()
    result.write(out)
    print(format_summary(result.summary))
    print(f"wrote {out / 'summary.json'}, {out / 'run.npz'}" + (f", {out / 'video.mp4'}" if video else ""))
    return 0


def format_summary(summary: dict) -> str:
    """Return the end-of-run table printed by ``covmj run``."""
    col = summary["collisions"]
    kinds = ", ".join(f"{k} {v}" for k, v in col["by_kind"].items()) or "none"
    rows = [
        ("scenario", f"{summary['scenario']}" + (f" (case {summary['case']})" if summary["case"] else "")),
        ("seed / avoidance", f"{summary['seed']} / {'on' if summary['avoidance'] else 'off'}"),
        ("agents", summary["agents"]),
        ("simulated / wall", f"{summary['sim_time_s']:.1f} s / {summary['wall_time_s']:.1f} s "
                             f"(x{summary['real_time_factor'] or 0:.1f} real time)"),
        ("collisions", f"{col['total']} ({kinds})"),
        ("min clearance", _num(summary["min_clearance_m"], "m")),
        ("boundary violations", summary["boundary_violations"]),
        ("coverage H / bound", _num(summary["coverage_ratio_final"], "")),
        ("converged at", _num(summary["coverage_converged_at_s"], "s")),
    ]
    for key, value in summary["metrics"].items():
        rows.append((key.replace("_", " "), value))
    width = max(len(k) for k, _ in rows)
    return "\n".join(f"  {k:<{width}}  {v}" for k, v in rows)


def _num(value, unit: str) -> str:
    return "n/a" if value is None else f"{value:.4g} {unit}".rstrip()


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
