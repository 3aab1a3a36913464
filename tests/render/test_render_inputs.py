"""``covmj render`` and ``--video`` at their doors: damaged, mismatched or outdated run folders, outputs that are
not regular files, a planted link at a temporary's name, speeds that give no video, a failing encoder, and the
progress bar (issue 20). Every refusal is one line naming the file, exit 2, before anything is drawn."""

from __future__ import annotations

import fcntl
import os
import pty
import shutil
import subprocess
import struct
import sys
import termios
from pathlib import Path

import numpy as np
import pytest

import covmj

ROOT = Path(__file__).resolve().parents[2]
SMALL = ("--width", "96", "--height", "54")


def _covmj(*args: str, gl: str = "egl", **kwargs) -> subprocess.CompletedProcess:
    env = dict(os.environ, PYTHONPATH=str(ROOT), MUJOCO_GL=gl)
    if "stderr" not in kwargs:
        kwargs["capture_output"] = True
    return subprocess.run([sys.executable, "-m", "covmj", *args], text=True, timeout=600, env=env, cwd=ROOT, **kwargs)


def _refused(p: subprocess.CompletedProcess, *words: str) -> str:
    lines = p.stderr.strip().splitlines()
    assert p.returncode == 2 and len(lines) == 1, p.stderr
    assert all(w in lines[0] for w in words), lines[0]
    return lines[0]


@pytest.fixture(scope="module")
def runs(tmp_path_factory) -> dict[str, Path]:
    """Two recorded 1 s runs of recharging (seeds 0 and 1), and one of a copy of its scenario file."""
    root = tmp_path_factory.mktemp("runs")
    out = {}
    for seed in (0, 1):
        out[f"s{seed}"] = covmj.run(covmj.load_scenario("recharging"), seed=seed, duration=1.0).write(root / f"s{seed}")
    own = root / "own.toml"
    shutil.copy(ROOT / "scenarios" / "recharging.toml", own)
    out["own"] = covmj.run(covmj.load_scenario(own), seed=0, duration=1.0).write(root / "own")
    out["own_toml"] = own
    return out


def _copy(src: Path, dst: Path) -> Path:
    shutil.copytree(src, dst)
    return dst


def _rewrite_npz(folder: Path, **changes) -> None:
    with np.load(folder / "run.npz", allow_pickle=False) as z:
        series = {k: z[k] for k in z.files}
    for k, v in changes.items():
        if v is None:
            series.pop(k)
        else:
            series[k] = v
    np.savez_compressed(folder / "run.npz", **series)


