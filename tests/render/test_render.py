"""Videos: frame counts that follow --speed, overlays that show where they should, re-renders equal to live
renders, results untouched by --video, and the one-line MUJOCO_GL error.

Rendering runs in subprocesses with ``MUJOCO_GL=egl`` (covmj never sets it, and one process keeps the first
backend it loads); without EGL the rendering tests are skipped, the option checks still run.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

from covmj.render import layers, options, palette

ROOT = Path(__file__).resolve().parents[2]
W, H = 192, 108


def _env(**extra: str) -> dict[str, str]:
    env = dict(os.environ, PYTHONPATH=str(ROOT), **extra)
    return env


def _covmj(*args: str, gl: str = "egl") -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "covmj", *args], capture_output=True, text=True, timeout=600,
                          env=_env(MUJOCO_GL=gl), cwd=ROOT)


@pytest.fixture(scope="module")
def egl() -> None:
    probe = subprocess.run([sys.executable, "-c", "import mujoco; c = mujoco.GLContext(16, 16); c.make_current()"],
                           capture_output=True, text=True, timeout=120, env=_env(MUJOCO_GL="egl"))
    if probe.returncode != 0:
        pytest.skip("no EGL on this machine: " + (probe.stderr.strip().splitlines() or ["?"])[-1])


# Both probes start with this: film(name, seed, seconds, folder) runs a scenario with a live video, writes
# its run folder and returns the live frames.
_FILM = textwrap.dedent(f"""
    import sys
    from pathlib import Path
    import numpy as np
    from covmj.scenario import load_scenario
    from covmj.sim import Simulation
    from covmj.render import VideoOptions, VideoRecorder, open_run

    out = Path(sys.argv[1])
    options = VideoOptions(width={W}, height={H}, speed=4.0)

    def film(name, seed, seconds, folder):
        scenario = load_scenario(name)
        sim = Simulation(scenario, seed=seed, duration=seconds)
        live = VideoRecorder(scenario, sim.seed, None, options, events=sim.events)
        frames = []

        def listen(record):
            before = live.frames
            live(record)
            if live.frames > before:
                frames.append(live.last_frame.copy())

        sim.listeners.append(listen)
        sim.run().write(folder)
        live.close()
        return frames, live
""")

# What the frame tests need, computed in one EGL process: the live frames of a 4 s run, the re-rendered
# ones from its run.npz, the same frames without overlays, and where a Voronoi edge must appear.
_PROBE = _FILM + textwrap.dedent(f"""
    frames, live = film("recharging", 5, 4.0, out / "run")

    def render(overlays):
        video, rows = open_run(out / "run", None, VideoOptions(width={W}, height={H}, speed=4.0, overlays=overlays))
        got = [f.copy() for f in (video.add(r) for r in rows) if f is not None]
        return video, got

    again = render("all")[1]
    plain = render("none")[1]
    cells_video, cells = render("cells")
    # The midpoint of an edge between two cells, far from every robot, in pixels of the last frame.
    polygons, _ = cells_video.playback.cells()
    poses = cells_video.playback.row.poses[:, :2]
    best, best_gap = None, -1.0
    for poly in polygons:
        ring = np.asarray(poly.exterior.coords)
        for a, b in zip(ring[:-1], ring[1:]):
            m = (a + b) / 2
            if min(m[0], m[1], 1.2 - m[0], 1.2 - m[1]) < 0.05:
                continue  # on the border: not an edge between two cells
            gap = np.min(np.hypot(*(poses - m).T))
            if gap > best_gap:
                best, best_gap = m, gap
    pixel, _ = cells_video.renderer.layer.camera.project(best[None])
    cells_video.close()
    np.savez(out / "frames.npz", live=np.stack(frames), again=np.stack(again), plain=np.stack(plain),
             cells=cells[-1], edge=pixel[0], every=live.every, fps=live.fps)
