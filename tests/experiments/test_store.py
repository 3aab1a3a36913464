"""The sweep folder: never someone else's, one sweep at a time, leftovers and broken runs, permissions, table."""

from __future__ import annotations

import csv
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from covmj import atomic
from covmj.experiments import archive, store
from covmj.experiments.sweep import run_sweep
from covmj.experiments.tasks import expand

TASKS = dict(cases=["i"], runs=3, duration=1.0)


def _tasks(**kw):
    return expand("perturbation", **{**TASKS, **kw})


def _tree(folder: Path) -> dict[str, bytes | None]:
    return {str(p.relative_to(folder)): (p.read_bytes() if p.is_file() else None) for p in folder.rglob("*")}


def test_a_folder_with_other_files_is_refused_and_left_as_it_was(tmp_path: Path, instant) -> None:
    (tmp_path / "notes.tmp").write_text("mine")
    (tmp_path / "runs" / ".tmp-photos").mkdir(parents=True)
    (tmp_path / "runs" / ".tmp-photos" / "a.jpg").write_text("mine too")
    before = _tree(tmp_path)
    with pytest.raises(ValueError, match=r"not a sweep folder \(no manifest.json; it holds notes.tmp, runs\)"):
        run_sweep(_tasks(), tmp_path, instant(), quiet=True)
    assert _tree(tmp_path) == before
    (tmp_path / "manifest.json").write_text('{"name": "a web app"}')  # valid JSON, not ours, no runs of ours
    (tmp_path / "runs" / ".tmp-photos" / "a.jpg").unlink()
    (tmp_path / "runs" / ".tmp-photos").rmdir()
    (tmp_path / "runs").rmdir()
    with pytest.raises(ValueError, match="manifest.json: not a covmj sweep manifest"):
        run_sweep(_tasks(), tmp_path, instant(), quiet=True)


def test_leftovers_of_a_killed_store_are_removed_and_nothing_else(tmp_path: Path, instant) -> None:
    run_sweep(_tasks(runs=1), tmp_path, instant(), quiet=True)
    runs_dir = tmp_path / "runs"
    left = [runs_dir / "..tmp-x.ab12.tmp", runs_dir / ".tmp-perturbation_x", runs_dir / f"{atomic.TEMP_PREFIX}x.1"]
    for folder in left:  # what older and current stores leave when killed mid-write: folders with files
        folder.mkdir()
        (folder / "summary.json").write_text("{")
    for f in (tmp_path / ".manifest.json.k2j3l4m5.tmp", runs_dir / ".x.failed.json.abcdefgh.tmp",
              tmp_path / f"{atomic.TEMP_PREFIX}runs.csv.q"):
        f.write_text("partial")
    mine = [tmp_path / "README", runs_dir / "notes", runs_dir / "holiday.tmp"]
    for f in mine:
        f.write_text("keep")
    done = run_sweep(_tasks(runs=2), tmp_path, instant(), quiet=True)
    assert (done.skipped, done.ran) == (1, 1)
    assert sorted(p.name for p in tmp_path.rglob("*") if p.name.startswith(".")) == []
    assert all(f.read_text() == "keep" for f in mine)


def test_a_sweep_folder_is_used_by_one_sweep_at_a_time(tmp_path: Path, instant, cli, cli_env) -> None:
    with store.locked(tmp_path):
        with pytest.raises(ValueError, match=rf"^{tmp_path} is in use by another sweep \(pid {os.getpid()}\)$"):
            run_sweep(_tasks(), tmp_path, instant(), quiet=True)
        argv = cli("sweep", "perturbation", "--case", "i", "--runs", "1", "--quiet", "--out", str(tmp_path))
        r = subprocess.run(argv, env=cli_env, capture_output=True, text=True, timeout=120)
        assert r.returncode == 2
        assert r.stderr == f"covmj: error: {tmp_path} is in use by another sweep (pid {os.getpid()})\n"
    # A lock left by a dead process is free (flock ends with its process); its stale pid file is taken over.
    dead = subprocess.Popen([sys.executable, "-c", "pass"])
    dead.wait()
    (tmp_path / ".covmj-sweep.pid").write_text(f"{dead.pid}\n")
    assert run_sweep(_tasks(), tmp_path, instant(), quiet=True).ran == 3
    assert not (tmp_path / ".covmj-sweep.pid").exists()


