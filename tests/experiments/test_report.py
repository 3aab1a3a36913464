"""`covmj report` makes every figure and table a small sweep's data allow, and nothing it has no data for."""

from __future__ import annotations

from pathlib import Path

import pytest

from covmj.cli import main
from covmj.control.taxonomy import CLASSES
from covmj.experiments.backends import PoolBackend
from covmj.experiments.sweep import run_sweep
from covmj.experiments.tasks import expand


@pytest.fixture(scope="module")
def mixed_sweep(tmp_path_factory) -> Path:
    """Perturbation (i) and (iii) and recharging with and without avoidance, sweeping, push-through."""
    tasks = (expand("perturbation", cases=["i", "iii"], avoidance="both", runs=2, duration=1.5)
             + expand("recharging", preset_names=["covmj", "paper"], avoidance="both", runs=2, duration=1.5)
             + expand("sweeping", runs=1, duration=8.0)  # the sweep starts at about 6.5 s
             + expand("push_through", runs=1, duration=30.0))  # seed 0's first robot crosses by 27 s
    out = tmp_path_factory.mktemp("mixed")
    run_sweep(tasks, out, PoolBackend(2), quiet=True)
    return out


def test_report_makes_every_figure_and_table_the_data_allow(mixed_sweep: Path, tmp_path: Path) -> None:
    assert main(["report", str(mixed_sweep), "-o", str(tmp_path)]) == 0
    stems = {p.stem for p in (tmp_path / "figures").glob("*.png")}
    assert stems == {p.stem for p in (tmp_path / "figures").glob("*.svg")}
    scenarios = ("perturbation", "recharging", "sweeping", "push_through")
    assert stems == ({f"fig3e_collisions_{s}" for s in scenarios} | {f"fig3f_cost_{s}" for s in scenarios}
                     | {f"trajectories_{s}" for s in scenarios}
                     | {"fig5_cost_perturbation", "swept_fraction_sweeping", "crossing_times_push_through"})
    md = (tmp_path / "report.md").read_text()
    for heading in ("## The paper's numbers beside ours", "## Figures per setting", "## Who ends lower"):
        assert heading in md
    paper_rows = [line for line in md.splitlines() if line.startswith("| 4.")]
    assert any("recharging, avoidance off" in r and "| 8 (n=10) |" in r for r in paper_rows)
    assert any("sweeping" in r and "swept_fraction" in r for r in paper_rows)
    assert "ours, covmj preset | ours, paper preset" in md
    lower = md.split("## Who ends lower")[1]
    assert "case iii" in lower and "avoidance off lower (§4.1, Fig. 3f)" in lower
    classes = md.split("## Collisions by taxonomy class")[1].split("\n## ")[0]
    header = next(line for line in classes.splitlines() if line.startswith("| setting"))
    assert [c.strip() for c in header.strip("|").split("|")[1:]] == sorted(CLASSES)  # every class, zeros too


def test_report_refuses_a_folder_that_is_not_a_sweep(tmp_path: Path, capsys) -> None:
    assert main(["report", str(tmp_path), "-o", str(tmp_path / "r")]) == 2
    assert "not a sweep folder" in capsys.readouterr().err
