"""``covmj falsify``: one-line errors at the door; what it finds replays exactly and becomes a pytest file."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from covmj import cli
from covmj.falsify.command import Settings, falsify
from tests.falsify.conftest import REPO, InlineBackend


def _error(capsys, *argv: str) -> str:
    code = cli.main(list(argv))
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1 and err.startswith("covmj: error: "), err
    return err.strip()


def test_bad_input_is_a_one_line_error(capsys, tmp_path: Path) -> None:
    out = str(tmp_path / "f")
    assert "--budget: expected an integer in [1, 100000], got 0" in _error(capsys, "falsify", "perturbation", "--budget", "0",
                                                                   "--out", out)
    assert "--objective: expected one of clearance, collisions, cost, got 'speed'" in _error(
        capsys, "falsify", "perturbation", "--objective", "speed", "--budget", "5", "--out", out)
    assert "--method: expected one of cmaes, random" in _error(capsys, "falsify", "perturbation", "--method", "grid",
                                                               "--budget", "5", "--out", out)
    assert "--noise: expected LO,HI" in _error(capsys, "falsify", "perturbation", "--noise", "a", "--budget", "5",
                                               "--out", out)
    assert "--noise: expected LO <= HI" in _error(capsys, "falsify", "perturbation", "--noise", "0.05,0.01",
                                                  "--budget", "5", "--out", out)
    assert "--physics: expected one of mujoco, kinematic" in _error(capsys, "falsify", "perturbation", "--physics",
                                                                    "rigid", "--budget", "5", "--out", out)
    assert "case 'vii' not found" in _error(capsys, "falsify", "perturbation", "--case", "vii", "--budget", "5",
                                            "--out", out)
    still = tmp_path / "still.toml"
    still.write_text('[mission_space]\npolygon = [[0, 0], [1, 0], [1, 1], [0, 1]]\n[[teams]]\nname = "a"\n'
                     'model = "epuck_holonomic"\nstart_poses = [[0.5, 0.5, 0.0]]\n')
    assert "still: nothing to search" in _error(capsys, "falsify", str(still), "--budget", "5", "--out", out)
    (tmp_path / "theirs").mkdir()
    (tmp_path / "theirs" / "notes.txt").write_text("mine")
    assert "not a falsify folder" in _error(capsys, "falsify", "perturbation", "--budget", "5", "--out",
                                            str(tmp_path / "theirs"))
    assert not (tmp_path / "f").exists()


def test_what_it_finds_replays_exactly_and_becomes_a_test(tmp_path: Path, short_scenario: Path) -> None:
    out, test = tmp_path / "found", tmp_path / "tests" / "test_found.py"
    test.parent.mkdir()
    rep = falsify(Settings(str(short_scenario), case="vi", budget=16, physics="kinematic", confirm=2), out, InlineBackend(),
                  quiet=True, command=["covmj", "falsify", "..."], emit_test=test).report
    w = rep["worst"]
    assert rep["replay"]["reproduced"] and rep["replay"]["min_clearance_m"] == w["min_clearance_m"]
    assert w["value"] == w["min_clearance_m"] == min(rep["search"]["best_so_far"])
    assert len(rep["confirmed"]) == 2 and all("min_clearance_m" in c["mujoco"] for c in rep["confirmed"])
    assert rep["confirmed"][0]["id"] == w["id"]
    assert json.loads((out / "worst.json").read_text()) == rep
    assert (out / "report.md").read_text().startswith("# covmj falsify: short case vi")
    assert len((out / "search.csv").read_text().splitlines()) == 1 + 16 + 2
    # covmj run of the written file, as a user types it: the same run
    assert cli.main(["run", str(out / "worst.toml"), "--quiet", "--json", "--out", str(tmp_path / "again")]) == 0
    again = json.loads((tmp_path / "again" / "summary.json").read_text())
    assert again["min_clearance_m"] == w["min_clearance_m"]
    assert again["collisions"]["events"] == w["events"]
    # the emitted file under plain pytest, from another folder
    env = {k: v for k, v in os.environ.items() if k != "PYTEST_ADDOPTS"}
    env["PYTHONPATH"] = os.pathsep.join([str(REPO), env.get("PYTHONPATH", "")]).rstrip(os.pathsep)
    p = subprocess.run([sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", str(test)],
                       capture_output=True, text=True, cwd=tmp_path, env=env, timeout=600)
    last = p.stdout.strip().splitlines()[-1]
    mujoco = rep["confirmed"][0]["mujoco"]["collisions"]
    expected = {"xfailed": int(bool(w["collisions"])) + int(bool(mujoco))}
    expected["passed"] = 2 - expected["xfailed"]
    for word, n in expected.items():
        assert (f"{n} {word}" in last) == (n > 0), p.stdout


@pytest.mark.slow
def test_the_command_on_the_pool_resumes_after_ctrl_c_to_the_same_result(tmp_path: Path, short_scenario: Path) -> None:
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(REPO), env.get("PYTHONPATH", "")]).rstrip(os.pathsep)

    def cmd(out: Path) -> list[str]:
        return [sys.executable, "-m", "covmj", "falsify", str(short_scenario), "--budget", "24", "--physics",
                "kinematic", "--confirm", "1", "--workers", "2", "--quiet", "--out", str(out)]

    def result(out: Path) -> dict:
        rep = json.loads((out / "worst.json").read_text())
        return {"worst": rep["worst"], "best_so_far": rep["search"]["best_so_far"], "confirmed": rep["confirmed"]}

    whole = subprocess.run(cmd(tmp_path / "whole"), capture_output=True, text=True, env=env, timeout=900)
    assert whole.returncode == 0, whole.stderr
    cut = subprocess.Popen(cmd(tmp_path / "cut"), stderr=subprocess.PIPE, text=True, env=env)
    deadline = time.time() + 600
    while time.time() < deadline and len(list((tmp_path / "cut").glob("candidates/*.json"))) < 5:
        time.sleep(0.2)
    cut.send_signal(signal.SIGINT)
    _, err = cut.communicate(timeout=120)
    assert cut.returncode == 130 and "the same command again resumes" in err, err
    stored = len(list((tmp_path / "cut").glob("candidates/*.json")))
    assert 5 <= stored < 25
    again = subprocess.run(cmd(tmp_path / "cut"), capture_output=True, text=True, env=env, timeout=900)
    assert again.returncode == 0, again.stderr
    assert result(tmp_path / "cut") == result(tmp_path / "whole")
    assert json.loads((tmp_path / "cut" / "worst.json").read_text())["search"]["ran"] == 25 - stored


@pytest.mark.slow
def test_ray_runs_the_same_search_as_the_pool(tmp_path: Path, short_scenario: Path) -> None:
    pytest.importorskip("ray")
    from covmj.experiments.backends import backend

    settings = Settings(str(short_scenario), case="vi", budget=12, physics="kinematic", confirm=1)
    inline = falsify(settings, tmp_path / "inline", InlineBackend(), quiet=True).report
    ray = falsify(settings, tmp_path / "ray", backend(2, ray=True), quiet=True).report
    assert ray["worst"] == inline["worst"] and ray["confirmed"] == inline["confirmed"]
    assert ray["search"]["best_so_far"] == inline["search"]["best_so_far"] and ray["search"]["ran"] == 13
