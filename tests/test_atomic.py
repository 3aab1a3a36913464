"""covmj.atomic: atomic files and folders, refused outputs, leftovers by name, a probe that writes bytes."""

from __future__ import annotations

import os
import signal
import stat
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

from covmj import atomic


def _mode(path: Path) -> int:
    return stat.S_IMODE(os.stat(path).st_mode)


def test_write_bytes_replaces_the_file_and_leaves_no_temporary(tmp_path: Path) -> None:
    target = tmp_path / "sub" / "a.xml"
    atomic.write_bytes(target, b"one")
    atomic.write_text(target, "two")
    assert target.read_text() == "two"
    assert sorted(p.name for p in target.parent.iterdir()) == ["a.xml"]


@pytest.mark.parametrize("mask, mode", [(0o022, 0o644), (0o077, 0o600), (0o002, 0o664)])
def test_files_and_folders_follow_the_umask(tmp_path: Path, mask: int, mode: int) -> None:
    old = os.umask(mask)
    try:
        atomic.write_bytes(tmp_path / "f", b"x")
        with atomic.temp_folder(tmp_path, "d") as tmp:
            folder_mode = _mode(tmp)
    finally:
        os.umask(old)
    assert _mode(tmp_path / "f") == mode
    assert folder_mode == (0o777 & ~mask)


@pytest.mark.parametrize("failure", [RuntimeError, KeyboardInterrupt])
def test_an_error_or_interrupt_inside_replacing_keeps_the_old_file(tmp_path: Path, failure: type) -> None:
    target = tmp_path / "keep.txt"
    target.write_text("old")
    with pytest.raises(failure):
        with atomic.replacing(target, "w") as f:
            f.write("half")
            raise failure()
    assert target.read_text() == "old" and os.listdir(tmp_path) == ["keep.txt"]


def test_symlinks_folders_and_device_nodes_are_refused_not_written_through(tmp_path: Path) -> None:
    victim = tmp_path / "victim"
    victim.write_text("keep me")
    link = tmp_path / "link"
    link.symlink_to(victim)
    for path, kind in ((link, "symbolic link"), (tmp_path, "folder")):
        with pytest.raises(ValueError, match=f"{path}: is a {kind}"):
            atomic.write_bytes(path, b"x")
    assert victim.read_text() == "keep me" and link.is_symlink()
    fifo = tmp_path / "fifo"
    os.mkfifo(fifo)
    with pytest.raises(ValueError, match="not a regular file"):
        atomic.write_bytes(fifo, b"x")
    if os.geteuid() == 0:  # making a device node needs root
        dev = tmp_path / "null"
        os.mknod(dev, 0o666 | stat.S_IFCHR, os.makedev(1, 3))
        with pytest.raises(ValueError, match="is a device node"):
            atomic.write_bytes(dev, b"x")
        assert dev.is_char_device()


def test_the_temporary_is_made_exclusively_so_a_planted_link_is_never_followed(tmp_path: Path) -> None:
    victim = tmp_path / "victim"
    victim.write_text("keep me")
    for i in range(20):  # every predictable name a writer might have used
        (tmp_path / f"{atomic.TEMP_PREFIX}out.xml.{i}.tmp").symlink_to(victim)
    atomic.write_bytes(tmp_path / "out.xml", b"new")
    assert victim.read_text() == "keep me" and (tmp_path / "out.xml").read_bytes() == b"new"


def test_swap_folder_replaces_a_folder_as_a_whole(tmp_path: Path) -> None:
    out = tmp_path / "out"
    for content in ("first", "second"):
        with atomic.temp_folder(tmp_path, out.name) as tmp:
            (tmp / "a").write_text(content)
            atomic.swap_folder(tmp, out)
    assert (out / "a").read_text() == "second"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out"]


def test_swap_folder_without_exchange_renames_aside(tmp_path: Path, monkeypatch) -> None:
    monkeypatch.setattr(atomic, "_exchange", lambda a, b: False)
    out = tmp_path / "out"
    out.mkdir()
    (out / "a").write_text("old")
    with atomic.temp_folder(tmp_path, "out") as tmp:
        (tmp / "a").write_text("new")
        atomic.swap_folder(tmp, out)
    assert (out / "a").read_text() == "new" and sorted(os.listdir(tmp_path)) == ["out"]


def test_temp_folder_is_removed_on_error(tmp_path: Path) -> None:
    with pytest.raises(OSError):
        with atomic.temp_folder(tmp_path, "x") as tmp:
            (tmp / "f").write_text("x")
            raise OSError("full")
    assert os.listdir(tmp_path) == []


