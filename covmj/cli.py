"""The ``covmj`` command line: run scenarios headless, render recorded runs, write composed worlds, list what is bundled."""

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
    run.add_argument("--video", action="store_true", help="also render DIR/video.mp4 (options below)")
    _video_options(run)
    run.add_argument("--quiet", action="store_true", help="no progress bar")

    render = sub.add_parser("render", help="render a recorded run (DIR/run.npz + summary.json) to a video",
                            description="Re-render a run written by `covmj run` from its run.npz and summary.json: "
                            "the same frames as `covmj run --video` (set MUJOCO_GL=egl when headless).")
    render.add_argument("run_dir", type=Path, help="a folder written by `covmj run`")
    render.add_argument("--out", type=Path, default=None, help="the .mp4 or .gif to write (default: RUN_DIR/video.mp4)")
    _video_options(render)

    mjcf = sub.add_parser("mjcf", help="write the composed MuJoCo world of a scenario (for python -m mujoco.viewer)")
    mjcf.add_argument("scenario")
    mjcf.add_argument("--case")
    mjcf.add_argument("--seed", type=int, default=None)
    mjcf.add_argument("-o", "--output", type=Path, required=True, help="the .xml file to write")

    sub.add_parser("list", help="list the bundled scenarios and their cases")
    return parser


def _video_options(parser: argparse.ArgumentParser) -> None:
    """The options every video takes (``covmj.physics.render.VideoOptions``)."""
    g = parser.add_argument_group("video")
    g.add_argument("--overlays", default="all", help="comma list of cells,velocities,trails,states,collisions,caption; "
                   "'all' (default: those that apply) or 'none'")
    g.add_argument("--camera", default="top", choices=("top", "perspective"), help="camera (default top)")
    g.add_argument("--width", type=int, default=640, help="frame width in pixels (default 640)")
    g.add_argument("--height", type=int, default=360, help="frame height in pixels (default 360)")
    g.add_argument("--speed", type=float, default=4.0,
                   help="playback speed-up over simulated time (default 4); the frame rate follows from it and the "
                   "control period (at most 25 fps)")


def _video(args):
    from covmj.physics.render import VideoOptions

    return VideoOptions(width=args.width, height=args.height, speed=args.speed, camera=args.camera,
                        overlays=args.overlays)


def main(argv: Sequence[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    try:
        if args.command == "list":
            return _list()
        if args.command == "render":
            return _render(args)
        scenario = load_scenario(args.scenario, case=args.case)
        if args.command == "mjcf":
            return _mjcf(scenario, args)
        return _run(scenario, args)
    except (ScenarioError, ValueError) as err:
        return _error(err)
    except RuntimeError as err:  # ``import mujoco`` refuses a MUJOCO_GL it does not know
        if "MUJOCO_GL" not in str(err):
            raise
        return _error(f"{str(err).strip().splitlines()[0]}; expected egl (headless), osmesa (software) or "
                      "glfw (with a display)")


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
        from covmj.physics.render import RenderError, VideoRecorder

        # A view of the run built from the scenario and seed; it reads the tick records and the events only.
        try:
            video = VideoRecorder(scenario, sim.seed, out / "video.mp4", _video(args), events=sim.events)
        except RenderError as err:
            return _error(err)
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


def _render(args) -> int:
    from covmj.physics.render import RenderError, render_run

    try:
        path = render_run(args.run_dir, args.out, _video(args))
    except RenderError as err:
        return _error(err)
    print(f"wrote {path}")
    return 0


def _error(err: Exception | str) -> int:
    print(f"covmj: error: {err}", file=sys.stderr)
    return 2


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
