"""The ``covmj`` command line: run scenarios headless, render recorded runs, write composed worlds, list what is bundled.

``main`` turns SIGINT and SIGTERM into one-line interrupts before anything heavy is imported: this module
imports only the standard library and ``covmj.atomic`` / ``covmj.checks`` at the top; the scenario reader,
the simulation and MuJoCo load inside the commands.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import signal
import sys
import tempfile
import threading
import warnings
from contextlib import contextmanager
from pathlib import Path
from typing import Any, Iterator, Sequence

from covmj import __version__, atomic, checks
from covmj.atomic import deferred_interrupts

PLANTS = ("mujoco", "kinematic")  # covmj.plant.PLANTS, spelled here so that the parser imports nothing heavy


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="covmj", description="Multi-robot coverage with reciprocal collision "
                                     "avoidance on MuJoCo physics.")
    parser.add_argument("--version", action="version", version=f"covmj {__version__}")
    sub = parser.add_subparsers(dest="command", required=True)

    run = sub.add_parser("run", help="run a scenario headless and write summary.json + run.npz",
                         description="Run a scenario headless; print a summary table; write DIR/summary.json, "
                         "DIR/run.npz (and DIR/video.mp4 with --video; set MUJOCO_GL=egl when headless).")
    run.add_argument("scenario", help="a scenario file, or the name of a bundled one (see `covmj list`)")
    run.add_argument("--case", help="a named case of the scenario file ([cases.NAME])")
    run.add_argument("--seed", type=int, default=None, help="random seed (default: the file's scenario.seed)")
    run.add_argument("--duration", type=float, default=None, help="simulated seconds (default: the file's)")
    run.add_argument("--no-avoidance", action="store_true", help="send preferred velocities straight to tracking")
    run.add_argument("--physics", choices=PLANTS, default=None,
                     help="the plant: mujoco (bodies, torques, contacts) or kinematic (the paper's: agents move as "
                          "commanded, overlaps count); default: the file's physics.plant")
    run.add_argument("--out", type=Path, default=None, help="output folder (default: runs/<scenario>[-case]-s<seed>)")
    run.add_argument("--video", action="store_true", help="also render DIR/video.mp4 (video options below)")
    _video_options(run)
    run.add_argument("--quiet", action="store_true", help="no progress bar (there is none when stderr is not a "
                     "terminal) and no notices")
    run.add_argument("--json", action="store_true", help="print the summary as JSON on stdout instead of the table")

    render = sub.add_parser("render", help="render a recorded run (DIR/run.npz + summary.json) to a video",
                            description="Re-render a run written by `covmj run` from its run.npz and summary.json: "
                            "the same frames as `covmj run --video` (set MUJOCO_GL=egl when headless).")
    render.add_argument("run_dir", type=Path, help="a folder written by `covmj run`")
    render.add_argument("--out", type=Path, default=None, help="the .mp4 or .gif to write (default: RUN_DIR/video.mp4)")
    _video_options(render)
    render.add_argument("--quiet", action="store_true", help="no progress bar (none either when stderr is not a "
                        "terminal)")

    mjcf = sub.add_parser("mjcf", help="write the composed MuJoCo world of a scenario (for python -m mujoco.viewer)")
    mjcf.add_argument("scenario")
    mjcf.add_argument("--case")
    mjcf.add_argument("--seed", type=int, default=None)
    mjcf.add_argument("-o", "--output", type=Path, required=True, help="the .xml file to write")

    listing = sub.add_parser("list", help="list the bundled scenarios and their cases")
    listing.add_argument("--json", action="store_true", help="print the list as JSON on stdout")
    _experiment_parsers(sub)
    _falsify_parser(sub)
    return parser


def _video_options(parser: argparse.ArgumentParser) -> None:
    """The options every video takes (``covmj.render.VideoOptions``)."""
    g = parser.add_argument_group("video")
    g.add_argument("--overlays", default="all", help="comma list of cells,velocities,trails,states,collisions,caption; "
                   "'all' (default: those that apply) or 'none'")
    g.add_argument("--camera", default="top", choices=("top", "perspective"), help="camera (default top)")
    g.add_argument("--width", type=int, default=640, help="frame width in pixels (default 640)")
    g.add_argument("--height", type=int, default=360, help="frame height in pixels (default 360)")
    g.add_argument("--speed", type=float, default=4.0,
                   help="playback speed-up over simulated time (default 4); the frame rate follows from it and the "
                   "control period (at most 25 fps)")


def _video(args: argparse.Namespace) -> Any:
    from covmj.render import VideoOptions

    return VideoOptions(width=args.width, height=args.height, speed=args.speed, camera=args.camera,
                        overlays=args.overlays)


def _experiment_parsers(sub) -> None:
    sweep = sub.add_parser("sweep", help="run many seeds, cases, presets and parameter values; resumable",
                           description="Run one task per (case, preset, avoidance, parameter values, seed) on a "
                           "local process pool or Ray; write DIR/runs/<id>/, DIR/runs.csv, DIR/manifest.json. "
                           "The same command again skips finished runs. See docs/experiments.md.")
    sweep.add_argument("scenario", help="a scenario file, or the name of a bundled one")
    sweep.add_argument("--case", action="append", default=None, metavar="NAME",
                       help="a case to run (repeatable), or 'all' (default: the base scenario)")
    sweep.add_argument("--preset", action="append", default=None, metavar="NAME",
                       help="paper or covmj (repeatable; default covmj = no overrides)")
    sweep.add_argument("--runs", type=int, required=True, help="seeds per setting")
    sweep.add_argument("--seed0", type=int, default=0, help="first seed (default 0)")
    sweep.add_argument("--avoidance", choices=("on", "off", "both"), default="on")
    sweep.add_argument("--physics", action="append", default=None, choices=PLANTS,
                       help="the plant (repeatable: each is a setting; default: the file's physics.plant)")
    sweep.add_argument("--set", action="append", default=[], metavar="KEY=V1,V2",
                       help="sweep a scenario key over values (TOML scalars), e.g. sensing.noise=0.01,0.05")
    sweep.add_argument("--duration", type=float, default=None, help="simulated seconds (default: the file's)")
    sweep.add_argument("--workers", type=int, default=None,
                       help="parallel runs (default: the CPUs, no more than the runs; at most 4 per CPU)")
    sweep.add_argument("--ray", nargs="?", const="", default=None, metavar="ADDRESS",
                       help="run on Ray: a local instance, or a cluster at ADDRESS (auto or HOST:PORT)")
    sweep.add_argument("--out", type=Path, required=True, help="the sweep folder")
    sweep.add_argument("--quiet", action="store_true", help="no progress bar")

    report = sub.add_parser("report", help="figures (PNG + SVG) and Markdown tables from a sweep folder")
    report.add_argument("sweep", type=Path, help="a folder written by covmj sweep, or an archive of one (docs/data)")
    report.add_argument("-o", "--output", type=Path, required=True, help="the folder to write")
    report.add_argument("--encounter-window", type=float, default=None, metavar="S",
                        help="also merge one pair's onsets within S seconds into encounters (besides 0.1, 0.5, 2 s)")


def _falsify_parser(sub) -> None:
    f = sub.add_parser("falsify", help="search a scenario's perturbations for the run that breaks its team; resumable",
                       description="Search the obstacle schedule (entry times, positions, speeds, radii), the noise "
                       "level and the start seed for the run with the lowest minimum clearance (or the most collision "
                       "onsets, or the highest final coverage cost); write it as DIR/worst.toml, replay it into "
                       "DIR/worst/, report in DIR/worst.json and DIR/report.md. The same command again resumes. "
                       "See docs/falsify.md.")
    f.add_argument("scenario", help="a scenario file, or the name of a bundled one")
    f.add_argument("--case", help="a named case of the scenario file ([cases.NAME])")
    f.add_argument("--objective", default="clearance", help="clearance (default: minimise the minimum clearance), "
                   "collisions (maximise the onsets) or cost (maximise the final coverage cost)")
    f.add_argument("--budget", type=int, required=True, help="runs the search may make")
    f.add_argument("--method", default="cmaes", help="cmaes (default: CMA-ES after a random quarter) or random")
    f.add_argument("--physics", default=None, help="the plant of the search: kinematic (then the best runs are re-run "
                   "under mujoco) or mujoco; default: the file's physics.plant")
    f.add_argument("--seed", type=int, default=0, help="the search's seed (default 0): the same seed, the same search")
    f.add_argument("--seeds", type=int, default=None, help="start placement seeds searched, from the file's "
                   "scenario.seed on (default 100)")
    f.add_argument("--noise", default=None, metavar="LO,HI", help="noise levels searched, in m (default: the lowest "
                   "and highest of the file's base and cases)")
    f.add_argument("--confirm", type=int, default=None, help="best kinematic runs re-run under MuJoCo (default 5)")
    f.add_argument("--sigma", type=float, default=None, help="CMA-ES's initial step size, a fraction of every "
                   "coordinate's range (default 0.01)")
    f.add_argument("--workers", type=int, default=None, help="parallel runs (default: the CPUs; at most 4 per CPU)")
    f.add_argument("--ray", nargs="?", const="", default=None, metavar="ADDRESS",
                   help="run on Ray: a local instance, or a cluster at ADDRESS (auto or HOST:PORT)")
    f.add_argument("--emit-test", type=Path, default=None, metavar="PATH",
                   help="also write a pytest file asserting the found run's collisions")
    f.add_argument("--video", action="store_true", help="also render DIR/worst/video.mp4 (MUJOCO_GL=egl headless)")
    f.add_argument("--out", type=Path, required=True, help="the search folder")
    f.add_argument("--quiet", action="store_true", help="no progress bar")


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line; return the exit status (0 ok, 1 the run failed, 2 bad input, 130/143 interrupted).

    Every failure is one line on stderr, ``covmj: error: ...``; warnings are one line each.
    """
    args = _parser().parse_args(argv)
    state = _State()
    with _one_line_warnings(), _interrupts(state):
        try:
            return _dispatch(args, state)
        except (KeyboardInterrupt, _Terminated):
            return _interrupted(state)
        except Exception as err:
            if state.signal is not None:  # an interrupt inside an import or a C extension, re-raised as its error
                return _interrupted(state)
            if isinstance(err, ValueError):  # ScenarioError included: bad input
                _error(err)
                return 2
            if isinstance(err, RuntimeError) and "MUJOCO_GL" in str(err):  # no OpenGL backend, or an unknown one
                _error(err if "egl" in str(err) else f"{err}; expected egl (headless), osmesa (software) or glfw "
                       "(with a display)")
                return 2
            if isinstance(err, OSError):  # e.g. the disk filled while writing
                _error(f"{err.filename or ''}{': ' if err.filename else ''}{err.strerror or err}")
                return 1
            if os.environ.get("COVMJ_TRACEBACK"):  # a bug in covmj: still one line, the traceback on request
                raise
            _error(f"internal error: {type(err).__name__}: {err} (set COVMJ_TRACEBACK=1 to see where; please report)")
            return 1


