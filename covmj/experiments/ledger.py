"""The claims ledger: every claim of the paper's §3.3 and §4.1-§4.4, tested as the paper states it.

One row per claim: the paper's number or words, ours under (paper's method, kinematic physics), (paper's
method, MuJoCo) and (covmj's method, MuJoCo), the statistic, and a verdict per column, composed into the
row's: "reproduced", "not reproduced" or "not testable", naming the columns where they differ. A column
without runs says "pending plant" (the kinematic plant not there yet) or "no runs". Every number comes from
the runs.csv the report reads, so an archive regenerates the ledger exactly.

The tests (``covmj.experiments.stats``): counts against the paper's with the exact two-rate test (the
paper's 80 collisions in 10 runs is itself a count); orderings paired on seeds (the same seed is the same
start in both settings) with the Wilcoxon signed-rank test; "no collision" claims by the runs with contact
and their Clopper–Pearson interval.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Callable, Sequence

from scipy import stats as sps

from covmj.experiments import stats
from covmj.experiments.archive import Group
from covmj.experiments.labels import describe_value
from covmj.experiments.tables import difference, markdown_table, proportion

COLUMNS = (("paper", "kinematic"), ("paper", "mujoco"), ("covmj", "mujoco"))
HEADINGS = ("ours: paper method, kinematic", "ours: paper method, MuJoCo", "ours: covmj, MuJoCo")
REPRODUCED, NOT_REPRODUCED, NOT_TESTABLE = "reproduced", "not reproduced", "not testable"
ALPHA = 0.05
PHASE2 = "obstacles.after_convergence_of"


@dataclass(frozen=True)
class Cell:
    text: str
    verdict: str  # REPRODUCED, NOT_REPRODUCED, NOT_TESTABLE, or "" (no runs)


class Column:
    """The groups of one (preset, physics) column, and how to pick a setting among them."""

    def __init__(self, groups: Sequence[Group], preset: str, physics: str) -> None:
        self.preset, self.physics = preset, physics
        self.groups = [g for g in groups if g.setting["preset"] == preset and g.setting["physics"] == physics]
        self.fallback: set[float] = set()  # durations picked because the file's was not there

    def ran_for(self) -> str:
        """" (20 s runs)" where the last claim's runs ran another duration than the file's."""
        return " (" + ", ".join(f"{d:g} s" for d in sorted(self.fallback)) + " runs)" if self.fallback else ""

    def pick(self, scenario: str, case: str | None = None, avoidance: bool = True, **variant: Any) -> Group | None:
        """The setting with these values, no other swept key, and the file's duration (or the one duration
        the runs have, when they all ran shorter or longer; the cell then says so)."""
        found = []
        for g in self.groups:
            s = g.setting
            if (s["scenario"], s["case"], s["avoidance"]) != (scenario, case, avoidance):
                continue
            others = {k: v for k, v in s.items() if k not in ("scenario", "case", "preset", "avoidance", "physics")}
            if all(others.get(k) == v for k, v in variant.items()) and \
                    all(v is None for k, v in others.items() if k not in variant and k != "duration"):
                found.append(g)
        if "duration" not in variant:
            default = [g for g in found if g.setting.get("duration") is None]
            found = default or (found if len(found) == 1 else [])
            if found and not default:
                self.fallback.add(found[0].setting["duration"])
        return found[0] if found else None


@dataclass(frozen=True)
class Claim:
    section: str
    claim: str
    paper: str
    statistic: str
    judge: Callable[[Column], Cell | None]  # None: the column has no runs for it


# ------------------------------------------------------------------------------------------------ judges
def poisson_rate_p(k1: float, n1: int, k2: float, n2: int) -> float:
    """Two-sided p of the exact test that two Poisson rates are equal (k1 in n1 runs, k2 in n2): conditional on
    the total, k1 is binomial with probability n1 / (n1 + n2)."""
    total = int(round(k1 + k2))
    if total == 0:
        return 1.0
    return float(sps.binomtest(int(round(k1)), total, n1 / (n1 + n2)).pvalue)


def count_against(scenario: str, avoidance: bool, paper_total: int, paper_runs: int) -> Callable[[Column], Cell | None]:
    def judge(col: Column) -> Cell | None:
        g = col.pick(scenario, avoidance=avoidance)
        if g is None:
            return None
        counts = g.count("collisions.total")
        iv = stats.count_interval(counts)
        p = poisson_rate_p(sum(counts), len(counts), paper_total, paper_runs)
        mark = " NB" if iv.method == stats.NEG_BINOMIAL else ""
        verdict = REPRODUCED if p >= ALPHA else NOT_REPRODUCED
        return Cell(f"{iv.text()}{mark} per run (n={iv.n}); rate test p {stats.format_p(p)}", verdict)
    return judge


def prevents_most(col: Column) -> Cell | None:
    on, off = col.pick("recharging"), col.pick("recharging", avoidance=False)
    if on is None or off is None:
        return None
    c = _paired(off, on, "collisions.total", counts=True)
    m_off, m_on = c.mean_a, c.mean_b
    cut = 1 - m_on / m_off if m_off > 0 else math.nan
    ok = m_off > 0 and c.p < ALPHA and c.diff.mean > 0 and cut > 0.5
    return Cell(f"{m_off:.2f} → {m_on:.2f} per run ({100 * cut:.0f} % fewer), Wilcoxon p {stats.format_p(c.p)} "
                f"({c.n} pairs)" if math.isfinite(cut) else f"no collision without avoidance ({c.n} pairs)",
                REPRODUCED if ok else NOT_REPRODUCED)


def recharges_twice(col: Column) -> Cell | None:
    g = col.pick("recharging")
    if g is None:
        return None
    iv = stats.t_interval(g.values("metrics.recharges."))
    if iv.n == 0:
        return None
    return Cell(f"{iv.text()} per robot (n={iv.n})", REPRODUCED if round(iv.mean) == 2 else NOT_REPRODUCED)


def lower(scenario: str, low: dict[str, Any], high: dict[str, Any], column: str,
          what: str, names: tuple[str, str] = ("", "")) -> Callable[[Column], Cell | None]:
    """The setting ``low`` ends below ``high`` on ``column``: paired Wilcoxon on shared seeds. ``names``: how
    the cell calls the two (default: the cases, else "off" and "on" for avoidance)."""
    def judge(col: Column) -> Cell | None:
        a, b = col.pick(scenario, **low), col.pick(scenario, **high)
        if a is None or b is None or not a.values(column) or not b.values(column):
            return None
        c = _paired(a, b, column)
        d = max(stats.decimals(c.diff.mean, c.diff.low, c.diff.high), stats.decimals(c.mean_b, math.nan, math.nan))
        na, nb = names if any(names) else (_name(low), _name(high))
        text = (f"{na} {c.mean_a:.{d}f} vs {nb} {c.mean_b:.{d}f}, Δ {difference(c.diff)}, p {stats.format_p(c.p)}, "
                f"d_z {c.effect:.2f} ({c.n} {'pairs' if c.paired else 'runs, unpaired'})")
        if not math.isfinite(c.p):
            return Cell(text, NOT_TESTABLE)
        if c.p < ALPHA and c.diff.mean < 0:
            return Cell(text, REPRODUCED)
        if c.p < ALPHA:
            return Cell(text + f"; reversed: {what} higher", NOT_REPRODUCED)
        return Cell(text + "; no difference shown", NOT_REPRODUCED)
    return judge


def _name(setting: dict[str, Any]) -> str:
    if "case" in setting:
        return f"({setting['case']})"
    if "avoidance" in setting:
        return "on" if setting["avoidance"] else "off"
    return ""


def no_contact(scenario: str, case: str | None = None, **variant: Any) -> Callable[[Column], Cell | None]:
    def judge(col: Column) -> Cell | None:
        g = col.pick(scenario, case, **variant)
        if g is None:
            return None
        k = sum(c > 0 for c in g.count("collisions.total"))
        n = len(g.runs)
        return Cell(f"runs with contact {proportion(k, n)}", REPRODUCED if k == 0 else NOT_REPRODUCED)
    return judge


def pushed_through(col: Column) -> Cell | None:
    g = col.pick("push_through")
    if g is None or not any(k.startswith("metrics.reached_goal.") for r in g.runs for k in r.row):
        return None
    arrived = [all(v is True for k, v in r.row.items() if k.startswith("metrics.reached_goal.")) and
               any(k.startswith("metrics.reached_goal.") for k in r.row) for r in g.runs]
    k, n = sum(arrived), len(arrived)
    contact = sum(c > 0 for c in g.count("collisions.total"))
    return Cell(f"every robot across in {proportion(k, n)} runs; runs with contact {contact}/{n}",
                REPRODUCED if k == n else NOT_REPRODUCED)


def swept_completely(col: Column) -> Cell | None:
    g = col.pick("sweeping")
    if g is None:
        return None
    least = [min(v for k, v in r.row.items() if k.startswith("metrics.swept_fraction.") and isinstance(v, float))
             for r in g.runs if any(k.startswith("metrics.swept_fraction.") for k in r.row)]
    if not least:
        return Cell("no sweep started", NOT_REPRODUCED)
    iv = stats.t_interval(least).clip(0.0, 1.0)
    full = sum(x >= 0.99 for x in least)
    return Cell(f"smaller set's swept fraction {iv.text()}; ≥ 0.99 in {proportion(full, len(least))} runs",
                REPRODUCED if full == len(g.runs) else NOT_REPRODUCED)


def bound_33(col: Column) -> Cell | None:
    on, off = col.pick("dense_holonomic"), col.pick("dense_holonomic", avoidance=False)
    if on is None:
        return None
    offsets = on.values("metrics.centroid_offset.max_m")
    bounds = on.values("metrics.centroid_offset.bound_m")
    if not offsets or not bounds:
        return Cell("no offsets recorded", NOT_TESTABLE)
    within = sum(bool(r.row.get("metrics.centroid_offset.within")) for r in on.runs)
    iv = stats.t_interval([1000 * x for x in offsets]).clip(0.0)
    text = f"max offset {iv.text()} mm against {1000 * max(bounds):.0f} mm; within in {within}/{len(on.runs)} runs"
    if within < len(on.runs):
        return Cell(text, NOT_REPRODUCED)
    if off is None:
        return Cell(text + "; no runs without avoidance to show that ORCA binds", NOT_TESTABLE)
    c = _paired(on, off, "metrics.centroid_offset.max_m")
    text += f"; without avoidance {1000 * c.mean_b:.1f} mm (p {stats.format_p(c.p)})"
    if c.p < ALPHA and c.diff.mean > 0:
        return Cell(text, REPRODUCED)
    return Cell(text + ": ORCA does not hold the team off", NOT_TESTABLE)


def _paired(a: Group, b: Group, column: str, counts: bool = False) -> stats.Comparison:
    if counts:
        sa = [(r.seed, float(r.row.get(column) or 0)) for r in a.runs]
        sb = [(r.seed, float(r.row.get(column) or 0)) for r in b.runs]
    else:
        sa, sb = a.by_seed(column), b.by_seed(column)
    return stats.compare([v for _, v in sa], [v for _, v in sb], [s for s, _ in sa], [s for s, _ in sb])


# ------------------------------------------------------------------------------------------------ the claims
FINAL = "coverage_ratio_final"


def claims(groups: Sequence[Group]) -> list[Claim]:
    """The ledger's claims: the fixed ones, then §4.4's orderings for every variant the runs have."""
    out = [
        Claim("4.1", "Without avoidance: \"an average total of 8 collisions during each simulation run\"",
              "8 per run (80 in 10 runs)", "onsets per run, exact Poisson (NB where overdispersed); exact two-rate "
              "test against 80 in 10", count_against("recharging", False, 80, 10)),
        Claim("4.1, fn. 8", "With avoidance: \"only a single collision occurred\"", "0.1 per run (1 in 10 runs)",
              "as above, against 1 in 10", count_against("recharging", True, 1, 10)),
        Claim("4.1", "\"the use of the collision avoidance method prevents most of these collisions\"",
              "1 of 80 left", "onsets without vs with avoidance, paired on seeds (Wilcoxon); most = more than half",
              prevents_most),
        Claim("4.1", "\"each robot recharges twice in average\"", "2", "recharges per robot, t-interval; the mean "
              "rounds to 2", recharges_twice),
        Claim("4.1, Fig. 3f", "Without avoidance \"the coverage cost is minimized faster\"", "curve below",
              "H / bound at 10 s, off vs on, paired (Wilcoxon)",
              lower("recharging", {"avoidance": False}, {"avoidance": True}, "coverage_curve.at.10s", "off")),
        Claim("4.1, Fig. 3f", "Without avoidance the cost \"reaches lower levels\"", "curve below",
              "mean H / bound over the run's second half (the level of a persistent task), paired (Wilcoxon)",
              lower("recharging", {"avoidance": False}, {"avoidance": True}, "coverage_curve.mean_second_half", "off")),
        Claim("4.2", "\"The robots move across the mission space by pushing through the crowd\"", "both cross",
              "runs in which every Pioneer reached its goal, Clopper–Pearson", pushed_through),
        Claim("4.3", "\"each result(s) in complete coverage of the mission space\"", "complete (1)",
              "the smaller pattern set's swept fraction per run; complete = ≥ 0.99 in every run", swept_completely),
        Claim("4.3", "\"... without collisions\"", "0", "runs with contact, Clopper–Pearson",
              no_contact("sweeping")),
        Claim("4.4, Fig. 5", "Case (vi): \"The robots avoid the collisions while covering the mission space\"", "0",
              "runs with contact, Clopper–Pearson", no_contact("perturbation", "vi")),
        Claim("4.4, Fig. 5", "(vi) vs (iii): large obstacles at high frequency \"take longer to settle down\"",
              "(vi) later", "time to within 1 % of the final H / bound, paired (Wilcoxon)",
              _later("vi", "iii")),
    ]
    variants = [{}] + _variants(groups)
    for variant in variants:
        words = [describe_value(k, v) for k, v in variant.items() if k != "duration"] + _duration(variant)
        tag = " — " + ", ".join(words) if words else ""
        out.append(Claim("4.4, Fig. 5", f"(ii) noise 0.05 m ends below (i) noise 0.01 m{tag}", "(ii) lower",
                         "final H / bound, paired (Wilcoxon)",
                         lower("perturbation", {"case": "ii", **variant}, {"case": "i", **variant}, FINAL, "(ii)")))
        for case in ("iii", "iv", "v", "vi"):
            out.append(Claim("4.4, Fig. 5", f"({case}) obstacles end below (i){tag}", f"({case}) lower",
                             "final H / bound, paired (Wilcoxon)",
                             lower("perturbation", {"case": case, **variant}, {"case": "i", **variant}, FINAL,
                                   f"({case})")))
    out.append(Claim("3.3", "A covering holonomic team with ORCA \"stays off the centroids by (r′ᵢ + r′ⱼ)/2 in the "
                     "worst case\"", "≤ (r′ᵢ + r′ⱼ)/2", "dense_holonomic: max ‖c − p‖ at the end on every run "
                     "(converged or not) against the bound; ORCA binds = offsets above those without avoidance "
                     "(paired Wilcoxon)", bound_33))
    return out


def _later(late: str, early: str) -> Callable[[Column], Cell | None]:
    """``late`` takes longer to settle: ``early``'s settling time is the lower one."""
    return lower("perturbation", {"case": early}, {"case": late}, "coverage_curve.settled_at_s", f"({early})")