def test_leftovers_are_recognised_by_name_and_nothing_else_is_touched(tmp_path: Path) -> None:
    mine_file = tmp_path / f"{atomic.TEMP_PREFIX}runs.csv.abc.tmp"
    mine_dir = tmp_path / f"{atomic.TEMP_PREFIX}run-1.xyz.tmp"
    mine_file.write_text("half")
    mine_dir.mkdir()
    (mine_dir / "summary.json").write_text("{")
    victim = tmp_path / "victim"
    victim.mkdir()
    (victim / "keep").write_text("keep")
    mine_link = tmp_path / f"{atomic.TEMP_PREFIX}link"
    mine_link.symlink_to(victim)
    users = [tmp_path / n for n in ("notes.tmp", ".tmp-x", "..tmp-x.ab12.tmp", "a.covmj-tmp-")]
    for p in users:
        p.write_text("user's")
    assert atomic.is_leftover(mine_file) and atomic.is_leftover(mine_dir)
    assert not any(atomic.is_leftover(p) for p in users)
    removed = atomic.remove_leftovers(tmp_path)
    assert sorted(removed) == sorted([mine_file, mine_dir, mine_link])
    assert all(p.read_text() == "user's" for p in users) and (victim / "keep").read_text() == "keep"
    assert atomic.remove_leftovers(tmp_path / "absent") == []


def test_deferred_interrupts_hold_a_signal_until_the_block_ends() -> None:
    got = []
    stop = threading.Event()
    other = threading.Thread(target=stop.wait)  # a process signal may be taken by any thread (tqdm's monitor)
    other.start()
    old = signal.signal(signal.SIGTERM, lambda *a: got.append("term"))
    try:
        with atomic.deferred_interrupts():
            os.kill(os.getpid(), signal.SIGTERM)
            for _ in range(1000):  # give the handler every chance to run
                time.sleep(0)
            assert got == []
        assert got == ["term"]
        assert signal.getsignal(signal.SIGTERM) is not None and got == ["term"]
    finally:
        signal.signal(signal.SIGTERM, old)
        stop.set()
        other.join()


def test_deferred_interrupts_in_a_thread_mask_the_signals() -> None:
    seen = []

    def work() -> None:
        with atomic.deferred_interrupts():
            seen.append(signal.SIGINT in signal.pthread_sigmask(signal.SIG_BLOCK, set()))
        seen.append(signal.SIGINT in signal.pthread_sigmask(signal.SIG_BLOCK, set()))

    t = threading.Thread(target=work)
    t.start()
    t.join()
    assert seen == [True, False]


def test_check_writable_names_what_is_wrong(tmp_path: Path) -> None:
    assert atomic.check_writable(tmp_path / "a" / "b") == tmp_path
    assert atomic.check_writable(tmp_path / "a", beside=True) == tmp_path
    (tmp_path / "file").write_text("x")
    with pytest.raises(ValueError, match=r"--out .*file/x: .*file is a file, not a folder"):
        atomic.check_writable(tmp_path / "file" / "x", "--out")
    with pytest.raises(ValueError, match="is 260 bytes long; this file system allows 255"):
        atomic.check_writable(tmp_path / ("x" * 260), "--out", beside=True)
    assert os.listdir(tmp_path) == ["file"]  # the probe is gone


def test_check_writable_finds_a_full_disk_that_an_empty_probe_misses(tmp_path: Path) -> None:
    # RLIMIT_FSIZE makes every byte written fail with EFBIG, as a full disk fails with ENOSPC: creating an
    # empty file or folder still works, so only a probe that writes bytes finds it.
    code = (
        "import resource, signal, sys, tempfile, os\n"
        "from covmj import atomic\n"
        "signal.signal(signal.SIGXFSZ, signal.SIG_IGN)\n"
        "resource.setrlimit(resource.RLIMIT_FSIZE, (1000, 1000))\n"
        f"os.rmdir(tempfile.mkdtemp(dir={str(tmp_path)!r}))\n"
        "try:\n"
        f"    atomic.check_writable({str(tmp_path)!r}, '--out')\n"
        "except ValueError as err:\n"
        "    print(err); sys.exit(3)\n"
    )
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert p.returncode == 3, p.stderr
    assert "cannot write in" in p.stdout and "too large" in p.stdout.lower()
    assert os.listdir(tmp_path) == []


def test_check_replaceable_folder_refuses_the_current_folder_and_foreign_files(tmp_path: Path, monkeypatch) -> None:
    monkeypatch.chdir(tmp_path)
    for out in (".", "", "..", "a/.."):
        with pytest.raises(ValueError, match="current folder"):
            atomic.check_replaceable_folder(Path(out), ("summary.json",), "--out")
    (tmp_path / "other").mkdir()
    (tmp_path / "other" / "thesis.tex").write_text("x")
    with pytest.raises(ValueError, match="thesis.tex"):
        atomic.check_replaceable_folder(tmp_path / "other", ("summary.json",))
    atomic.check_replaceable_folder(tmp_path / "new", ("summary.json",))