""")


@pytest.fixture(scope="module")
def frames(egl, tmp_path_factory) -> dict[str, np.ndarray]:
    out = tmp_path_factory.mktemp("video")
    p = subprocess.run([sys.executable, "-c", _PROBE, str(out)], capture_output=True, text=True, timeout=900,
                       env=_env(MUJOCO_GL="egl"), cwd=ROOT)
    assert p.returncode == 0, p.stderr[-2000:]
    with np.load(out / "frames.npz") as z:
        return {k: z[k] for k in z.files}


def test_a_4s_video_has_one_frame_per_speed_interval_and_frames_change(frames) -> None:
    # 4 s at ctrl_dt 0.05 = 80 ticks; --speed 4 -> a frame every 4 ticks at 20 fps.
    assert int(frames["every"]) == 4 and float(frames["fps"]) == pytest.approx(20.0)
    live = frames["live"]
    assert live.shape == (20, H, W, 3)
    assert np.abs(live[-1].astype(int) - live[0].astype(int)).mean() > 1.0


def test_rerender_from_run_npz_equals_the_live_frames_pixel_for_pixel(frames) -> None:
    assert frames["again"].shape == frames["live"].shape
    assert np.array_equal(frames["again"], frames["live"])


def test_overlays_change_the_frame_and_none_draws_none(frames) -> None:
    diff = np.abs(frames["live"].astype(int) - frames["plain"].astype(int)).mean(axis=(1, 2, 3))
    assert diff.min() > 2.0  # caption, legend, cells, arrows... on every frame


def test_a_voronoi_edge_is_drawn_where_the_cells_put_it(frames) -> None:
    x, y = (int(v) for v in np.floor(frames["edge"]))
    edge, plain = frames["cells"][y, x], frames["plain"][-1][y, x]
    assert tuple(edge) == palette.CELL_EDGE
    assert tuple(plain) != palette.CELL_EDGE


# Live frames against re-rendered ones where the behaviours draw paths (push_through: the crossing starts at
# 8.75 s) and fixed cells and footprints (sweeping: the sweep starts at 6.45 s).
_DRAWN_PROBE = _FILM + textwrap.dedent("""
    for name, seconds in (("push_through", 11.0), ("sweeping", 8.0)):
        frames, _ = film(name, 0, seconds, out / name)
        video, rows = open_run(out / name, None, options)
        again = [f.copy() for f in (video.add(r) for r in rows) if f is not None]
        rings, centroids, owners = video.playback.cell_rings()
        paths, fixed = len(video.playback.planned_paths()), len(rings) if len(centroids) == 0 else 0
        video.close()
        np.savez(out / (name + ".npz"), live=np.stack(frames), again=np.stack(again), paths=paths, fixed=fixed)
