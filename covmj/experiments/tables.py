"""Markdown tables of a sweep: the paper's numbers beside ours, figures per setting with 95 % t-intervals,
collisions by kind (and by taxonomy class when summaries have it), and who ends lower."""

from __future__ import annotations

import math
import sys
from pathlib import Path
from typing import Any, Sequence

from scipy import stats as sps

from covmj.experiments.runs import Group
from covmj.experiments.stats import t_interval

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - Python 3.10 only
    import tomli as tomllib

PAPER = Path(__file__).with_name("paper.toml")

FIGURES = (  # (column of runs.csv, heading); a trailing "." averages the columns under the prefix
    ("collisions.total", "collisions"),
    ("min_clearance_m", "min clearance (m)"),
    ("boundary_violations", "boundary violations"),
    ("coverage_cost_final", "final H"),
    ("coverage_ratio_final", "final H / bound"),
    ("coverage_converged_at_s", "converged at (s)"),
    ("metrics.recharges.", "recharges per robot"),
    ("metrics.swept_fraction.", "swept fraction"),
    ("metrics.settling.cost_ratio_at_stop", "H / bound at stop"),
    ("metrics.centroid_offset.max_m", "max |c − p| at the end (m)"),  # §3.3: at most (r′ᵢ + r′ⱼ)/2
    ("metrics.centroid_offset.bound_m", "§3.3 bound (r′ᵢ + r′ⱼ)/2 (m)"),
)


def paper_data() -> dict[str, list[dict[str, Any]]]:
    """The paper's reported numbers and orderings (``paper.toml``)."""
    return tomllib.loads(PAPER.read_text())


def markdown_table(header: Sequence[str], rows: Sequence[Sequence[Any]]) -> str:
    """Return a GitHub-flavoured Markdown table."""
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(str(c) for c in r) + " |" for r in rows]
    return "\n".join(lines) + "\n"


def paper_beside_ours(groups: Sequence[Group]) -> str:
    """Each number the paper reports, beside ours for every preset the sweep has (mean [95 % CI], n)."""
    presets = list(dict.fromkeys(g.setting["preset"] for g in groups))
    rows = []
    for claim in paper_data()["value"]:
        match = [g for g in groups if g.setting["scenario"] == claim["scenario"]
                 and ("avoidance" not in claim or g.setting["avoidance"] == claim["avoidance"])]
        if not match:
            continue
        ours = []
        for p in presets:
            xs = [x for g in match if g.setting["preset"] == p for x in g.values(claim["metric"])]
            iv = t_interval(xs)
            ours.append(f"{iv.format()} (n={iv.n})" if iv.n else "–")
        setting = claim["scenario"] + ("" if "avoidance" not in claim else
                                       (", avoidance on" if claim["avoidance"] else ", avoidance off"))
        rows.append([claim["section"], setting, f"`{claim['metric']}`",
                     f"{claim['value']:g}" + (f" (n={claim['runs']})" if "runs" in claim else ""), *ours])
    if not rows:
        return ""
    return markdown_table(["§", "setting", "figure", "paper", *[f"ours, {p} preset" for p in presets]], rows)


def per_setting(groups: Sequence[Group]) -> str:
    """Each figure of each setting: mean and 95 % t-interval over its seeds."""
    cols = [(c, h) for c, h in FIGURES if any(g.values(c) for g in groups)]
    rows = [[g.label, len(g.runs), *[t_interval(g.values(c)).format() for c, _ in cols]] for g in groups]
    return markdown_table(["setting", "runs", *[h for _, h in cols]], rows)


def collisions_by(groups: Sequence[Group], field: str) -> str:
    """Mean collisions per run [95 % CI] by ``field`` (``by_kind`` or ``by_class``) of the summary."""
    prefix = f"collisions.{field}."
    kinds = sorted({k[len(prefix):] for g in groups for r in g.runs for k in r.row if k.startswith(prefix)})
    if not kinds:
        return ""
    rows = [[g.label, *[t_interval([r.row.get(prefix + k, 0) for r in g.runs]).format() for k in kinds]]
            for g in groups]
    return markdown_table(["setting", *kinds], rows)


def _compare(a: Group, b: Group, paper: str) -> list[Any]:
    xa, xb = a.values("coverage_cost_final"), b.values("coverage_cost_final")
    ia, ib = t_interval(xa), t_interval(xb)
    lower = a.label if ia.mean < ib.mean else b.label
    p = sps.ttest_ind(xa, xb, equal_var=False).pvalue if min(len(xa), len(xb)) >= 2 else math.nan
    return [a.label, ia.format(), b.label, ib.format(), lower, "–" if math.isnan(p) else f"{p:.2g}", paper]


def who_ends_lower(groups: Sequence[Group]) -> str:
    """Final H: with vs without avoidance, and every other case vs case (i) where the sweep has both."""
    orderings = paper_data()["ordering"]

    def expected(scenario: str, lower: str) -> str:
        for o in orderings:
            if o["scenario"] == scenario and lower in o["lower"]:
                return f"{o['lower']} lower (§{o['section']})"
        return "–"

    rows = []
    for g in groups:
        if g.setting["avoidance"]:
            twin = [h for h in groups if h.setting == {**g.setting, "avoidance": False}]
            if twin:
                rows.append(_compare(g, twin[0], expected(g.setting["scenario"], "avoidance off")))
        if g.setting["case"] not in (None, "i"):
            base = [h for h in groups if h.setting == {**g.setting, "case": "i"}]
            if base:
                rows.append(_compare(g, base[0], expected(g.setting["scenario"], f"{g.setting['case']}")))
    if not rows:
        return ""
    return markdown_table(["A", "final H of A", "B", "final H of B", "ends lower", "Welch p", "paper"], rows)
