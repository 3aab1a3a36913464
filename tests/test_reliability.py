"""Nothing lost, nothing silently wrong (issue 13): each numbered defect of the issue, reproduced.

1. a bad output path is refused before the run; 2. absurd physical values are refused at load;
3. input size and nesting are bounded; 4. divergence stops the run, names agent and time, writes what
it has; 5. the result pair is swapped in as one folder and follows the umask; 6. every error is one line.
"""

from __future__ import annotations

import json
import math
import os
import re
import signal
import stat
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

import covmj
from covmj.cli import check_output_dir, main, run_to_folder
from covmj.physics.divergence import TILT_LIMIT_DEG, Diverged
from covmj.recorder import Result, on_grid, strict_json
from covmj.scenario import MAX_AGENTS, SIM_DT_MAX, ScenarioError, load_scenario
from covmj.sim import Simulation

REPO = Path(__file__).resolve().parents[1]
ROOT = os.geteuid() == 0 if hasattr(os, "geteuid") else False


def _scenario_text(name: str) -> str:
    return (REPO / "scenarios" / f"{name}.toml").read_text()


def _edit(tmp_path: Path, name: str, pattern: str, replacement: str, file: str = "edited.toml") -> Path:
    text, n = re.subn(pattern, replacement, _scenario_text(name), count=1, flags=re.M)
    assert n == 1, pattern
    path = tmp_path / file
    path.write_text(text)
    return path


def _one_error(capsys) -> str:
    err = capsys.readouterr().err.strip()
    assert "Traceback" not in err and len(err.splitlines()) == 1, err
    assert err.startswith("covmj: error: "), err
    return err


# ---------------------------------------------------------------------------------------------- 1. output paths


@pytest.mark.parametrize("where", ["file", "below_file", "not_a_result"])
def test_a_bad_out_is_refused_before_the_run(tmp_path: Path, capsys, where: str) -> None:
    afile = tmp_path / "afile"
    afile.write_text("x")
    (tmp_path / "mine").mkdir()
    (tmp_path / "mine" / "thesis.tex").write_text("years of work")
    out = {"file": afile, "below_file": afile / "sub" / "out", "not_a_result": tmp_path / "mine"}[where]
    started = time.perf_counter()
    assert main(["run", "recharging", "--duration", "60", "--quiet", "--out", str(out)]) == 2
    assert time.perf_counter() - started < 5  # 60 s of simulation would take several times this
    err = _one_error(capsys)
    assert "--out" in err
    assert (tmp_path / "mine" / "thesis.tex").read_text() == "years of work"  # never replaced


def test_an_unwritable_out_is_refused(tmp_path: Path, capsys) -> None:
    # /proc refuses new entries even to root, for whom permission bits mean nothing.
    assert main(["run", "recharging", "--duration", "60", "--quiet", "--out", "/proc/covmj-out"]) == 2
    assert "cannot write in /proc" in _one_error(capsys)
    if not ROOT:
        locked = tmp_path / "locked"
        locked.mkdir(mode=0o555)
        with pytest.raises(ValueError, match="cannot write"):
            check_output_dir(locked / "out")


@pytest.mark.parametrize("where", ["below_file", "folder", "proc"])
def test_mjcf_output_is_checked_first(tmp_path: Path, capsys, where: str) -> None:
    afile = tmp_path / "afile"
    afile.write_text("x")
    out = {"below_file": afile / "w.xml", "folder": tmp_path, "proc": Path("/proc/covmj.xml")}[where]
    assert main(["mjcf", "recharging", "-o", str(out)]) == 2
    assert "-o" in _one_error(capsys)


def test_mjcf_follows_the_umask(tmp_path: Path, capsys) -> None:
    old = os.umask(0o027)
    try:
        assert main(["mjcf", "smoke_mixed", "-o", str(tmp_path / "w.xml")]) == 0
    finally:
        os.umask(old)
    assert stat.S_IMODE((tmp_path / "w.xml").stat().st_mode) == 0o640
    assert [p.name for p in tmp_path.iterdir()] == ["w.xml"]


# ---------------------------------------------------------------------------------------------- 2. physical sanity