def _duration(variant: dict[str, Any]) -> list[str]:
    d = variant.get("duration")
    return [f"{d:g} s runs"] if isinstance(d, (int, float)) else []


def _variants(groups: Sequence[Group]) -> list[dict[str, Any]]:
    """The perturbation variants the runs hold for both (i) and another case: swept values and durations."""
    seen: dict[str, dict[str, Any]] = {}
    default = any(g.setting["scenario"] == "perturbation" and g.setting.get("duration") is None for g in groups)
    for g in groups:
        s = g.setting
        if s["scenario"] != "perturbation":
            continue
        variant = {k: v for k, v in s.items() if k not in ("scenario", "case", "preset", "avoidance", "physics")
                   and v is not None}
        if set(variant) == {"duration"} and not default:
            continue  # the base rows read these runs already (a check at another duration)
        if variant and any(h.setting == {**s, "case": "i"} for h in groups) and s["case"] != "i":
            seen.setdefault(repr(sorted(variant.items(), key=lambda kv: kv[0])), variant)
    return list(seen.values())


def compose(cells: Sequence[Cell | None], labels: Sequence[str], pending: Sequence[bool]) -> str:
    """One verdict for a row: the columns' verdict where they agree, else which column says what."""
    by: dict[str, list[str]] = {}
    for cell, label in zip(cells, labels):
        if cell is not None and cell.verdict:
            by.setdefault(cell.verdict, []).append(label)
    if not by:
        return "not testable: no runs"
    text = next(iter(by)) if len(by) == 1 else "; ".join(f"{v} ({', '.join(ls)})" for v, ls in by.items())
    if any(pending):
        text += "; kinematic: pending plant"
    return text


def ledger(groups: Sequence[Group], kinematic_available: bool | None = None) -> str:
    """The Markdown ledger, one row per claim with data in at least one column."""
    if kinematic_available is None:
        from covmj.experiments.presets import plant_available

        kinematic_available = plant_available("kinematic")
    cols = [Column(groups, p, ph) for p, ph in COLUMNS]
    short = ("paper, kinematic", "paper, MuJoCo", "covmj, MuJoCo")
    rows = []
    for claim in claims(groups):
        for c in cols:
            c.fallback.clear()
        cells = [claim.judge(c) for c in cols]
        cells = [None if c is None else Cell(c.text + col.ran_for(), c.verdict) for c, col in zip(cells, cols)]
        if all(c is None for c in cells):
            continue
        pending = [c is None and col.physics == "kinematic" and not kinematic_available for c, col in zip(cells, cols)]
        texts = [("pending plant" if p else "no runs") if c is None else f"{c.text}" for c, p in zip(cells, pending)]
        rows.append([claim.section, claim.claim, claim.paper, *texts, claim.statistic,
                     compose(cells, short, pending)])
    return markdown_table(["§", "claim", "paper", *HEADINGS, "statistic", "verdict"], rows) if rows else ""
