"""The generated explanations say what their runs show: the physics question of Fig. 3f, flips across variants."""

from __future__ import annotations

import csv
from pathlib import Path

from covmj.experiments import archive, explain


def _archive(tmp_path: Path, rows: list[dict]) -> list:
    columns = list(dict.fromkeys(k for r in rows for k in r))
    with open(tmp_path / "runs.csv", "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=columns, restval="")
        writer.writeheader()
        writer.writerows(rows)
    return archive.load(tmp_path)[0]


def _row(i: int, **cells) -> dict:
    base = {"id": f"r{i}", "status": "done", "case": "", "preset": "paper", "avoidance": "true", "duration": "",
            "physics": "mujoco", "collisions.total": 0}
    return {**base, **cells}


def test_recharging_physics_names_the_physics_when_only_the_kinematic_plant_orders_as_the_paper(tmp_path: Path) -> None:
    rows, i = [], 0
    for physics, off_shift in (("kinematic", -0.05), ("mujoco", +0.05)):
        for seed in range(12):
            for avoidance, shift in (("true", 0.0), ("false", off_shift)):
                level = 1.20 + 0.01 * (seed % 3) + shift + 0.001 * seed
                rows.append(_row(i, scenario="recharging", seed=seed, avoidance=avoidance, physics=physics,
                                 **{"coverage_curve.mean_second_half": level, "coverage_curve.at.10s": level,
                                    "coverage_ratio_final": level}))
                i += 1
    text = explain.recharging_physics(_archive(tmp_path, rows), kinematic_available=True)
    assert "paper method, kinematic: without avoidance the level is lower" in text
    assert "paper method, MuJoCo: without avoidance the level is higher" in text
    assert "the difference is the physics" in text


def test_an_ordering_that_turns_over_between_variants_is_named(tmp_path: Path) -> None:
    rows, i = [], 0
    for seed in range(12):
        for case, square, value in (("i", "", 1.08), ("vi", "", 1.07), ("i", "x", 1.08), ("vi", "x", 1.10)):
            row = _row(i, scenario="perturbation", case=case, seed=seed,
                       coverage_ratio_final=value + 0.0005 * seed + (0.0001 if case == "vi" else 0.0))
            row["obstacles.speed"] = 0.06 if square else ""
            rows.append(row)
            i += 1
    text = explain.orderings_by_variant(_archive(tmp_path, rows))
    assert "An ordering flips" in text and "(vi) under the paper method, MuJoCo" in text
    assert "lower with as in the scenario file" in text and "higher with obstacles 0.06 m/s" in text