ABSURD = [
    # (scenario, pattern, replacement, key named in the error)
    ("push_through", r"^sim_dt = .*$", "sim_dt = 0.5", "physics.sim_dt"),
    ("push_through", r"^sim_dt = .*$", "sim_dt = 1e-7", "physics.sim_dt"),
    ("push_through", r"^sim_dt = .*$", "sim_dt = 0.01", "physics.sim_dt"),
    ("push_through", r"^ctrl_dt = .*$", "ctrl_dt = 0.5", "physics.ctrl_dt"),
    ("recharging", r"^\[avoidance\]$", "[avoidance]\nborder_margin = 10", "avoidance.border_margin"),
    ("recharging", r"^gain = .*$", "gain = 1e308", "coverage.gain"),
    ("recharging", r"^gain = .*$", 'gain = 1e4\nlaw = "gradient"', "coverage.gain"),
    ("recharging", r"^noise = .*$", "noise = 5", "sensing.noise"),
    ("recharging", r"^tracking_error = .*$", "tracking_error = 100", "avoidance.tracking_error"),
    ("perturbation", r"^radius = .*$", "radius = 5.0", "teams[1].radius"),
    ("perturbation", r"^radius = .*$", "radius = 1e-9", "teams[1].radius"),
    ("recharging", r"^duration = .*$", "duration = 1e-12", "scenario.duration"),
    ("recharging", r"^duration = .*$", "duration = 0.07", "scenario.duration"),
    ("recharging", r"^duration = .*$", "duration = 1e300", "scenario.duration"),
    ("perturbation", r'^name = "robots"$', 'name = "rob/ots"', "teams[0].name"),
    ("push_through", r"^start_region = .*$", "start_region = [[0.4, 1.2], [1.0, 1.2], [1.0, 1.8], [0.4, 1.8]]",
     "teams[0].start_region"),
    ("push_through", r"^start_region = .*$", "start_region = [[0.4, 1.2], [0.6, 1.2], [0.6, 1.4], [0.4, 1.4]]",
     "teams[0].start_region"),
    # issue 20: each of these passed the checks, or ended in "internal error" (exit 1), on main at c2f5da4
    ("sweeping", r"^ctrl_dt = .*$", "ctrl_dt = 1e308", "physics.ctrl_dt"),
    ("smoke_mixed", r"^time_horizon = .*$", "time_horizon = 1e308", "avoidance.time_horizon"),
    ("recharging", r"^\[avoidance\]$", "[avoidance]\nsafety_margin = 1e308", "avoidance.safety_margin"),
    ("smoke_mixed", r"^rate = .*$", "rate = 1e308", "obstacles.rate"),
    ("smoke_mixed", r"^speed = .*$", "speed = 0", "obstacles.speed"),
    ("sweeping", r"^patterns = .*$", "patterns = []", "sweeping.patterns"),
    ("smoke_mixed", r"^polygon = .*$", "polygon = [[0, 0], [1e308, 0], [1e308, 1e308], [0, 1e308]]",
     "mission_space.polygon"),
    ("smoke_mixed", r"^\[obstacles\]$", "[obstacles]\nedge_margin = 1e308", "obstacles.edge_margin"),
    ("smoke_mixed", r"^\[obstacles\]$", "[obstacles]\nedge_margin = 0.72", "obstacles.edge_margin"),
    ("sweeping", r"^pair_offset = .*$", "pair_offset = 1e308", "sweeping.pair_offset"),
    ("sweeping", r"^pair_offset = .*$", "pair_offset = 2.0", "sweeping.pair_offset"),
    ("sweeping", r"^pass_spacing = .*$", "pass_spacing = 1e-9", "sweeping.pass_spacing"),
    ("recharging", r"^tracking_error = .*$", "tracking_error = 0", "avoidance.tracking_error"),
    ("recharging", r"^neighbor_dist = .*$", "neighbor_dist = 1e308", "avoidance.neighbor_dist"),
    ("recharging", r"^seed = .*$", f"seed = {2**64}", "scenario.seed"),
    ("sweeping", r"^time_to_heading = .*$", "time_to_heading = 1e-308", "avoidance.time_to_heading"),
]


@pytest.mark.parametrize("name, pattern, replacement, key", ABSURD, ids=[a[3] + ":" + a[2][-24:] for a in ABSURD])
def test_absurd_values_are_refused_at_load_naming_file_and_key(tmp_path: Path, capsys, name, pattern, replacement,
                                                                 key) -> None:
    path = _edit(tmp_path, name, pattern, replacement)
    with pytest.raises(ScenarioError) as err:
        load_scenario(path)
    message = str(err.value)
    assert message.startswith(f"edited.toml: {key}: ") and "\n" not in message, message
    assert "expected" in message or "too small" in message or "need" in message, message
    assert main(["run", str(path), "--duration", "0.5", "--quiet", "--out", str(tmp_path / "o")]) == 2
    assert _one_error(capsys) == f"covmj: error: {message}" and not (tmp_path / "o").exists()


def test_the_physics_step_bound_admits_the_bundled_step_and_its_limit(tmp_path: Path) -> None:
    assert load_scenario(_edit(tmp_path, "push_through", r"^sim_dt = .*$", f"sim_dt = {SIM_DT_MAX}")).physics.sim_dt \
        == SIM_DT_MAX


def test_a_huge_step_never_reports_a_plausible_result(tmp_path: Path, capsys) -> None:
    path = _edit(tmp_path, "push_through", r"^sim_dt = .*$", "sim_dt = 0.5")
    assert main(["run", str(path), "--duration", "5", "--quiet", "--out", str(tmp_path / "o")]) == 2
    assert "physics.sim_dt" in _one_error(capsys)


@pytest.mark.parametrize("value, message", [("inf", "finite"), ("nan", "finite"), ("0.07", "whole number"),
                                            ("1e-12", "at least one control period"), ("-1", "> 0")])
