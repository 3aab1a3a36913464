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
]


@pytest.mark.parametrize("name, pattern, replacement, key", ABSURD, ids=[a[3] + ":" + a[2][-24:] for a in ABSURD])
def test_absurd_values_are_refused_at_load_naming_file_and_key(tmp_path: Path, name, pattern, replacement,
                                                                 key) -> None:
    path = _edit(tmp_path, name, pattern, replacement)
    with pytest.raises(ScenarioError) as err:
        load_scenario(path)
    message = str(err.value)
    assert message.startswith(f"edited.toml: {key}: ") and "\n" not in message, message
    assert "expected" in message or "too small" in message or "need" in message, message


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
