"""The reproduction's explanations, written from the runs they rest on (never typed from older ones).

Each function returns Markdown for one question docs/reproduction.md answers, with the numbers of the groups
it is given: why recharging's Fig. 3f ordering differs between the physics, whether §4.4's orderings depend on
the run length, on when the obstacles come (phase 1 or phase 2) and on the square's size and the obstacles'
speed. A question whose runs are missing says so.
"""

from __future__ import annotations

import math
from typing import Any, Sequence

from covmj.experiments import stats
from covmj.experiments.archive import Group
from covmj.experiments.labels import PHYSICS, describe_value
from covmj.experiments.ledger import COLUMNS, Column
from covmj.experiments.tables import comparison, difference, markdown_table

ALPHA = 0.05


def _column_name(preset: str, physics: str) -> str:
    return f"{preset} method, {PHYSICS.get(physics, physics)}"


def _sign(c: stats.Comparison) -> str:
    """"lower" / "higher" / "no difference" of A against B at ALPHA."""
    if not math.isfinite(c.p) or c.p >= ALPHA:
        return "no difference"
    return "lower" if c.diff.mean < 0 else "higher"


def _cells(c: stats.Comparison | None) -> list[str]:
    if c is None:
        return ["–", "–", "–"]
    return [difference(c.diff), stats.format_p(c.p), f"{c.n}"]


def recharging_physics(groups: Sequence[Group], kinematic_available: bool) -> str:
    """Fig. 3f: without avoidance lower and faster? Per column, paired off - on on the curve's figures."""
    rows, signs = [], {}
    for preset, physics in COLUMNS:
        col = Column(groups, preset, physics)
        on, off = col.pick("recharging"), col.pick("recharging", avoidance=False)
        if on is None or off is None:
            if physics == "kinematic" and not kinematic_available:
                rows.append([_column_name(preset, physics), "pending plant", "", "", "", "", "", ""])
            continue
        cells = []
        for column in ("coverage_curve.at.10s", "coverage_curve.mean_second_half", "coverage_ratio_final"):
            c = comparison(off, on, column) if off.values(column) and on.values(column) else None
            signs[(preset, physics, column)] = None if c is None else _sign(c)
            cells += _cells(c)[:2]
        collided = stats.count_interval(off.count("collisions.total"))
        rows.append([_column_name(preset, physics), *cells, f"{collided.text()}"])
    if not rows:
        return "No recharging runs with and without avoidance."
    table = markdown_table(["column", "at 10 s: off − on", "p", "2nd-half mean: off − on", "p", "final: off − on",
                            "p", "onsets per run without avoidance"], rows)
    said = []
    for preset, physics in COLUMNS:
        s = signs.get((preset, physics, "coverage_curve.mean_second_half"))
        if s is not None:
            said.append(f"{_column_name(preset, physics)}: without avoidance the level is {s}"
                        + ("" if s == "no difference" else " than with it"))
    kin, mj = signs.get(("paper", "kinematic", "coverage_curve.mean_second_half")), \
        signs.get(("paper", "mujoco", "coverage_curve.mean_second_half"))
    if kin is not None and mj is not None:
        verdict = ("The same method gives the paper's ordering only where bodies may overlap: the difference is the "
                   "physics." if kin == "lower" and mj != "lower" else
                   "The two physics agree under the paper's method." if kin == mj else
                   "The physics changes the ordering under the paper's method.")
    else:
        verdict = ("Whether the physics makes the difference needs the kinematic column (pending plant)."
                   if not kinematic_available else "Whether the physics makes the difference needs both columns.")
    return (table + "\nH / bound, paired on seeds (the same seed is the same start with and without avoidance); "
            "Wilcoxon signed-rank p. " + "; ".join(said) + ". " + verdict + "\n")


def run_length(groups: Sequence[Group]) -> str:
    """(vi) against (i) at 40 s and at the end of runs longer than 40 s: does the ordering need more time?"""
    rows = []
    for preset, physics in COLUMNS:
        col = Column(groups, preset, physics)
        longer = sorted({g.setting["duration"] for g in col.groups if g.setting["scenario"] == "perturbation"
                         and isinstance(g.setting.get("duration"), float) and g.setting["duration"] > 40})
        for duration in longer:
            a = col.pick("perturbation", "vi", duration=duration)
            b = col.pick("perturbation", "i", duration=duration)
            if a is None or b is None:
                continue
            at40 = comparison(a, b, "coverage_curve.at.40s")
            end = comparison(a, b, "coverage_ratio_final")
            rows.append([_column_name(preset, physics), f"{duration:g} s", *_cells(at40)[:2], _sign(at40),
                         *_cells(end)[:2], _sign(end), str(end.n)])
    if not rows:
        return "No perturbation runs of (i) and (vi) longer than 40 s.\n"
    return (markdown_table(["column", "runs", "(vi) − (i) at 40 s", "p", "(vi) at 40 s", "(vi) − (i) at the end", "p",
                            "(vi) at the end", "pairs"], rows)
            + "\nFinal H / bound of the same runs read at 40 s and at their end, paired on seeds (Wilcoxon).\n")


def _variant_words(variant: dict[str, Any]) -> str:
    words = [describe_value(k, v) for k, v in variant.items() if k != "duration"]
    if isinstance(variant.get("duration"), float):
        words.append(f"{variant['duration']:g} s runs")
    return ", ".join(words) or "as in the scenario file (40 s, 2 m square, injection from 0 s to 20 s)"


def orderings_by_variant(groups: Sequence[Group]) -> str:
    """§4.4: each case against (i) on the final H / bound, per column and variant; flips named."""
    from covmj.experiments.ledger import _variants

    variants = [{}] + _variants(groups)
    rows = []
    flips = []
    for preset, physics in COLUMNS:
        col = Column(groups, preset, physics)
        for case in ("ii", "iii", "iv", "v", "vi"):
            seen = {}
            for variant in variants:
                a, b = col.pick("perturbation", case, **variant), col.pick("perturbation", "i", **variant)
                if a is None or b is None:
                    continue
                c = comparison(a, b, "coverage_ratio_final")
                seen[_variant_words(variant)] = _sign(c)
                rows.append([_column_name(preset, physics), f"({case})", _variant_words(variant), *_cells(c), _sign(c)])
            decided = {v for v in seen.values() if v != "no difference"}
            if len(decided) > 1:
                flips.append(f"({case}) under the {_column_name(preset, physics)}: "
                             + ", ".join(f"{s} with {v}" for v, s in seen.items()))
    if not rows:
        return "No perturbation runs of (i) beside another case.\n"
    text = markdown_table(["column", "case", "variant", "case − (i), final H / bound", "p", "pairs",
                           "the case ends"], rows)
    text += "\nPaired on seeds (Wilcoxon); \"lower\" and \"higher\" only where p < 0.05. "
    text += ("An ordering flips (significant both ways across variants): " + "; ".join(flips) + ".\n") if flips \
        else "No ordering flips: no case is significantly lower than (i) in one variant and higher in another.\n"
    return text