def test_cli_duration_must_be_whole_control_periods(tmp_path: Path, capsys, value: str, message: str) -> None:
    assert main(["run", "recharging", "--duration", value, "--quiet", "--out", str(tmp_path / "o")]) == 2
    err = _one_error(capsys)
    assert "recharging.toml: --duration: " in err and message in err, err
    assert not (tmp_path / "o").exists()


# ---------------------------------------------------------------------------------------------- 3. bounded inputs


def test_a_dotted_key_bomb_is_refused_quickly(tmp_path: Path) -> None:
    bomb = tmp_path / "bomb.toml"
    bomb.write_text("a" + ".a" * 100000 + " = 1\n")
    started = time.perf_counter()
    with pytest.raises(ScenarioError, match=r"^bomb\.toml: line 1: nested 100000 deep"):
        load_scenario(bomb)
    assert time.perf_counter() - started < 5  # tomllib alone takes minutes and ~24 GB


@pytest.mark.parametrize("text", ["x = " + "[" * 5000 + "]" * 5000, "x = " + "{a = " * 3000 + "1" + "}" * 3000,
                                  "\n".join("[" + ".".join(["t"] * 40) + "]" for _ in range(3))])
def test_deep_nesting_is_a_one_line_error(tmp_path: Path, text: str) -> None:
    path = tmp_path / "deep.toml"
    path.write_text(text)
    with pytest.raises(ScenarioError, match=r"^deep\.toml: line \d+: nested \d+ deep"):
        load_scenario(path)


def test_a_file_over_one_mib_is_refused_before_parsing(tmp_path: Path) -> None:
    path = tmp_path / "big.toml"
    path.write_text(_scenario_text("recharging") + "#" * (1 << 20))
    with pytest.raises(ScenarioError, match=r"^big\.toml: file too large"):
        load_scenario(path)


def test_agent_count_is_bounded_up_front(tmp_path: Path) -> None:
    path = _edit(tmp_path, "perturbation", r"^count = 24$", "count = 100000")
    started = time.perf_counter()
    with pytest.raises(ScenarioError, match=rf"edited\.toml: teams\[1\]\.count: expected an integer in \[1, {MAX_AGENTS}\]"):
        load_scenario(path)
    assert time.perf_counter() - started < 5


def test_non_utf8_and_unreadable_files_name_themselves(tmp_path: Path) -> None:
    garbage = tmp_path / "garbage.toml"
    garbage.write_bytes(bytes(range(256)) * 8)
    with pytest.raises(ScenarioError, match=r"^garbage\.toml: line 2: not UTF-8 text \(byte 0x80 at offset 128\)"):
        load_scenario(garbage)
    # A file that cannot be read, even by root: the kernel refuses reads of /proc/self/mem at offset 0.
    with pytest.raises(ScenarioError, match=r"^mem: cannot read the file: "):
        load_scenario("/proc/self/mem")


# ---------------------------------------------------------------------------------------------- 4. divergence


class _Kick:
    """A hook that sets agent ``i``'s base velocity to ``value`` at time ``at`` (a fault from outside)."""

    def __init__(self, i: int, value: float, at: float) -> None:
        self.i, self.value, self.at = i, value, at

    def before_tick(self, sim: Simulation) -> None:
        if abs(sim.time - self.at) < 1e-9:
            w = sim.world
            j = int(np.searchsorted(w.diff_drive_index, self.i))
            w.data.qvel[w.root_qvel[j]:w.root_qvel[j] + 2] = self.value


@pytest.mark.parametrize("value", [math.nan, 1e30])
def test_a_diverging_agent_stops_the_run_naming_agent_and_time(tmp_path: Path, capsys, value: float) -> None:
    sim = Simulation(load_scenario("recharging"), duration=2.0, hooks=[_Kick(2, value, at=0.5)])
    assert run_to_folder(sim, tmp_path / "out") == 1
    err = _one_error(capsys)
    assert err.startswith("covmj: error: diverged at t = 0.55 s: agent coverers_2: "), err
    assert "world time went back" not in err and 'status "diverged"' in err
    summary = json.loads((tmp_path / "out" / "summary.json").read_text())
    assert summary["status"] == "diverged" and summary["error"].startswith("diverged at t = 0.55 s")
    assert summary["sim_time_s"] == 0.5
    with np.load(tmp_path / "out" / "run.npz", allow_pickle=False) as data:
        assert len(data["t"]) == 10 and np.isfinite(data["poses"]).all()  # the good ticks, not the bad one


def test_mujoco_warnings_leave_no_log_file_and_no_stdout(tmp_path: Path, capfd, monkeypatch) -> None:
    monkeypatch.chdir(tmp_path)  # MuJoCo's own handler prints (C stdout) and appends to MUJOCO_LOG.TXT here
    sim = Simulation(load_scenario("recharging"), duration=1.0, hooks=[_Kick(0, 1e30, at=0.2)])
    assert run_to_folder(sim, tmp_path / "out") == 1
    assert "WARNING" not in capfd.readouterr().out
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out"]


