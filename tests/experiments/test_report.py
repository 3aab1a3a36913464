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
    """Perturbation (i), (iii), (vi) and recharging with and without avoidance, sweeping, push-through."""
    tasks = (expand("perturbation", cases=["i", "iii", "vi"], avoidance="both", runs=2, duration=1.5)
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
    import csv

    with open(mixed_sweep / "runs.csv", newline="") as f:
        collided = {r["scenario"] for r in csv.DictReader(f) if float(r["collisions.total"] or 0) > 0}
    assert stems == ({f"fig3e_collisions_{s}" for s in scenarios} | {f"fig3f_cost_{s}" for s in scenarios}
                     | {f"trajectories_{s}" for s in scenarios}
                     | {f"fig3e_onsets_over_time_{s}" for s in collided}  # only where something collided
                     | {"fig5_cost_perturbation", "fig5_left_perturbation_mujoco", "swept_fraction_sweeping",
                        "crossing_times_push_through"})
    md = (tmp_path / "report.md").read_text()
    for heading in ("## The paper's numbers beside ours", "## Collisions per setting", "## Coverage per setting",
                    "## Orderings"):
        assert heading in md
    paper_rows = [line for line in md.splitlines() if line.startswith("| 4.")]
    assert any("recharging, avoidance off" in r and "| 8 (n=10) |" in r for r in paper_rows)
    assert any("sweeping" in r and "swept_fraction" in r for r in paper_rows)
    assert "ours, paper method, MuJoCo | ours, covmj method, MuJoCo" in md
    lower = md.split("## Orderings")[1]
    assert "(iii)" in lower and "avoidance off lower (§4.1, Fig. 3f)" in lower
    classes = md.split("## Collisions by taxonomy class")[1].split("\n## ")[0]
    header = next(line for line in classes.splitlines() if line.startswith("| setting"))
    assert [c.strip() for c in header.strip("|").split("|")[1:]] == sorted(CLASSES)  # every class, zeros too
    for word in ("Clopper–Pearson", "Wilcoxon", "exact Poisson"):
        assert word in md


def _tables(md: str) -> list[list[str]]:
    """The Markdown tables of a report, each as its lines."""
    out, current = [], []
    for line in md.splitlines() + [""]:
        if line.startswith("|"):
            current.append(line)
        elif current:
            out.append(current)
            current = []
    return out


def test_every_table_renders_and_no_interval_leaves_what_its_quantity_can_be(mixed_sweep: Path, tmp_path: Path) -> None:
    import re

    assert main(["report", str(mixed_sweep), "-o", str(tmp_path)]) == 0
    md = (tmp_path / "report.md").read_text()
    tables = _tables(md)
    assert len(tables) >= 6
    for table in tables:  # as many cells in every row as in the header: no "|" inside a cell splits one
        widths = {len(re.split(r"(?<!\\)\|", line)) for line in table}
        assert len(widths) == 1, table[0]
    assert "|c − p|" not in md  # the header that split the table (now ‖c − p‖)
    assert not re.search(r"\[-\d", md)  # no bracketed interval below zero (differences are written apart)
    coverage = _tables(md.split("## Coverage per setting")[1].split("\n## ")[0])[0]
    column = [c.strip() for c in coverage[0].split("|")].index("final H / bound")
    for line in coverage[2:]:
        for low in re.findall(r"\[(\d+\.\d+),", line.split("|")[column]):  # never below the hexagon bound
            assert float(low) >= 1.0, line


def test_an_archive_regenerates_every_table_of_its_sweep(mixed_sweep: Path, tmp_path: Path) -> None:
    from covmj.experiments import archive

    table, curves = archive.write(mixed_sweep, tmp_path / "data")
    assert table.name == "runs.csv" and curves.stat().st_size > 0
    assert "physics" in table.read_text().splitlines()[0].split(",")
    assert main(["report", str(mixed_sweep), "-o", str(tmp_path / "from_sweep")]) == 0
    assert main(["report", str(tmp_path / "data"), "-o", str(tmp_path / "from_archive")]) == 0

    def body(path: Path) -> str:
        md = (path / "report.md").read_text()
        return md.split("\n", 1)[1].split("## Figures")[0]  # the title names the folder; paths are not drawn

    assert body(tmp_path / "from_sweep") == body(tmp_path / "from_archive")
    stems = {p.stem for p in (tmp_path / "from_archive" / "figures").glob("*.png")}
    assert "fig3f_cost_recharging" in stems and not any(s.startswith("trajectories") for s in stems)


def test_runs_group_by_physics_and_the_ledger_says_which_physics_reproduces(tmp_path: Path) -> None:
    """A synthetic archive: recharging without avoidance at 8 collisions per run under the kinematic plant and
    at 3 under MuJoCo (the same seeds), with avoidance at 0."""
    import csv

    from covmj.experiments import archive, ledger
    from covmj.experiments.labels import label_groups

    rows = []
    for physics, off in (("kinematic", [8, 7, 9, 8, 6, 10, 8, 9, 7, 8]), ("mujoco", [3, 2, 4, 3, 3, 2, 4, 3, 3, 3])):
        for seed, k in enumerate(off):
            for avoidance, total in ((False, k), (True, 0)):
                rows.append({"id": f"r_{physics}_{avoidance}_{seed}", "status": "done", "scenario": "recharging",
                             "case": "", "preset": "paper", "avoidance": "true" if avoidance else "false",
                             "seed": seed, "duration": "", "physics": physics, "collisions.total": total,
                             "coverage_ratio_final": 1.04 + 0.001 * seed})
    (tmp_path / "runs.csv").parent.mkdir(exist_ok=True)
    with open(tmp_path / "runs.csv", "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)
    groups, failed = archive.load(tmp_path)
    assert not failed and {g.setting["physics"] for g in groups} == {"kinematic", "mujoco"}
    label_groups(groups)
    assert any("kinematic" in g.label for g in groups) and any("MuJoCo" in g.label for g in groups)
    text = ledger.ledger(groups, kinematic_available=True)
    row = next(line for line in text.splitlines() if "8 collisions" in line)
    assert "reproduced (paper, kinematic)" in row and "not reproduced (paper, MuJoCo)" in row
    prevents = next(line for line in text.splitlines() if "prevents most" in line)
    assert prevents.rstrip(" |").endswith("reproduced")  # 100 % fewer with avoidance, p < 0.05 under both
    assert "no runs" in prevents  # covmj's method: not in this archive
    pending = ledger.ledger(groups[2:], kinematic_available=False)  # MuJoCo only, no plant yet
    assert "pending plant" in pending


def test_report_refuses_a_folder_that_is_not_a_sweep(tmp_path: Path, capsys) -> None:
    assert main(["report", str(tmp_path), "-o", str(tmp_path / "r")]) == 2
    assert "not a sweep folder" in capsys.readouterr().err
