"""Sweeps through the local pool and Ray (a local instance, and a head joined by address); resume."""

from __future__ import annotations

import csv
import importlib.util
import json
import os
import shutil
import socket
import subprocess
import sys
from pathlib import Path

import pytest

from covmj.experiments.backends import PoolBackend, RayBackend
from covmj.experiments.sweep import run_sweep
from covmj.experiments.tasks import expand

needs_ray = pytest.mark.skipif(importlib.util.find_spec("ray") is None,
                               reason="ray is not installed (pip install 'covmj[ray]', also in the test extra)")

TASKS = dict(cases=["i"], runs=3, duration=1.5)


def test_pool_sweep_writes_complete_folders_a_manifest_and_a_table(pool_sweep: Path) -> None:
    folders = sorted(p for p in (pool_sweep / "runs").iterdir())
    assert [p.name for p in folders] == [t.id for t in sorted(expand("perturbation", **TASKS), key=lambda t: t.id)]
    for p in folders:
        assert sorted(f.name for f in p.iterdir()) == ["run.npz", "summary.json", "task.json"]
    manifest = json.loads((pool_sweep / "manifest.json").read_text())
    assert manifest["covmj_version"] and [t["status"] for t in manifest["tasks"]] == ["done"] * 3
    with open(pool_sweep / "runs.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    assert [r["seed"] for r in rows] == ["0", "1", "2"]
    for r in rows:
        s = json.loads((pool_sweep / "runs" / r["id"] / "summary.json").read_text())
        assert float(r["coverage_cost_final"]) == pytest.approx(s["coverage_cost_final"], rel=1e-12)
        assert int(r["collisions.total"]) == s["collisions"]["total"]
        assert r["case"] == "i" and r["preset"] == "covmj" and r["avoidance"] == "true"
        assert sum(int(v) for k, v in r.items() if k.startswith("collisions.by_class.")) == s["collisions"]["total"]
        # The worker's CPU time is part of its wall time (one thread per worker).
        assert 0 < float(r["task_cpu_s"]) <= float(r["task_wall_s"]) + 0.05


def test_the_table_reads_with_pandas(pool_sweep: Path) -> None:
    pd = pytest.importorskip("pandas")
    df = pd.read_csv(pool_sweep / "runs.csv")
    assert len(df) == 3 and df["avoidance"].dtype == bool
    assert df["coverage_ratio_final"].dtype.kind == "f"


def test_rerun_skips_finished_runs_without_rewriting_them(pool_sweep: Path, tmp_path: Path, summaries) -> None:
    out = tmp_path / "copy"
    shutil.copytree(pool_sweep, out)
    mtimes = {f: f.stat().st_mtime_ns for f in out.glob("runs/*/*")}
    tasks = expand("perturbation", cases=["i"], runs=4, duration=1.5)  # one more seed than before
    done = run_sweep(tasks, out, PoolBackend(1), quiet=True)
    assert (done.skipped, done.ran, done.failed) == (3, 1, 0)
    assert {f: f.stat().st_mtime_ns for f in mtimes} == mtimes
    assert len(summaries(out)) == 4


@needs_ray
def test_ray_local_instance_gives_the_pool_summaries(pool_sweep: Path, tmp_path: Path, summaries) -> None:
    run_sweep(expand("perturbation", **TASKS), tmp_path, RayBackend(2), quiet=True)
    assert summaries(tmp_path) == summaries(pool_sweep)


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@needs_ray
def test_ray_cluster_joined_by_address_gives_the_pool_summaries(pool_sweep: Path, tmp_path: Path, summaries,
                                                                cli_env) -> None:
    exe = shutil.which("ray", path=os.pathsep.join([str(Path(sys.executable).parent), os.environ["PATH"]]))
    assert exe, "ray is importable but its `ray` command is missing"
    port = _free_port()
    try:
        subprocess.run([exe, "start", "--head", f"--port={port}", "--node-ip-address=127.0.0.1", "--num-cpus=2",
                        "--include-dashboard=false"], check=True, capture_output=True, timeout=180, env=cli_env)
        run_sweep(expand("perturbation", **TASKS), tmp_path, RayBackend(2, f"127.0.0.1:{port}"), quiet=True)
    finally:
        subprocess.run([exe, "stop"], capture_output=True, timeout=120)
    assert summaries(tmp_path) == summaries(pool_sweep)


@needs_ray
def test_ray_missing_cluster_is_a_one_line_error(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="--ray 127.0.0.1:1: no Ray cluster there"):
        with RayBackend(1, "127.0.0.1:1"):
            pass


def test_ray_not_installed_is_a_one_line_error_naming_the_extra(tmp_path: Path, cli_env) -> None:
    # sys.modules["ray"] = None makes `import ray` fail as if it were not installed.
    argv = ["sweep", "perturbation", "--case", "i", "--runs", "1", "--ray", "--out", str(tmp_path)]
    code = f"import sys; sys.modules['ray'] = None; from covmj.cli import main; sys.exit(main({argv!r}))"
    r = subprocess.run([sys.executable, "-c", code], env=cli_env, capture_output=True, text=True, timeout=120)
    assert r.returncode == 2
    assert r.stderr.strip() == "covmj: error: --ray: ray is not installed (pip install 'covmj[ray]')"
    assert not (tmp_path / "runs").exists()