def test_a_run_that_fails_mid_way_writes_what_it_has(tmp_path: Path, capsys) -> None:
    class Boom:
        def before_tick(self, sim: Simulation) -> None:
            if sim.time >= 0.3 - 1e-9:
                raise RuntimeError("a hook broke")

    sim = Simulation(load_scenario("smoke_mixed"), duration=1.0, hooks=[Boom()])
    assert run_to_folder(sim, tmp_path / "out") == 1
    err = _one_error(capsys)
    assert err.startswith("covmj: error: run failed at t = 0.3 s: a hook broke;") and 'status "failed"' in err, err
    summary = json.loads((tmp_path / "out" / "summary.json").read_text())
    assert summary["status"] == "failed" and summary["error"] == "RuntimeError: a hook broke"
    assert summary["sim_time_s"] == 0.3


def test_a_flipped_base_is_divergence(tmp_path: Path) -> None:
    class Flip:
        def before_tick(self, sim: Simulation) -> None:
            if abs(sim.time - 0.2) < 1e-9:
                w = sim.world
                w.data.qpos[w.root_quat_qpos[0]] = [0.0, 1.0, 0.0, 0.0]  # upside down
                w.data.qpos[w.root_qpos[0] + 2] += 0.1

    sim = Simulation(load_scenario("recharging"), duration=1.0, hooks=[Flip()])
    with pytest.raises(Diverged, match=rf"^diverged at t = 0.25 s: agent coverers_0: base tilted \d+ deg \(limit "
                                       rf"{TILT_LIMIT_DEG:g} deg"):
        sim.run()
    result = sim.result("diverged", "x")
    assert result.summary["status"] == "diverged" and len(result.series["t"]) == 4
    # covmj.run() hands the same partial result over with the error.
    with pytest.raises(Diverged) as caught:
        covmj.run(load_scenario("recharging"), duration=1.0, hooks=[Flip()])
    partial = caught.value.result
    assert partial.summary["status"] == "diverged" and partial.summary["error"] == str(caught.value)
    np.testing.assert_array_equal(partial.series["t"], result.series["t"])


def test_completed_runs_say_ok_and_summaries_are_strict_json(tmp_path: Path) -> None:
    result = covmj.run(load_scenario("recharging"), duration=0.5)
    assert result.summary["status"] == "ok"
    result.summary["metrics"]["battery_final"] = [math.nan, math.inf, 0.5]  # what a failed run may hold
    result.write(tmp_path / "r")
    text = (tmp_path / "r" / "summary.json").read_text()
    assert "NaN" not in text and "Infinity" not in text
    assert json.loads(text)["metrics"]["battery_final"] == [None, None, 0.5]
    assert strict_json({"a": (np.float32(1.5), np.int64(2), float("-inf"))}) == {"a": [1.5, 2, None]}


# ---------------------------------------------------------------------------------------------- 5. the result pair


class _Explodes:
    """An array-like that raises ``KeyboardInterrupt`` while run.npz is written (an interrupt mid-write)."""

    def __array__(self, dtype=None, copy=None):
        raise KeyboardInterrupt


def test_an_interrupted_write_keeps_the_earlier_pair_and_no_temporaries(tmp_path: Path) -> None:
    out = tmp_path / "out"
    Result(summary={"run": 1}, series={"t": np.arange(3.0)}).write(out)
    with pytest.raises(KeyboardInterrupt):
        Result(summary={"run": 2}, series={"t": np.arange(5.0), "x": _Explodes()}).write(out)
    assert json.loads((out / "summary.json").read_text()) == {"run": 1}
    with np.load(out / "run.npz") as data:
        assert len(data["t"]) == 3
    assert [p.name for p in tmp_path.iterdir()] == ["out"]


def test_write_refuses_a_folder_that_is_not_a_result(tmp_path: Path) -> None:
    (tmp_path / "notes.txt").write_text("keep")
    with pytest.raises(ValueError, match="holds files that are not a covmj result \\(notes.txt\\)"):
        Result(summary={}, series={}).write(tmp_path)
    assert [p.name for p in tmp_path.iterdir()] == ["notes.txt"]


def test_a_result_folder_is_replaced_as_a_whole(tmp_path: Path) -> None:
    out = tmp_path / "out"
    Result(summary={"run": 1}, series={"t": np.arange(3.0)}).write(out)
    (out / "video.mp4").write_bytes(b"old video")
    Result(summary={"run": 2}, series={"t": np.arange(5.0)}).write(out)
    assert sorted(p.name for p in out.iterdir()) == ["run.npz", "summary.json"]  # no video of another run
    assert json.loads((out / "summary.json").read_text()) == {"run": 2}
    assert [p.name for p in tmp_path.iterdir()] == ["out"]


@pytest.mark.parametrize("umask, mode", [(0o022, 0o644), (0o077, 0o600), (0o002, 0o664)])
def test_result_files_follow_the_umask(tmp_path: Path, umask: int, mode: int) -> None:
    old = os.umask(umask)
    try:
        Result(summary={}, series={"t": np.zeros(1)}).write(tmp_path / "out")
    finally:
        os.umask(old)
    for name in ("summary.json", "run.npz"):
        assert stat.S_IMODE((tmp_path / "out" / name).stat().st_mode) == mode
    assert stat.S_IMODE((tmp_path / "out").stat().st_mode) == 0o777 & ~umask


