"""Ctrl-C stops a sweep cleanly; the same command resumes it without recomputing; failures are recorded."""

from __future__ import annotations

import csv
import json
import signal
import subprocess
import time
from pathlib import Path


def test_interrupted_sweep_resumes_to_completion_and_records_the_failed_run(tmp_path: Path, cli, cli_env,
                                                                            summaries) -> None:
    out = tmp_path / "sweep"
    # count=50 passes the load-time area bound but random placement cannot fit it (random sequential
    # packing jams near 55 % of the area): a run that fails at run time, for real.
    args = cli("sweep", "perturbation", "--case", "i", "--runs", "4", "--duration", "10", "--workers", "2",
               "--set", "teams.robots.count=12,50", "--out", str(out))
    p = subprocess.Popen(args, env=cli_env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.time() + 120
    while time.time() < deadline and p.poll() is None and not list(out.glob("runs/*/summary.json")):
        time.sleep(0.05)
    p.send_signal(signal.SIGINT)
    _, err = p.communicate(timeout=60)
    assert p.returncode == 130, err
    assert err.strip().splitlines()[-1].startswith("covmj: interrupted:")
    assert not [f for f in out.rglob("*") if f.name.startswith(".")], "temporary files left behind"
    kept = sorted(out.glob("runs/*/summary.json"))
    assert 1 <= len(kept) < 4, "the interrupt came too late to test anything"
    for folder in (f.parent for f in kept):
        assert sorted(f.name for f in folder.iterdir()) == ["run.npz", "summary.json", "task.json"]
    mtimes = {f: f.stat().st_mtime_ns for f in out.glob("runs/*/*")}

    r = subprocess.run(args + ["--quiet"], env=cli_env, capture_output=True, text=True, timeout=300)
    assert r.returncode == 1, r.stderr  # finished, with failed runs
    assert len(summaries(out)) == 4
    assert {f: f.stat().st_mtime_ns for f in mtimes if f.exists()} == mtimes
    failed = sorted(out.glob("runs/*.failed.json"))
    assert len(failed) == 4 and "no room for 50 agents" in json.loads(failed[0].read_text())["error"]
    with open(out / "runs.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    assert sorted(r["status"] for r in rows) == ["done"] * 4 + ["failed"] * 4
    assert all("StartPlacementError" in r["error"] for r in rows if r["status"] == "failed")
    statuses = [t["status"] for t in json.loads((out / "manifest.json").read_text())["tasks"]]
    assert sorted(statuses) == ["done"] * 4 + ["failed"] * 4


def _wait_for_summary(out: Path, p: subprocess.Popen, timeout: float = 120) -> None:
    deadline = time.time() + timeout
    while time.time() < deadline and p.poll() is None and not list(out.glob("runs/*/summary.json")):
        time.sleep(0.02)


def test_sigterm_says_what_is_there(tmp_path: Path, cli, cli_env) -> None:
    out = tmp_path / "sweep"
    p = subprocess.Popen(cli("sweep", "recharging", "--runs", "4", "--duration", "60", "--workers", "1", "--quiet",
                             "--out", str(out)), env=cli_env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    _wait_for_summary(out, p)
    p.send_signal(signal.SIGTERM)
    _, err = p.communicate(timeout=60)
    kept = len(list(out.glob("runs/*/summary.json")))
    assert p.returncode == 143, err
    assert err.strip().splitlines()[-1].startswith(f"covmj: interrupted: {kept} of 4 runs complete in {out}")
    assert 1 <= kept < 4


def test_a_driver_killed_at_any_moment_leaves_no_worker_and_resumes_to_the_same_runs(
        tmp_path: Path, cli, cli_env, summaries, pool_sweep: Path, processes) -> None:
    out = tmp_path / "sweep"
    args = cli("sweep", "perturbation", "--case", "i", "--runs", "3", "--duration", "1.5", "--workers", "2",
               "--quiet", "--out", str(out))
    for when in ("starting", "after a run", "after a run"):
        p = subprocess.Popen(args, env=cli_env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        if when == "starting":
            time.sleep(1.0)
        else:
            _wait_for_summary(out, p)
        children = processes.children(p.pid)
        p.kill()
        p.wait()
        left = processes.outlived(children)
        assert not left, f"{len(left)} worker(s) outlived a driver killed {when} by 10 s"
    r = subprocess.run(args, env=cli_env, capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    assert summaries(out) == summaries(pool_sweep)
    assert not [f for f in out.rglob("*") if f.name.startswith(".")]