class _SignalCheck:
    """A tick hook that raises the interrupt of a signal already noted in ``state``.

    A handler's exception raised while numba-compiled code runs can be lost there; the noted signal is not.
    """

    def __init__(self, state: _State) -> None:
        self.state = state

    def before_tick(self, sim: Any) -> None:
        if self.state.signal is not None:
            raise KeyboardInterrupt() if self.state.signal == signal.SIGINT else _Terminated()


class _State:
    """What an interrupt message needs to know: the signal, the simulation (for its time), what was written."""

    signal: int | None = None
    sim: Any = None
    written: Path | None = None


class _Terminated(BaseException):
    """SIGTERM, raised like KeyboardInterrupt so that the same cleanup runs."""


@contextmanager
def _interrupts(state: _State) -> Iterator[None]:
    """Turn SIGINT / SIGTERM into exceptions, noting the signal in ``state``; a second one is ignored."""
    if threading.current_thread() is not threading.main_thread():  # signal handlers live in the main thread
        yield
        return

    def handler(signum: int, frame: Any) -> None:
        if state.signal is not None:
            return  # already stopping: a second Ctrl-C must not cut the cleanup short
        state.signal = signum
        raise KeyboardInterrupt() if signum == signal.SIGINT else _Terminated()

    previous = {sig: signal.signal(sig, handler) for sig in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield
    finally:
        for sig, old in previous.items():
            signal.signal(sig, old)


@contextmanager
def _one_line_warnings() -> Iterator[None]:
    def show(message, category, filename, lineno, file=None, line=None) -> None:  # noqa: ANN001 (warnings' API)
        print(f"covmj: warning: {_one_line(str(message))}", file=sys.stderr)

    with warnings.catch_warnings():
        warnings.showwarning = show
        yield


def _interrupted(state: _State) -> int:
    where = f"the result is in {state.written}" if state.written is not None else "nothing written"
    print(f"covmj: interrupted at t = {_last_t(state.sim):g} s; {where}", file=sys.stderr)
    return 143 if state.signal == signal.SIGTERM else 130


def _last_t(sim: Any) -> float:
    """Time of the last completed tick, on the control grid (0 before the first)."""
    if sim is None or sim.last_record is None:
        return 0.0
    from covmj.recorder import on_grid

    return on_grid(sim.last_record.t, sim.plant.ctrl_dt)


def _error(err: object) -> None:
    print(f"covmj: error: {_one_line(str(err))}", file=sys.stderr)


def _one_line(text: str) -> str:
    return " / ".join(part.strip() for part in text.strip().splitlines() if part.strip())


_HEAVY = {"run": ("covmj.sim",), "mjcf": ("covmj.sim",), "list": ("covmj.scenario",),
          "render": ("covmj.render.video",), "report": ("covmj.experiments.report",),
          "sweep": ("covmj.experiments.sweep", "covmj.experiments.backends", "covmj.experiments.tasks"),
          "falsify": ("covmj.falsify.command", "covmj.experiments.backends")}


def _import_heavy(command: str) -> None:
    """Import what ``command`` needs (numpy, shapely, numba, MuJoCo: about a second) with interrupts held.

    A signal then waits for the imports to end and is raised at once after: an interrupt inside an import
    would leave a module half made, and one inside a pybind11 ``exec`` makes ``python -m covmj`` end by
    SIGINT after it printed its message (CPython keeps an "unhandled KeyboardInterrupt" flag from it).
    """
    import importlib

    with deferred_interrupts():
        for module in _HEAVY.get(command, ()):
            importlib.import_module(module)


def _dispatch(args: argparse.Namespace, state: _State) -> int:
    _import_heavy(args.command)
    if args.command == "list":
        return _list(args.json)
    if getattr(args, "seed", None) is not None:  # run, mjcf: stored as int64 in run.npz
        checks.seed(args.seed, "--seed")
    if args.command == "falsify":
        return _falsify(args, state)
    if args.command in ("sweep", "report"):  # a sweep folder is resumed in place: its own checks
        return _experiment(args, state)
    if args.command == "render":
        if args.out is not None:
            check_output_file(args.out, "--out")
        return _render(args)
    # Output paths first: a run must never be lost to a place it cannot be written.
    if args.command == "mjcf":
        check_output_file(args.output, "-o")
    elif args.out is not None:
        check_output_dir(args.out)
    from covmj.scenario import load_scenario

    physics = {"physics": {"plant": args.physics}} if getattr(args, "physics", None) else {}
    scenario = load_scenario(args.scenario, case=args.case, **physics)
    if args.command == "mjcf":
        return _mjcf(scenario, args)
    return _run(scenario, args, state)


def check_output_dir(path: str | Path, what: str = "--out") -> None:
    """Raise ``ValueError`` (one line naming ``what``) unless a result folder can be written at ``path``.

    It must be absent, an empty folder or an earlier result (it is replaced as a whole), not below a file,
    not the current folder, and its parent (or nearest existing ancestor) must take real bytes; its name
    must fit the file system. Cheap: call it before any work.
    """
    from covmj.recorder import check_result_dir

    check_result_dir(path, what)
    atomic.check_writable(path, what, beside=True)


def check_output_folder(path: str | Path, what: str) -> None:
    """Raise ``ValueError`` (one line) unless ``path`` is, or can be made, a folder we may write in."""
    path = Path(path)
    if path.exists() and not path.is_dir():
        raise ValueError(f"{what} {path}: is a file, not a folder")
    atomic.check_writable(path, what)


def check_output_file(path: str | Path, what: str = "-o") -> None:
    """Raise ``ValueError`` (one line naming ``what``) unless a regular file can be written at ``path``."""
    atomic.check_regular(path, what)
    atomic.check_writable(path, what, beside=True)


def _experiment(args, state: _State) -> int:
    check_output_folder(args.output if args.command == "report" else args.out, "-o" if args.command == "report" else "--out")
    if args.command == "sweep" and args.workers is not None:  # the seeds: tasks.expand, before any task
        checks.integer(args.workers, "--workers", low=1)
    if args.command == "report":
        from covmj.experiments.report import make_report

        if args.encounter_window is not None and not args.encounter_window >= 0:
            raise ValueError(f"--encounter-window: expected a number of seconds >= 0, got {args.encounter_window:g}")
        written = make_report(args.sweep, args.output, window=args.encounter_window)
        print(f"wrote {len(written)} files to {args.output}")
        return 0
    from covmj.experiments import backends, tasks
    from covmj.experiments.sweep import SweepInterrupted, run_sweep

    todo = tasks.expand(args.scenario, cases=args.case or [None], preset_names=args.preset or ["covmj"],
                        avoidance=args.avoidance, sets=args.set, runs=args.runs, seed0=args.seed0,
                        duration=args.duration, physics=args.physics or ())
    where = backends.backend(args.workers, ray=args.ray is not None, address=args.ray or None)
    try:
        done = run_sweep(todo, args.out, where, quiet=args.quiet or not _terminal(), command=_sweep_command(args))
    except SweepInterrupted as err:
        print(f"covmj: {err}", file=sys.stderr)
        return 143 if state.signal == signal.SIGTERM else 130
    print(f"{done.total} runs in {args.out}: {done.skipped} already done, {done.ran} ran "
          f"({done.failed} failed) in {done.wall_s:.1f} s; table {args.out / 'runs.csv'}")
    return 1 if done.failed else 0


def _falsify(args, state: _State) -> int:
    from covmj.experiments import backends
    from covmj.falsify.command import CONFIRM, FalsifyInterrupted, Settings, falsify, parse_noise
    from covmj.falsify.search import SIGMA
    from covmj.falsify.space import SEEDS

    settings = Settings(args.scenario, case=args.case, objective=args.objective, budget=args.budget,
                        method=args.method, physics=args.physics, seed=args.seed,
                        seeds=SEEDS if args.seeds is None else args.seeds, noise=parse_noise(args.noise),
                        confirm=CONFIRM if args.confirm is None else args.confirm,
                        sigma=SIGMA if args.sigma is None else args.sigma).checked()
    check_output_folder(args.out, "--out")
    if args.emit_test is not None:
        check_output_file(args.emit_test, "--emit-test")
    if args.workers is not None:
        checks.integer(args.workers, "--workers", low=1)
    where = backends.backend(args.workers, ray=args.ray is not None, address=args.ray or None)
    try:
        found = falsify(settings, args.out, where, quiet=args.quiet or not _terminal(), command=_falsify_command(args),
                        emit_test=args.emit_test, video=args.video)
    except FalsifyInterrupted as err:
        print(f"covmj: {err}", file=sys.stderr)
        return 143 if state.signal == signal.SIGTERM else 130
    rep = found.report
    w, s = rep["worst"], rep["search"]
    causes = ", ".join(f"{k} {v}" for k, v in w["by_cause"].items()) or "none"
    print(f"{s['method']} search, {s['budget']} runs under {s['physics']} ({s['ran']} ran, {s['failed']} failed) in "
          f"{s['wall_s']:.1f} s: min clearance {_num(w['min_clearance_m'], 'm')}, {w['collisions']} collision(s) "
          f"(causes: {causes}), H / bound {_num(w['coverage_ratio_final'], '')}")
    for c in rep["confirmed"]:
        m = c["mujoco"]
        print(f"  under mujoco, rank {c['rank']}: min clearance {_num(m.get('min_clearance_m'), 'm')}, "
              f"{m.get('collisions', m.get('error'))} collision(s)"
              + ("" if c["contact_survives"] is None else f" (contact survives: {'yes' if c['contact_survives'] else 'no'})"))
    print(f"wrote {args.out / rep['scenario_file']} (covmj run reproduces it: "
          f"{'yes' if rep['replay']['reproduced'] else 'NO'}), {args.out / rep['run_folder']}, "
          f"{args.out / 'worst.json'}, {args.out / 'report.md'}" + (f", {args.emit_test}" if args.emit_test else ""))
    return 1 if found.failed or not rep["replay"]["reproduced"] else 0


def _falsify_command(args) -> list[str]:
    """The search as one command line (what to run again to resume), for the report."""
    cmd = ["covmj", "falsify", args.scenario] + (["--case", args.case] if args.case else [])
    cmd += ["--objective", args.objective, "--budget", str(args.budget), "--method", args.method, "--seed", str(args.seed)]
    for flag, value in (("--physics", args.physics), ("--seeds", args.seeds), ("--noise", args.noise),
                        ("--confirm", args.confirm), ("--sigma", args.sigma), ("--workers", args.workers)):
        if value is not None:
            cmd += [flag, str(value)]
    if args.ray is not None:
        cmd += ["--ray"] + ([args.ray] if args.ray else [])
    return cmd + ["--out", str(args.out)]


def _sweep_command(args) -> list[str]:
    """The sweep as one canonical command line (what to run again to resume), for the manifest."""
    cmd = ["covmj", "sweep", args.scenario]
    for flag, values in (("--case", args.case or []), ("--preset", args.preset or []), ("--set", args.set),
                         ("--physics", args.physics or [])):
        for v in values:
            cmd += [flag, v]
    cmd += ["--runs", str(args.runs), "--seed0", str(args.seed0), "--avoidance", args.avoidance]
    if args.duration is not None:
        cmd += ["--duration", f"{args.duration:g}"]
    if args.workers is not None:
        cmd += ["--workers", str(args.workers)]
    if args.ray is not None:
        cmd += ["--ray"] + ([args.ray] if args.ray else [])
    return cmd + ["--out", str(args.out)]


def _list(as_json: bool = False) -> int:
    from covmj.scenario import bundled_scenarios, load_scenario

    found = [(path, load_scenario(path)) for path in bundled_scenarios()]
    if as_json:
        print(json.dumps([{"name": path.stem, "description": s.scenario.description, "cases": list(s.cases),
                           "path": str(path)} for path, s in found], indent=2))
        return 0
    for path, scenario in found:
        cases = f"  cases: {', '.join(scenario.cases)}" if scenario.cases else ""
        print(f"{path.stem:<20} {scenario.scenario.description}{cases}")
    return 0


def _terminal() -> bool:
    """Whether stderr is a terminal: progress bars redraw with ``\\r``, which a log file should not get."""
    try:
        return sys.stderr.isatty()
    except (AttributeError, ValueError):
        return False


def _simulation(scenario, **options: Any):
    """A ``Simulation`` of ``scenario``; its errors name the scenario file (composing the world checks what
    only the compiled model knows)."""
    from covmj.scenario import ScenarioError
    from covmj.sim import Simulation

    where = Path(scenario.path).name or scenario.name
    try:
        return Simulation(scenario, **options)
    except ValueError as err:
        raise ScenarioError(str(err) if where in str(err) else f"{where}: {err}") from None


def _mjcf(scenario, args) -> int:
    sim = _simulation(scenario, seed=args.seed)
    atomic.write_text(args.output, sim.world.to_xml())
    print(f"wrote {args.output} ({sim.world.n} agents); view it with: python -m mujoco.viewer --mjcf={args.output}")
    return 0


def _run(scenario, args, state: _State) -> int:
    from covmj.scenario import ScenarioError, check_duration

    where = Path(scenario.path).name or scenario.name
    if args.duration is None:
        duration = None
    else:
        try:
            duration = check_duration(args.duration, scenario.physics.ctrl_dt, "--duration")
        except ValueError as err:  # the file's control period is half of the conflict: name the file
            raise ScenarioError(f"{where}: {err}") from None
    video = _video(args) if args.video else None  # bad video options are refused before the run
    seed = scenario.scenario.seed if args.seed is None else args.seed
    out = args.out if args.out is not None else default_out(scenario, seed)
    check_output_dir(out)
    if not args.quiet and _cold_kernels():
        print("covmj: compiling the numerical kernels on first use (20-35 s, once; cached afterwards)", file=sys.stderr)
    sim = _simulation(scenario, seed=args.seed, avoidance=False if args.no_avoidance else None, duration=duration)
    return run_to_folder(sim, out, progress=not args.quiet and _terminal(), video=video, state=state,
                         as_json=args.json)


def default_out(scenario: Any, seed: int) -> Path:
    """``runs/<scenario>[-<case>]-s<seed>``: one folder below ``runs``, whatever the names hold.

    The scenario's and case's names are checked when the file is read (no ``/``, no leading ``.``); this
    refuses, in one line, any label that would still not be a single plain folder name.
    """
    label = scenario.name + (f"-{scenario.case}" if scenario.case else "") + f"-s{seed}"
    checks.require(label == Path(label).name and not label.startswith(".") and "\\" not in label,
                   f"{Path(scenario.path).name or 'scenario'}: scenario.name",
                   f"expected a name that makes one folder below runs/ (no '/', no leading '.'), got {label!r}")
    return Path("runs") / label


def _cold_kernels() -> bool:
    """Whether numba has no on-disk cache yet for the per-tick kernels (the first run then compiles them)."""
    package = Path(__file__).resolve().parent
    for folder, module in (("control/orca", "kernels"), ("physics", "period"), ("control", "clipped_cells")):
        if not any((package / folder / "__pycache__").glob(f"{module}.*.nbi")):
            return True
    return False


def run_to_folder(sim: Any, out: str | Path, *, progress: bool = False, video: Any = None,
                  state: _State | None = None, as_json: bool = False) -> int:
    """Run ``sim`` to its end and write its result folder ``out``; print the table; return the exit status.

    A run that diverges or fails still writes what it has (``summary.json`` with ``status`` "diverged" or
    "failed", the series up to the last good tick) and prints one ``covmj: error:`` line (status 1).
    Interrupts propagate (``KeyboardInterrupt``); nothing is written then. ``video``: also render
    ``out/video.mp4`` with these ``covmj.render.VideoOptions``, drawn from the tick records (a view of the
    run: it changes nothing in it). ``as_json``: print the summary as JSON on stdout instead of the table.
    """
    from covmj.physics.divergence import quiet_mujoco
    from covmj.plant import Diverged

    out = Path(out)
    state = state if state is not None else _State()
    state.sim = sim
    sim.hooks.append(_SignalCheck(state))  # a signal whose exception compiled code swallowed still stops the run
    scratch = Path(tempfile.mkdtemp(prefix="covmj-video-")) if video is not None else None
    options, video = video, None
    try:
        if scratch is not None:
            from covmj.render import VideoRecorder

            # Built from the scenario and seed; it reads the tick records and the events, nothing else.
            video = VideoRecorder(sim.scenario, sim.seed, scratch / "video.mp4", options, events=sim.events,
                                  duration=sim.duration)
            sim.listeners.append(video)
        failure: Exception | None = None
        with quiet_mujoco():
            try:
                result = sim.run(progress=progress)
            except Diverged as err:
                failure, result = err, sim.result("diverged", str(err))
            except (KeyboardInterrupt, _Terminated):
                raise
            except Exception as err:  # write what the run has, then report it
                if os.environ.get("COVMJ_TRACEBACK") or state.signal is not None:
                    raise  # an interrupt that compiled code turned into its own error (numba: SystemError)
                failure = err
                result = sim.result("failed", _one_line(f"{type(err).__name__}: {err}")) if sim.tick_count else None
            finally:
                if video is not None:
                    video.close()
        extra = {"video.mp4": scratch / "video.mp4"} if video is not None and video.frames else None
        if result is not None:
            with deferred_interrupts():  # an interrupt now waits, so that its message says what was written
                result.write(out, extra=extra)
                state.written = out
    finally:
        if scratch is not None:
            shutil.rmtree(scratch, ignore_errors=True)
    files = [out / "summary.json", out / "run.npz"] + ([out / "video.mp4"] if extra else [])
    if as_json and result is not None:
        from covmj.recorder import strict_json

        print(json.dumps({"out": str(out), "files": [str(f) for f in files], "summary": strict_json(result.summary)},
                         indent=2, allow_nan=False))
    if failure is not None:
        status = result.summary["status"] if result is not None else "failed"
        where = f"wrote {out} (status \"{status}\")" if result is not None else "nothing written"
        what = failure if isinstance(failure, Diverged) else f"run failed at t = {_last_t(sim):g} s: {failure}"
        _error(f"{what}; {where}")
        return 1
    if not as_json:
        print(format_summary(result.summary, slots=_obstacle_slots(sim)))
        print("wrote " + ", ".join(map(str, files)))
    return 0


def _obstacle_slots(sim: Any) -> int:
    """Agents of non-reactive teams (obstacle pools): slots parked outside until injected, not agents at work."""
    return sum(len(b.agents) for b in getattr(sim, "behaviours", ()) if not type(b).reactive)


def _render(args: argparse.Namespace) -> int:
    from covmj.render import render_run

    path = render_run(args.run_dir, args.out, _video(args), progress=not args.quiet)
    print(f"wrote {path}")
    return 0


def format_summary(summary: dict, slots: int = 0) -> str:
    """Return the end-of-run table printed by ``covmj run``; ``slots``: obstacle-pool agents among the agents."""
    col = summary["collisions"]
    kinds = ", ".join(f"{k} {v}" for k, v in col["by_kind"].items() if v) or "none"
    agents = summary["agents"] - slots
    rows = [
        ("scenario", f"{summary['scenario']}" + (f" (case {summary['case']})" if summary["case"] else "")),
        ("seed / avoidance", f"{summary['seed']} / {'on' if summary['avoidance'] else 'off'}"),
        ("physics", summary.get("physics", "mujoco")),
        ("agents", f"{agents}" + (f" (+ {slots} obstacle slots)" if slots else "")),
        ("simulated / wall", f"{summary['sim_time_s']:.1f} s / {summary['wall_time_s']:.1f} s "
                             f"(x{summary['real_time_factor'] or 0:.1f} real time)"),
        ("collisions", f"{col['total']} ({kinds})"),
        ("min clearance", _num(summary["min_clearance_m"], "m")),
        ("boundary violations", summary["boundary_violations"]),
        ("coverage H / bound", _num(summary["coverage_ratio_final"], "")),
        ("converged at", _num(summary["coverage_converged_at_s"], "s")),
    ]
    for key, value in summary["metrics"].items():
        rows.append((key.replace("_", " "), _cell(value)))
    width = max(len(k) for k, _ in rows)
    return "\n".join(f"  {k:<{width}}  {v}" for k, v in rows)


def _num(value, unit: str) -> str:
    return "n/a" if value is None else f"{value:.4g} {unit}".rstrip()


def _cell(value: Any) -> str:
    """A metric as the table shows it: numbers to 4 digits, None as n/a, tables as ``key value`` pairs."""
    if isinstance(value, dict):
        return ", ".join(f"{k.replace('_', ' ')} {_cell(v)}" for k, v in value.items()) or "-"
    if isinstance(value, (list, tuple)):
        cells = [_cell(v) for v in value]
        shown = ", ".join(cells[:8]) + (f", ... ({len(cells)} in all)" if len(cells) > 8 else "")
        return f"[{shown}]"
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, float):
        return _num(value, "")
    return "n/a" if value is None else str(value)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