def _covmj(*args: str) -> subprocess.Popen:
    env = dict(os.environ, PYTHONPATH=str(REPO))
    return subprocess.Popen([sys.executable, "-m", "covmj", *args], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, env=env, cwd=REPO)


@pytest.mark.parametrize("sig, code", [(signal.SIGINT, 130), (signal.SIGTERM, 143)])
def test_an_interrupt_is_one_line_and_keeps_the_earlier_result(tmp_path: Path, sig: int, code: int) -> None:
    out = tmp_path / "out"
    Result(summary={"run": "earlier"}, series={"t": np.zeros(1)}).write(out)
    proc = _covmj("run", "recharging", "--duration", "300", "--quiet", "--out", str(out))
    time.sleep(3.0)  # the run is under way (imports and compose take ~1.5 s)
    proc.send_signal(sig)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == code, err
    assert re.fullmatch(r"covmj: interrupted at t = [0-9.]+ s; nothing written", err.strip()), err
    assert json.loads((out / "summary.json").read_text()) == {"run": "earlier"}
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out"]


# ---------------------------------------------------------------------------------------------- 6. times on the grid


def test_times_in_summaries_lie_on_the_control_grid() -> None:
    assert on_grid(42.55000000000604, 0.05) == 42.55 and on_grid(6.449999999999512, 0.05) == 6.45
    assert on_grid(None, 0.05) is None
    sim = Simulation(load_scenario("push_through"), duration=30.0)
    summary = sim.run().summary
    metrics = summary["metrics"]
    times = [summary["coverage_converged_at_s"], metrics["crossing_started_at"], *metrics["reached_at"]]
    for t in times:
        assert t is None or repr(t) == repr(round(t, 2)), times


# ================================================================================================ part two (issue 20)
# Each test below failed on main at c2f5da4: names that became paths, outputs that were written through,
# results lost at the end of the run, values that slipped past the checks, limits that did not protect.


@pytest.mark.parametrize("name", ["../../escaped", "/elsewhere/escaped", ".hidden", "a\\b"])
def test_a_scenario_name_never_becomes_a_path(tmp_path: Path, monkeypatch, capsys, name: str) -> None:
    work = tmp_path / "cwd"
    work.mkdir()
    monkeypatch.chdir(work)
    (work / "esc.toml").write_text(_scenario_text("smoke_mixed").replace('name = "smoke_mixed"',
                                                                         f"name = {json.dumps(name)}", 1))
    assert main(["run", "esc.toml", "--duration", "0.5", "--quiet"]) == 2
    assert "esc.toml: scenario.name: expected a plain name" in _one_error(capsys)
    assert sorted(p.name for p in tmp_path.rglob("*")) == ["cwd", "esc.toml"]


def test_a_case_name_never_becomes_a_path(tmp_path: Path) -> None:
    path = tmp_path / "esc.toml"
    path.write_text(_scenario_text("smoke_mixed") + '\n[cases."../../x"]\nsensing.noise = 0.01\n')
    with pytest.raises(ScenarioError, match=r"^esc\.toml: cases\['\.\./\.\./x'\]: expected a plain name"):
        load_scenario(path, case="../../x")


def test_the_default_out_is_one_folder_below_runs(tmp_path: Path) -> None:
    from covmj.cli import default_out

    scenario = load_scenario("perturbation", case="iv")
    assert default_out(scenario, 3) == Path("runs") / "perturbation-iv-s3"
    with pytest.raises(ValueError, match="expected a name that makes one folder below runs/"):
        default_out(scenario.replace(case="../x"), 0)  # a Scenario made in Python, past the file's checks


def test_mjcf_never_writes_through_a_link_a_fifo_or_a_device(tmp_path: Path, capsys) -> None:
    victim = tmp_path / "victim.xml"
    victim.write_text("keep me")
    link = tmp_path / "link.xml"
    link.symlink_to(victim)
    fifo = tmp_path / "fifo.xml"
    os.mkfifo(fifo)
    targets = [(link, "symbolic link"), (fifo, "not a regular file")]
    if ROOT:  # as root, -o /dev/null would have replaced the system's
        dev = tmp_path / "null"
        os.mknod(dev, 0o666 | stat.S_IFCHR, os.makedev(1, 3))
        targets.append((dev, "device node"))
    for target, kind in targets:
        assert main(["mjcf", "smoke_mixed", "-o", str(target)]) == 2
        err = _one_error(capsys)
        assert f"-o {target}: is " in err and kind in err, err
    assert victim.read_text() == "keep me" and link.is_symlink() and stat.S_ISFIFO(os.lstat(fifo).st_mode)
    if ROOT:
        assert (tmp_path / "null").is_char_device()