# ------------------------------------------------------------------------------ damaged or mismatched run folders
def test_a_truncated_run_npz_is_one_line_naming_it(runs, tmp_path) -> None:
    bad = _copy(runs["s0"], tmp_path / "bad")
    data = (bad / "run.npz").read_bytes()
    (bad / "run.npz").write_bytes(data[:len(data) // 2])
    _refused(_covmj("render", str(bad), "--out", str(tmp_path / "v.mp4"), *SMALL), str(bad / "run.npz"),
             "cannot be read")
    assert not (tmp_path / "v.mp4").exists()


@pytest.mark.parametrize("text, words", [("[]", ("expected a JSON object", "list")),
                                         ('{"status": "ok", "scen', ("cannot be read",)),
                                         ('{"status": "ok"}', ("lacks 'scenario'",))])
def test_a_summary_that_is_not_a_summary_is_one_line_naming_it(runs, tmp_path, text, words) -> None:
    bad = _copy(runs["s0"], tmp_path / "bad")
    (bad / "summary.json").write_text(text)
    _refused(_covmj("render", str(bad), "--out", str(tmp_path / "v.mp4"), *SMALL), str(bad / "summary.json"), *words)


@pytest.mark.parametrize("key, value, words", [
    ("poses", lambda s: s["poses"][:, :, :2], ("poses: expected finite numbers of shape",)),
    ("poses", lambda s: np.where(s["poses"] > 0.5, np.nan, s["poses"]), ("poses: expected finite",)),
    ("t", lambda s: s["t"][::-1].copy(), ("t: expected increasing",)),
    ("states", lambda s: s["states"][:, :2], ("states: expected labels",)),
    ("seed", lambda s: np.asarray(-1), ("seed: expected an integer >= 0",)),
    ("drawn_0_tick", lambda s: s["drawn_0_tick"] + 5, ("drawn_0_tick: expected",)),
])
def test_a_wrong_shaped_array_is_one_line_naming_the_file_and_the_array(runs, tmp_path, key, value, words) -> None:
    bad = _copy(runs["s0"], tmp_path / "bad")
    with np.load(bad / "run.npz", allow_pickle=False) as z:
        series = {k: z[k] for k in z.files}
    _rewrite_npz(bad, **{key: value(series)})
    _refused(_covmj("render", str(bad), "--out", str(tmp_path / "v.mp4"), *SMALL), str(bad / "run.npz"), *words)


def test_one_runs_npz_beside_another_runs_summary_is_refused(runs, tmp_path) -> None:
    mixed = _copy(runs["s0"], tmp_path / "mixed")
    shutil.copy(runs["s1"] / "summary.json", mixed / "summary.json")
    _refused(_covmj("render", str(mixed), "--out", str(tmp_path / "v.mp4"), *SMALL), str(mixed / "summary.json"),
             "is not the summary of", "seed 1 there, 0 in run.npz")


def test_a_scenario_edited_since_the_run_is_refused(runs, tmp_path) -> None:
    toml = runs["own_toml"]
    text = toml.read_text()
    try:
        toml.write_text(text.replace("[[0.0, 0.0], [1.2, 0.0], [1.2, 0.15], [0.0, 0.15]]",
                                     "[[0.0, 0.0], [1.2, 0.0], [1.2, 0.3], [0.0, 0.3]]"))
        assert toml.read_text() != text  # the charging strip moved
        _refused(_covmj("render", str(runs["own"]), "--out", str(tmp_path / "v.mp4"), *SMALL),
                 str(runs["own"] / "run.npz"), "draws differently now", str(toml))
    finally:
        toml.write_text(text)


def test_a_run_written_before_drawings_were_recorded_is_refused_naming_what_it_lacks(runs, tmp_path) -> None:
    old = _copy(runs["s0"], tmp_path / "old")
    _rewrite_npz(old, drawn_team=None, drawn_name=None, video_digest=None)
    _refused(_covmj("render", str(old), "--out", str(tmp_path / "v.mp4"), *SMALL), str(old / "run.npz"),
             "lacks drawn_team, drawn_name, video_digest", "run it again")


# ------------------------------------------------------------------------------ outputs and speeds
def test_an_output_that_is_not_a_regular_file_is_refused_and_left_alone(runs, tmp_path) -> None:
    fifo = tmp_path / "fifo.mp4"
    os.mkfifo(fifo)
    _refused(_covmj("render", str(runs["s0"]), "--out", str(fifo), *SMALL), str(fifo), "not a regular file")
    target = tmp_path / "mine.txt"
    target.write_text("mine")
    link = tmp_path / "link.mp4"
    link.symlink_to(target)
    _refused(_covmj("render", str(runs["s0"]), "--out", str(link), *SMALL), str(link), "symbolic link")
    assert fifo.is_fifo() and link.is_symlink() and target.read_text() == "mine"


def test_a_speed_that_gives_no_playable_video_is_refused_before_the_run(tmp_path) -> None:
    out = tmp_path / "run"
    p = _covmj("run", "recharging", "--duration", "1", "--video", "--speed", "1e-308", "--quiet", "--out", str(out))
    _refused(p, "speed: expected at least 0.05 with a control period of 0.05 s")
    assert not out.exists()  # nothing simulated, nothing lost
    _refused(_covmj("run", "recharging", "--duration", "1", "--video", "--speed", "1000", "--quiet", "--out",
                    str(out)), "speed: 1000 draws a frame every 40 s of a 1 s run")
    assert not out.exists()


def test_render_refuses_a_speed_that_gives_the_run_no_frame(runs, tmp_path) -> None:
    _refused(_covmj("render", str(runs["s0"]), "--out", str(tmp_path / "v.mp4"), "--speed", "1e-308"), "speed:")
    _refused(_covmj("render", str(runs["s0"]), "--out", str(tmp_path / "v.mp4"), "--speed", "1e308"), "speed:")
    assert not (tmp_path / "v.mp4").exists()


@pytest.mark.parametrize("suffix", [".gif", ".mp4"])
def test_a_failing_encoder_leaves_no_partial_file_and_raises_one_error_naming_the_video(tmp_path, monkeypatch,
                                                                                         suffix) -> None:
    import imageio.v2
    import imageio.v3

    from covmj.render.writer import VideoWriter

    def broken(*args, **kwargs):
        raise RuntimeError("encoder failed\nsecond line")

    monkeypatch.setattr(imageio.v3, "imwrite", broken)
    monkeypatch.setattr(imageio.v2, "get_writer", broken)
    out = tmp_path / f"video{suffix}"
    out.write_bytes(b"older video")
    writer = VideoWriter(out, 10.0)
    with pytest.raises(OSError) as err:
        for k in range(3):
            writer.append(np.full((16, 16, 3), 40 * k, dtype=np.uint8))
        writer.close()
    assert err.value.filename == str(out) and err.value.strerror == "cannot write the video (encoder failed)"
    assert out.read_bytes() == b"older video"
    assert sorted(p.name for p in tmp_path.iterdir()) == [out.name]  # no partial file


# ------------------------------------------------------------------------------ with rendering
@pytest.fixture(scope="module")
def egl() -> None:
    env = dict(os.environ, MUJOCO_GL="egl")
    probe = subprocess.run([sys.executable, "-c", "import mujoco; c = mujoco.GLContext(16, 16); c.make_current()"],
                           capture_output=True, text=True, timeout=120, env=env)
    if probe.returncode != 0:
        pytest.skip("no EGL on this machine: " + (probe.stderr.strip().splitlines() or ["?"])[-1])


def test_a_link_planted_at_a_temporary_name_is_not_followed(egl, runs, tmp_path) -> None:
    target = tmp_path / "precious.txt"
    target.write_text("precious")
    for name in (".clip.partial.mp4", ".covmj-tmp-clip.partial.mp4"):  # the old name, and ours without its random part
        (tmp_path / name).symlink_to(target)
    p = _covmj("render", str(runs["s0"]), "--out", str(tmp_path / "clip.mp4"), *SMALL)
    assert p.returncode == 0, p.stderr
    assert target.read_text() == "precious"
    assert (tmp_path / "clip.mp4").is_file() and not (tmp_path / "clip.mp4").is_symlink()
    assert not [q for q in tmp_path.iterdir() if q.name.startswith(".covmj-tmp-") and not q.is_symlink()]


def test_render_shows_progress_on_a_terminal_only_and_quiet_hides_it(egl, runs, tmp_path) -> None:
    p = _covmj("render", str(runs["s0"]), "--out", str(tmp_path / "a.mp4"), *SMALL)
    assert p.returncode == 0 and "\r" not in p.stderr and p.stderr == "", p.stderr  # stderr is a pipe: no bar
    for quiet in ((), ("--quiet",)):
        main, other = pty.openpty()
        fcntl.ioctl(other, termios.TIOCSWINSZ, struct.pack("HHHH", 24, 80, 0, 0))  # a bar needs columns
        try:
            p = _covmj("render", str(runs["s0"]), "--out", str(tmp_path / "b.mp4"), *SMALL, *quiet, stderr=other,
                       stdout=subprocess.DEVNULL)
            os.close(other)
            other = -1
            seen = b""
            while True:
                try:
                    chunk = os.read(main, 4096)
                except OSError:
                    break
                if not chunk:
                    break
                seen += chunk
        finally:
            os.close(main)
            if other >= 0:
                os.close(other)
        assert p.returncode == 0
        assert (b"tick" in seen and b"\r" in seen) != bool(quiet), seen[-200:]