""")


def test_paths_fixed_cells_and_footprints_rerender_pixel_for_pixel(egl, tmp_path) -> None:
    p = subprocess.run([sys.executable, "-c", _DRAWN_PROBE, str(tmp_path)], capture_output=True, text=True,
                       timeout=900, env=_env(MUJOCO_GL="egl"), cwd=ROOT)
    assert p.returncode == 0, p.stderr[-2000:]
    for name, frames, paths, fixed in (("push_through", 55, 2, 0), ("sweeping", 40, 0, 3)):
        with np.load(tmp_path / f"{name}.npz") as z:
            assert z["live"].shape == (frames, H, W, 3)
            assert (int(z["paths"]), int(z["fixed"])) == (paths, fixed)  # both Pioneers' paths; the 3 pairs' cells
            assert np.array_equal(z["again"], z["live"]), name


def test_results_are_the_same_with_and_without_video_and_covmj_render_matches(egl, tmp_path: Path) -> None:
    import imageio.v3 as iio

    a, b = tmp_path / "with", tmp_path / "without"
    common = ("run", "recharging", "--duration", "4", "--seed", "5", "--quiet")
    small = ("--width", "160", "--height", "90", "--speed", "2")
    pa, pb = _covmj(*common, "--out", str(a), "--video", *small), _covmj(*common, "--out", str(b))
    assert pa.returncode == 0 and pb.returncode == 0, pa.stderr + pb.stderr
    sa, sb = (json.loads((d / "summary.json").read_text()) for d in (a, b))
    for s in (sa, sb):
        s.pop("wall_time_s"), s.pop("real_time_factor")
    assert sa == sb
    with np.load(a / "run.npz") as za, np.load(b / "run.npz") as zb:
        assert sorted(za.files) == sorted(zb.files)
        for k in za.files:
            assert np.array_equal(za[k], zb[k]), k
    live = iio.imread(a / "video.mp4")
    assert len(live) == 40  # --speed 2: a frame every 2 ticks
    pr = _covmj("render", str(b), "--out", str(tmp_path / "re.mp4"), *small)
    assert pr.returncode == 0, pr.stderr
    again = iio.imread(tmp_path / "re.mp4")
    assert again.shape == live.shape
    # The same frames through the same encoder: equal up to the codec's own nondeterminism (none seen).
    assert np.abs(again.astype(int) - live.astype(int)).mean() <= 0.5


def test_a_kinematic_run_re_renders_as_it_was_drawn_live_and_its_caption_says_so(egl, tmp_path: Path) -> None:
    import imageio.v3 as iio

    from covmj.render.caption import caption

    out = tmp_path / "k"
    small = ("--width", "160", "--height", "90", "--speed", "4")
    p = _covmj("run", "perturbation", "--case", "vi", "--physics", "kinematic", "--duration", "3", "--seed", "2",
               "--quiet", "--video", "--out", str(out), *small)
    assert p.returncode == 0, p.stderr
    pr = _covmj("render", str(out), "--out", str(tmp_path / "re.mp4"), *small)
    assert pr.returncode == 0, pr.stderr
    live, again = iio.imread(out / "video.mp4"), iio.imread(tmp_path / "re.mp4")
    assert again.shape == live.shape and np.abs(again.astype(int) - live.astype(int)).mean() <= 0.5
    from types import SimpleNamespace

    from covmj.render.recorded import read_run
    from covmj.render.video import recorded_scenario

    scenario, _ = recorded_scenario(read_run(out).series)
    assert scenario.physics.plant == "kinematic"
    shown = caption(SimpleNamespace(scenario=scenario), SimpleNamespace(row=SimpleNamespace(t=1.0), ratio=lambda: 1.2,
                                                                        counts={}))
    assert shown.startswith("perturbation case vi (kinematic)")


def test_without_mujoco_gl_and_without_a_display_a_video_renders_through_egl(egl, tmp_path: Path) -> None:
    env = {k: v for k, v in _env().items() if k not in ("MUJOCO_GL", "DISPLAY", "WAYLAND_DISPLAY",
                                                         "PYOPENGL_PLATFORM")}
    p = subprocess.run([sys.executable, "-m", "covmj", "run", "recharging", "--duration", "1", "--quiet", "--video",
                        "--out", str(tmp_path)], capture_output=True, text=True, timeout=600, env=env, cwd=ROOT)
    assert p.returncode == 0, p.stderr[-1000:]
    import imageio.v3 as iio

    frames = iio.imread(tmp_path / "video.mp4")
    assert frames.ndim == 4 and frames.shape[0] > 1 and frames.std() > 1.0  # drawn frames, not blank


@pytest.mark.parametrize("backend", ["glfw", "no-such-gl"])
def test_no_opengl_backend_is_one_line_naming_mujoco_gl(tmp_path: Path, backend: str) -> None:
    # glfw without a display cannot start; an unknown name makes ``import mujoco`` itself refuse.
    env = {k: v for k, v in _env(MUJOCO_GL=backend).items() if k not in ("DISPLAY", "WAYLAND_DISPLAY")}
    p = subprocess.run([sys.executable, "-m", "covmj", "run", "recharging", "--duration", "1", "--quiet", "--video",
                        "--out", str(tmp_path)], capture_output=True, text=True, timeout=600, env=env, cwd=ROOT)
    assert p.returncode == 2
    lines = p.stderr.strip().splitlines()
    assert len(lines) == 1, p.stderr
    assert f"MUJOCO_GL={backend}" in lines[0] or f"MUJOCO_GL: {backend}" in lines[0]
    assert all(name in lines[0] for name in ("egl", "osmesa", "glfw"))
    assert not (tmp_path / "summary.json").exists()  # refused before simulating


# ------------------------------------------------------------------------------------------ no GL needed
def test_speed_sets_the_frame_interval_and_rate() -> None:
    from covmj.render import MAX_FPS, VideoOptions

    for speed, every, fps in ((1.0, 1, 20.0), (4.0, 4, 20.0), (8.0, 7, 8 / 0.35), (0.5, 1, 10.0)):
        o = VideoOptions(speed=speed)
        assert (o.every(0.05), o.fps(0.05)) == (every, pytest.approx(fps))
        assert o.fps(0.05) <= MAX_FPS


@pytest.mark.parametrize("kwargs, message", [
    (dict(width=641), r"^width: expected an even number of pixels in \[16, 4096\], got 641$"),
    (dict(height=8), r"^height: expected an even number"),
    (dict(speed=0.0), r"^speed: expected a playback speed-up > 0, got 0.0$"),
    (dict(camera="side"), r"^camera: expected one of top, perspective, got 'side'$"),
    (dict(overlays="cells,arrows"), r"^overlays: unknown 'arrows'; expected 'all', 'none' or a comma list of cells,"),
])
def test_video_options_refuse_bad_values_in_one_line(kwargs, message) -> None:
    from covmj.render import VideoOptions

    with pytest.raises(ValueError, match=message):
        VideoOptions(**kwargs)


def test_the_render_package_names_no_behaviour_kind_and_imports_no_behaviour() -> None:
    # What a video shows of a behaviour comes from its class's view and its recorded drawings (issue 19).
    import ast

    from covmj.control.behaviours import REGISTRY

    named = {cls.kind for cls in REGISTRY.values()} | {cls.section for cls in REGISTRY.values() if cls.section}
    own = {cls.__module__ for cls in REGISTRY.values()}
    found = []
    for path in sorted((ROOT / "covmj" / "render").glob("*.py")):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Constant) and node.value in named:
                found.append(f"{path.name}:{node.lineno} {node.value!r}")
            if isinstance(node, ast.ImportFrom) and (node.module in own or any(
                    f"{node.module}.{a.name}" in own for a in node.names)):
                found.append(f"{path.name}:{node.lineno} imports {node.module}")
    assert not found


def test_overlay_names_parse() -> None:
    assert options.parse_overlays("all") == frozenset(options.OVERLAYS) == options.parse_overlays(None)
    assert options.parse_overlays("none") == frozenset()
    assert options.parse_overlays(" cells, trails ") == {"cells", "trails"}


def test_camera_projects_like_a_pinhole_looking_down() -> None:
    # A camera 2 m above (1, 1) looking straight down (MuJoCo's identity frame looks along -z, +y up).
    cam = layers.Camera([1.0, 1.0, 2.0], np.eye(3), fovy=90.0, width=200, height=100)
    px, depth = cam.project(np.array([[1.0, 1.0], [2.0, 1.0], [1.0, 2.0]]))
    # focal = 50 px (half the height at 45°); 1 m aside at 2 m depth is 25 px; +y is up the image.
    np.testing.assert_allclose(px, [[100, 50], [125, 50], [100, 25]])
    np.testing.assert_allclose(depth, [2, 2, 2])


def _rows(n: int, poses: np.ndarray, dt: float = 0.05):
    from covmj.render.playback import Row

    for k in range(1, n + 1):
        yield Row(tick=k, t=round(k * dt, 6), poses=poses, v_pref=np.zeros((len(poses), 2)),
                  v_safe=np.zeros((len(poses), 2)), cost=2.0, bound=1.0, states=("covering",) * len(poses))


def test_a_collision_is_marked_between_the_pair_for_a_second_and_counted_by_kind() -> None:
    from covmj.render.cast import Cast
    from covmj.render.playback import Collision, Playback
    from covmj.render.caption import caption
    from covmj.scenario import load_scenario

    scenario = load_scenario("recharging")
    radii = np.array([0.1, 0.3, 0.1, 0.1])
    cast = Cast(scenario, [f"c{k}" for k in range(4)], ["coverers"] * 4, ["robot"] * 4, radii)
    pb = Playback(cast, None, frozenset(options.OVERLAYS), ctrl_dt=0.05)
    pb.add_collisions([Collision(t=0.1, agents=(0, 1), kind="robot-robot"),
                       Collision(t=0.3, agents=(2, -2), kind="agent-wall")])
    poses = np.array([[0.2, 0.6, 0.0], [0.6, 0.6, 0.0], [0.05, 0.9, 0.0], [0.9, 0.9, 0.0]])
    rows = list(_rows(30, poses))
    for row in rows[:2]:
        pb.update(row)
    assert [m.kind for m in pb.markers] == ["robot-robot"]
    # Split in the ratio of the radii: 0.1 / (0.1 + 0.3) of the way from agent 0 to agent 1.
    np.testing.assert_allclose(pb.markers[0].position, [0.3, 0.6])
    for row in rows[2:6]:
        pb.update(row)
    wall = [m for m in pb.markers if m.kind == "agent-wall"][0]
    np.testing.assert_allclose(wall.position, [0.0, 0.9])  # the nearest border point
    assert "collisions 2 (agent-wall 1, robot-robot 1)" in caption(cast, pb)
    assert "H/bound 2.000" in caption(cast, pb)
    for row in rows[6:23]:  # t = 1.15 s: the first marker's second is over, the wall's is not
        pb.update(row)
    assert [m.kind for m in pb.markers] == ["agent-wall"]


def test_recharging_cells_are_those_of_the_covering_robots_only() -> None:
    # The recharging team draws its covering members as its generators; a video tessellates just those.
    from covmj.control.behaviours.recharging import CHARGING, COVERING, TO_CHARGER, RechargingBehaviour
    from covmj.render.cast import Cast
    from covmj.render.playback import Playback, Row
    from covmj.scenario import load_scenario

    scenario = load_scenario("recharging")
    team = RechargingBehaviour("coverers", np.arange(4), np.full(4, 0.3), np.full(4, 0.07), scenario.coverage,
                               scenario.recharging)
    team.mode = [COVERING, TO_CHARGER, CHARGING, COVERING]
    assert team.states() == ["covering", "away", "charging", "covering"]
    np.testing.assert_array_equal(team.drawn()["generators"], [[0], [3]])
    cast = Cast(scenario, [f"c{k}" for k in range(4)], ["coverers"] * 4, ["robot"] * 4, np.full(4, 0.07))
    pb = Playback(cast, None, frozenset({"cells"}), ctrl_dt=0.05)
    poses = np.array([[0.3, 0.3, 0], [0.9, 0.3, 0], [0.3, 0.9, 0], [0.9, 0.9, 0]], dtype=float)
    pb.update(Row(tick=1, t=0.05, poses=poses, v_pref=np.zeros((4, 2)), v_safe=np.zeros((4, 2)), cost=1.0,
                  bound=1.0, states=tuple(team.states()), drawn={"coverers": team.drawn()}))
    cells, centroids = pb.cells()
    assert len(cells) == 2  # two robots are away: the others' cells split the whole space
    assert sum(c.area for c in cells) == pytest.approx(1.44)
    # The diagonal splits the square into two triangles: centroids (0.4, 0.4) and (0.8, 0.8).
    np.testing.assert_allclose(sorted(centroids[:, 0] + centroids[:, 1]), [0.8, 1.6], atol=1e-9)


@pytest.mark.parametrize("suffix", [".mp4", ".gif"])
def test_video_files_are_written_atomically(tmp_path: Path, suffix: str) -> None:
    # No EGL needed: the writer alone. An aborted video (interrupt, failure) leaves an older file as it was and
    # no partial file; a finished one replaces it in one rename.
    from covmj.render.writer import VideoWriter

    out = tmp_path / f"video{suffix}"
    out.write_bytes(b"older video")
    frames = [np.full((16, 16, 3), k * 40, dtype=np.uint8) for k in range(4)]
    aborted = VideoWriter(out, 10.0)
    for f in frames:
        aborted.append(f)
    aborted.abort()
    assert out.read_bytes() == b"older video"
    assert sorted(p.name for p in tmp_path.iterdir()) == [out.name]
    done = VideoWriter(out, 10.0)
    for f in frames:
        done.append(f)
    assert out.read_bytes() == b"older video"  # nothing replaced before close
    done.close()
    assert sorted(p.name for p in tmp_path.iterdir()) == [out.name]
    import imageio.v3 as iio

    assert len(iio.imread(out, index=None)) == len(frames)