@pytest.mark.parametrize("out", [".", ""])
def test_the_current_folder_is_refused_as_out_before_the_run(tmp_path: Path, monkeypatch, capsys, out: str) -> None:
    monkeypatch.chdir(tmp_path)
    started = time.perf_counter()
    assert main(["run", "recharging", "--duration", "60", "--quiet", "--out", out]) == 2
    assert time.perf_counter() - started < 5
    assert "is the current folder" in _one_error(capsys)
    assert list(tmp_path.iterdir()) == []


def test_an_out_name_too_long_for_the_file_system_is_refused_up_front(tmp_path: Path, capsys) -> None:
    out = tmp_path / ("r" * 260)
    assert main(["run", "smoke_mixed", "--duration", "0.5", "--quiet", "--out", str(out)]) == 2
    err = _one_error(capsys)  # exit 1 ("File name too long") after the run on main
    assert err.startswith(f"covmj: error: --out {out}: ") and "too long" in err, err


def test_a_full_disk_is_found_before_the_run(tmp_path: Path) -> None:
    # RLIMIT_FSIZE fails every byte written as a full disk does, while empty files and folders are still made:
    # the old probe (an empty mkdtemp) passed and the finished run was lost.
    code = ("import resource, signal, sys\n"
            "signal.signal(signal.SIGXFSZ, signal.SIG_IGN)\n"
            "resource.setrlimit(resource.RLIMIT_FSIZE, (4096, 4096))\n"
            "from covmj.cli import main\n"
            f"sys.exit(main(['run', 'smoke_mixed', '--duration', '0.5', '--quiet', '--out', {str(tmp_path / 'o')!r}]))\n")
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120,
                       env=dict(os.environ, PYTHONPATH=str(REPO), PYTHONDONTWRITEBYTECODE="1"))
    assert p.returncode == 2, p.stderr
    assert re.fullmatch(r"covmj: error: --out \S+: cannot write in \S+: File too large", p.stderr.strip()), p.stderr
    assert list(tmp_path.iterdir()) == []


def test_a_polygon_of_forty_thousand_vertices_is_refused_without_the_memory(tmp_path: Path) -> None:
    angles = np.linspace(0, 2 * np.pi, 40_000, endpoint=False)
    ring = [[round(float(x), 6), round(float(y), 6)] for x, y in zip(0.7 + 0.7 * np.cos(angles), 0.7 + 0.7 * np.sin(angles))]
    path = tmp_path / "ring.toml"
    path.write_text(re.sub(r"^polygon = .*$", f"polygon = {json.dumps(ring)}", _scenario_text("smoke_mixed"), count=1,
                           flags=re.M))
    started = time.perf_counter()
    with pytest.raises(ScenarioError, match=r"^ring\.toml: mission_space\.polygon: expected at most 1000 points, "
                                            r"got 40000$"):
        load_scenario(path)
    assert time.perf_counter() - started < 5


def test_the_diameter_of_a_large_polygon_needs_no_vertex_pairs() -> None:
    from covmj import geometry

    angles = np.linspace(0, 2 * np.pi, 40_000, endpoint=False)
    ring = np.column_stack([np.cos(angles), 2 * np.sin(angles)])
    started = time.perf_counter()
    assert geometry.convex_polygon(ring, "ring").diameter == pytest.approx(4.0, rel=1e-9)  # all pairs: 23.8 GiB
    assert time.perf_counter() - started < 2
    rng = np.random.default_rng(1)
    for _ in range(20):  # the calipers agree with all pairs, to the bit
        from scipy.spatial import ConvexHull

        pts = rng.normal(size=(3000, 2)) * rng.uniform(0.1, 10, 2)
        hull = pts[ConvexHull(pts).vertices]
        if len(hull) > 64:
            assert geometry._diameter(hull) == float(np.max(np.linalg.norm(hull[:, None] - hull[None], axis=2)))


@pytest.mark.parametrize("text", ['a = ["""x"""", ' + "[" * 300 + "]" * 300 + "]\n",
                                  "a = ['''x'''', " + "[" * 300 + "]" * 300 + "]\n"])
def test_a_string_ending_in_four_quotes_does_not_hide_nesting(tmp_path: Path, text: str) -> None:
    from covmj.scenario import nesting_depth

    assert nesting_depth(text)[0] == 301
    path = tmp_path / "quotes.toml"
    path.write_text(text)
    with pytest.raises(ScenarioError, match=r"^quotes\.toml: line 1: nested 301 deep"):
        load_scenario(path)


def test_a_long_dotted_key_from_the_command_line_is_one_line(tmp_path: Path, capsys) -> None:
    key = "sensing" + ".a" * 3000
    code = main(["sweep", "smoke_mixed", "--runs", "1", "--duration", "0.5", "--quiet", "--set", f"{key}=1",
                 "--out", str(tmp_path / "sw")])
    assert code == 2 and "nested" in _one_error(capsys)
    deep: dict = {}
    node = deep
    for _ in range(3000):
        node["a"] = {}
        node = node["a"]
    with pytest.raises(ScenarioError, match=r"^smoke_mixed\.toml: override: nested \d+ deep"):
        load_scenario("smoke_mixed", sensing=deep)