def test_a_truncated_summary_is_named_moved_aside_and_run_again(tmp_path: Path, instant) -> None:
    tasks = _tasks()
    run_sweep(tasks, tmp_path, instant(), quiet=True)
    broken = store.run_dir(tmp_path, tasks[1].id) / "summary.json"
    text = broken.read_text()
    broken.write_text(text[: len(text) // 2])
    with pytest.raises(ValueError, match=rf"^{broken}: unreadable \("):  # a reader names the file
        list(store.records(tmp_path))
    backend = instant()
    with pytest.warns(UserWarning, match=rf"{broken}: unreadable .*; moved to {tmp_path / 'broken' / tasks[1].id}, "
                                         "it runs again"):
        done = run_sweep(tasks, tmp_path, backend, quiet=True)
    assert backend.ran == [tasks[1].id] and (done.skipped, done.ran) == (2, 1)
    assert (tmp_path / "broken" / tasks[1].id / "summary.json").read_text() == text[: len(text) // 2]
    assert len(list(store.records(tmp_path))) == 3


def test_a_corrupt_manifest_is_named_kept_and_rebuilt(tmp_path: Path, instant) -> None:
    tasks = _tasks()
    run_sweep(tasks[:2], tmp_path, instant(), quiet=True)
    (tmp_path / "manifest.json").write_text('{"covmj_version": "0.1.0", "tas')
    with pytest.warns(UserWarning, match=rf"{tmp_path / 'manifest.json'}: unreadable .*; kept as "
                                         rf"{tmp_path / 'broken' / 'manifest.json'}, the manifest is rebuilt"):
        done = run_sweep(tasks, tmp_path, instant(), quiet=True)
    assert (done.skipped, done.ran) == (2, 1)
    manifest = json.loads((tmp_path / "manifest.json").read_text())
    assert [t["status"] for t in manifest["tasks"]] == ["done"] * 3
    assert (tmp_path / "broken" / "manifest.json").read_text() == '{"covmj_version": "0.1.0", "tas'


def test_a_failed_marker_beside_its_stored_run_is_dropped(tmp_path: Path, instant) -> None:
    tasks = _tasks()
    run_sweep(tasks, tmp_path, instant(fail={1}), quiet=True)
    marker = tmp_path / "runs" / f"{tasks[1].id}.failed.json"
    stale = marker.read_bytes()
    run_sweep(tasks, tmp_path, instant(), quiet=True)
    marker.write_bytes(stale)  # a kill between the folder's rename and the marker's removal
    run_sweep(tasks, tmp_path, instant(), quiet=True)
    assert not marker.exists()
    with open(tmp_path / "runs.csv", newline="") as f:
        assert [r["status"] for r in csv.DictReader(f)] == ["done"] * 3


@pytest.mark.parametrize("mask", [0o022, 0o002])
def test_bookkeeping_files_follow_the_umask(tmp_path: Path, instant, mask: int) -> None:
    old = os.umask(mask)
    try:
        run_sweep(_tasks(), tmp_path / "s", instant(fail={2}), quiet=True)
    finally:
        os.umask(old)
    files = [p for p in (tmp_path / "s").rglob("*") if p.is_file()]
    assert {p.name for p in files} >= {"manifest.json", "runs.csv", "task.json", "summary.json", "run.npz"}
    assert any(p.name.endswith(".failed.json") for p in files)
    assert {p.name: oct(p.stat().st_mode & 0o777) for p in files} == {p.name: oct(0o666 & ~mask) for p in files}


def test_the_table_has_every_count_column_and_one_status(tmp_path: Path, instant) -> None:
    from covmj.control.causes import CAUSES
    from covmj.control.taxonomy import CLASSES
    from covmj.physics.collisions import KINDS

    run_sweep(_tasks(), tmp_path, instant(fail={2}), quiet=True)
    with open(tmp_path / "runs.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    columns = list(rows[0])
    assert columns[:9] == ["id", "status", "error", "scenario", "case", "preset", "avoidance", "seed", "duration"]
    expected = ([f"collisions.by_kind.{k}" for k in KINDS] + [f"collisions.by_cause.{c}" for c in CAUSES]
                + [f"collisions.by_class.{c}" for c in CLASSES])
    assert [c for c in columns if c.startswith("collisions.by_")] == expected  # none happened: all there
    assert [c for c in columns if "status" in c or "error" in c] == ["status", "error"]
    assert [(r["status"], r["collisions.by_kind.robot-robot"]) for r in rows] == [("done", "0"), ("done", "0"),
                                                                                   ("failed", "")]


def test_a_diverged_run_is_not_a_complete_one(tmp_path: Path, instant) -> None:
    tasks = _tasks()
    run_sweep(tasks, tmp_path, instant(), quiet=True)
    path = store.run_dir(tmp_path, tasks[0].id) / "summary.json"
    summary = json.loads(path.read_text())
    path.write_text(json.dumps({**summary, "status": "diverged", "error": "the physics diverged at t = 0.4 s"}))
    run_sweep(tasks, tmp_path, instant(), quiet=True)
    with open(tmp_path / "runs.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    assert [(r["status"], r["error"]) for r in rows][0] == ("diverged", "the physics diverged at t = 0.4 s")
    groups, failed = archive.load(tmp_path)  # what the report reads: the diverged run is not among the complete
    assert sum(len(g.runs) for g in groups) == 2
    assert [(f["id"], f["status"]) for f in failed] == [(tasks[0].id, "diverged")]


def test_an_edited_scenario_is_not_mixed_into_its_earlier_runs(tmp_path: Path, instant) -> None:
    scenario = tmp_path / "mine.toml"
    text = (Path(__file__).resolve().parents[2] / "scenarios" / "smoke_mixed.toml").read_text()
    scenario.write_text(text)
    out = tmp_path / "s"
    run_sweep(expand(str(scenario), runs=2, duration=1.0), out, instant(), quiet=True)
    scenario.write_text(text.replace("[sensing]", "# edited\n[sensing]", 1))
    assert "# edited" in scenario.read_text()
    tasks = expand(str(scenario), runs=4, duration=1.0)
    with pytest.raises(ValueError, match=rf"^--out {out}: its 2 complete run\(s\) of smoke_mixed with preset covmj "
                                         rf"were made from other contents of {scenario} or of the preset"):
        run_sweep(tasks, out, instant(), quiet=True)
    assert len(list(store.records(out))) == 2
    scenario.write_text(text)  # the same content again: the same runs
    assert run_sweep(expand(str(scenario), runs=4, duration=1.0), out, instant(), quiet=True).skipped == 2
