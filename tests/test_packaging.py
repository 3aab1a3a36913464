"""The wheel ships assets/ and scenarios/, and an installed covmj finds and uses them."""

from __future__ import annotations

import os
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
pytest.importorskip("hatchling")


@pytest.fixture(scope="module")
def wheel(tmp_path_factory) -> Path:
    if not (ROOT / "pyproject.toml").is_file():
        pytest.skip("needs the source tree")
    out = tmp_path_factory.mktemp("wheel")
    subprocess.run([sys.executable, "-m", "pip", "wheel", "--no-deps", "--no-build-isolation", "-q", "-w", str(out),
                    str(ROOT)], check=True, capture_output=True)
    (path,) = out.glob("covmj-*.whl")
    return path


def test_wheel_contains_every_model_and_scenario(wheel: Path) -> None:
    names = set(zipfile.ZipFile(wheel).namelist())
    for model_dir in (ROOT / "assets").iterdir():
        for f in model_dir.iterdir():
            assert f"covmj/_data/assets/{model_dir.name}/{f.name}" in names
    for f in (ROOT / "scenarios").glob("*.toml"):
        assert f"covmj/_data/scenarios/{f.name}" in names
    assert "covmj/py.typed" in names  # PEP 561: type checkers read covmj's annotations


def test_installed_wheel_finds_its_data_outside_the_checkout(wheel: Path, tmp_path: Path) -> None:
    target = tmp_path / "site"
    subprocess.run([sys.executable, "-m", "pip", "install", "--no-deps", "-q", "--target", str(target), str(wheel)],
                   check=True, capture_output=True)
    script = (
        "import covmj, covmj.paths as p; from covmj.sim import Simulation\n"
        "assert p.assets_dir().is_relative_to(p.Path(covmj.__file__).parent), p.assets_dir()\n"
        "s = covmj.load_scenario('sweeping')\n"
        "sim = Simulation(s, seed=0, duration=0.1); sim.run()\n"
        "print(p.assets_dir(), sim.world.n)\n"
    )
    env = {**os.environ, "PYTHONPATH": str(target)}
    done = subprocess.run([sys.executable, "-c", script], cwd=tmp_path, env=env, capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    assert str(target) in done.stdout and done.stdout.split()[-1] == "6"