@pytest.mark.parametrize("seed", [2**64, 2**63, -3])
def test_seeds_are_checked_at_every_door(tmp_path: Path, capsys, seed: int) -> None:
    assert main(["run", "smoke_mixed", "--seed", str(seed), "--duration", "0.5", "--quiet", "--out",
                 str(tmp_path / "o")]) == 2
    assert "--seed: expected an integer in [0, 9223372036854775807]" in _one_error(capsys)
    assert not (tmp_path / "o").exists()
    with pytest.raises(ValueError, match=r"^seed: expected an integer in \[0, "):
        Simulation(load_scenario("smoke_mixed"), seed=seed)
    assert main(["sweep", "smoke_mixed", "--runs", "1", "--seed0", str(seed), "--quiet", "--out",
                 str(tmp_path / "sw")]) == 2
    assert "--seed0: expected an integer in [0, " in _one_error(capsys)
    assert not (tmp_path / "sw" / "runs").exists()


def test_the_largest_seed_is_stored_as_a_plain_integer(tmp_path: Path) -> None:
    Simulation(load_scenario("smoke_mixed"), seed=2**63 - 1, duration=0.1).run().write(tmp_path / "o")
    with np.load(tmp_path / "o" / "run.npz", allow_pickle=False) as data:
        assert data["seed"].dtype == np.int64 and int(data["seed"]) == 2**63 - 1


def test_a_sweep_whose_seeds_pass_two_to_the_63_is_refused(tmp_path: Path, capsys) -> None:
    assert main(["sweep", "smoke_mixed", "--runs", "2", "--seed0", str(2**63 - 1), "--quiet", "--out",
                 str(tmp_path / "sw")]) == 2
    assert "--runs: expected seeds below 2^63" in _one_error(capsys)


@pytest.mark.parametrize("sig, code", [(signal.SIGINT, 130), (signal.SIGTERM, 143)])
@pytest.mark.parametrize("command", [["run", "smoke_mixed", "--duration", "1", "--quiet"],
                                     ["sweep", "smoke_mixed", "--runs", "1", "--duration", "1", "--quiet"]])
def test_an_early_signal_is_one_line(tmp_path: Path, sig: int, code: int, command: list[str]) -> None:
    # Handlers go in before the heavy imports: `import covmj.cli` loads no numpy, shapely, numba or MuJoCo.
    proc = _covmj(*command, "--out", str(tmp_path / "o"))
    time.sleep(0.4)
    proc.send_signal(sig)
    _, err = proc.communicate(timeout=120)
    assert "Traceback" not in err and len(err.strip().splitlines()) == 1, err
    assert proc.returncode == code and err.startswith("covmj: interrupted"), err


def test_the_command_line_imports_nothing_heavy_before_its_handlers() -> None:
    code = ("import sys; import covmj.cli; heavy = [m for m in ('numpy', 'shapely', 'numba', 'mujoco', 'scipy', "
            "'gymnasium') if m in sys.modules]; print(heavy)")
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60,
                       env=dict(os.environ, PYTHONPATH=str(REPO)))
    assert p.stdout.strip() == "[]", p.stdout + p.stderr


def test_importing_covmj_first_still_registers_the_gymnasium_ids() -> None:
    code = "import covmj, gymnasium; print('covmj/Perturbation-v0' in gymnasium.registry)"
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60,
                       env=dict(os.environ, PYTHONPATH=str(REPO)))
    assert p.stdout.strip() == "True", p.stderr


def test_the_python_doors_refuse_what_they_would_misread(tmp_path: Path) -> None:
    scenario = load_scenario("smoke_mixed")
    with pytest.raises(ValueError, match=r"^avoidance: expected True, False or None, got 'no'$"):
        covmj.run(scenario, avoidance="no", duration=0.1)
    assert covmj.run("smoke_mixed", duration=0.1).summary["status"] == "ok"  # a name is loaded
    with pytest.raises(ValueError, match=r"^scenario: expected a Scenario"):
        covmj.run(3)
    with pytest.raises(ScenarioError, match=r"^scenario: expected a scenario file or the name of a bundled one, "
                                            r"got None$"):
        load_scenario(None)
    with pytest.raises(ValueError, match=r"^extra: expected one of video\.mp4, scenario\.toml, got '\.\./x'$"):
        Result(summary={}, series={}).write(tmp_path / "r", extra={"../x": tmp_path / "missing"})
    assert list(tmp_path.iterdir()) == []
    with pytest.raises(ValueError, match=r"^series seed: expected plain numbers or strings"):
        Result(summary={}, series={"seed": np.asarray(2**64)}).write(tmp_path / "r")


def test_a_quoted_value_with_a_comma_stays_one_value() -> None:
    from covmj.experiments.tasks import parse_set

    assert parse_set('teams.epucks.name="a,b",c') == ("teams.epucks.name", ["a,b", "c"])
    assert parse_set("sensing.noise=0.01,0.02") == ("sensing.noise", [0.01, 0.02])


def test_the_envs_refuse_actions_of_the_wrong_shape() -> None:
    import gymnasium

    for env_id, bad in (("covmj/Perturbation-v0", np.zeros(5)), ("covmj/Perturbation-v0", 0.5),
                        ("covmj/Coverage-v0", np.zeros(3)), ("covmj/Perturbation-v0", np.full(4, np.nan))):
        env = gymnasium.make(env_id, disable_env_checker=True)
        env.reset(seed=0)
        with pytest.raises(ValueError, match=r"^action: expected "):
            env.step(bad)
        env.close()


def test_the_version_and_json_summaries(tmp_path: Path, capsys) -> None:
    with pytest.raises(SystemExit) as done:
        main(["--version"])
    assert done.value.code == 0 and capsys.readouterr().out.strip() == f"covmj {covmj.__version__}"
    assert main(["list", "--json"]) == 0
    listed = json.loads(capsys.readouterr().out)
    assert {"recharging", "perturbation"} <= {e["name"] for e in listed}
    assert next(e for e in listed if e["name"] == "perturbation")["cases"] == ["i", "ii", "iii", "iv", "v", "vi"]
    assert main(["run", "smoke_mixed", "--duration", "0.5", "--quiet", "--json", "--out", str(tmp_path / "o")]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["summary"] == json.loads((tmp_path / "o" / "summary.json").read_text())
    assert out["out"] == str(tmp_path / "o") and len(out["files"]) == 2


def test_no_carriage_returns_when_stderr_is_not_a_terminal(tmp_path: Path) -> None:
    p = subprocess.run([sys.executable, "-m", "covmj", "run", "smoke_mixed", "--duration", "3", "--out",
                        str(tmp_path / "o")], capture_output=True, env=dict(os.environ, PYTHONPATH=str(REPO)),
                       cwd=REPO, timeout=120)  # bytes: text mode would turn each \r into \n
    assert p.returncode == 0, p.stderr
    assert b"\r" not in p.stderr and b"\r" not in p.stdout  # main redrew a bar: b"\rsmoke_mixed:  32%|..."


def test_a_notice_while_the_kernels_compile(tmp_path: Path, capsys, monkeypatch) -> None:
    import covmj.cli as cli

    monkeypatch.setattr(cli, "_cold_kernels", lambda: True)
    assert main(["run", "smoke_mixed", "--duration", "0.1", "--out", str(tmp_path / "o")]) == 0
    assert "covmj: compiling the numerical kernels on first use" in capsys.readouterr().err
    assert main(["run", "smoke_mixed", "--duration", "0.1", "--quiet", "--out", str(tmp_path / "o")]) == 0
    assert capsys.readouterr().err == ""


def test_the_summary_table_reads_as_a_table(tmp_path: Path, capsys) -> None:
    assert main(["run", "smoke_mixed", "--duration", "0.5", "--quiet", "--out", str(tmp_path / "o")]) == 0
    table = capsys.readouterr().out
    assert re.search(r"^  agents +5 \(\+ 8 obstacle slots\)$", table, re.M), table
    assert "{" not in table and "'" not in table, table
    assert re.search(r"^  settling +cost ratio at stop n/a, cost ratio final [0-9.]+, ", table, re.M), table


def test_the_opengl_error_is_a_whole_sentence() -> None:
    from covmj.render.frames import _first_sentence

    cause = ("an OpenGL platform library has not been loaded into this process, this most likely means that a valid "
             "OpenGL context has not been created before mjr_makeContext was called")
    assert _first_sentence(cause + ". More text.") == cause + "."
    assert _first_sentence("x " * 400).endswith(" ...") and len(_first_sentence("x " * 400)) <= 304


def test_a_large_world_gets_an_arena_linear_in_its_agents() -> None:
    # MuJoCo's own arena estimate grows as nv^2 (39 GB at 10 000 holonomic agents: "Could not allocate memory").
    from covmj.physics.world import _ARENA_FROM, _ARENA_PER_AGENT, AgentConfig, World

    n, side = _ARENA_FROM, 27.0
    agents = [AgentConfig("epuck_holonomic", 0.3 + 0.6 * (k % 45), 0.3 + 0.6 * (k // 45)) for k in range(n)]
    world = World([[0, 0], [side, 0], [side, side], [0, side]], agents)
    assert world.model.narena <= 2 * (world.model.nbody ** 2) + _ARENA_PER_AGENT * n + (64 << 20)
    assert world.model.narena < 0.5e9  # MuJoCo's estimate: 1.8 GB
    world.step()


@pytest.mark.slow
def test_the_documented_agent_limit_composes_and_steps() -> None:
    # 10 000 holonomic agents (MAX_AGENTS): on main the compile failed after 36 s with 3.1 GB.
    side = 60.0
    s = load_scenario("large_coverage", case="holonomic5000", duration=0.05,
                      mission_space={"polygon": [[0, 0], [side, 0], [side, side], [0, side]]},
                      teams={"coverers": {"count": MAX_AGENTS, "start_region": [[0, 0], [side, 0], [side, side],
                                                                                 [0, side]]}})
    assert Simulation(s).run().summary["status"] == "ok"
