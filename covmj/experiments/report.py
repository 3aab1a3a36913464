"""``covmj report DIR -o OUT``: every figure and table the data allow, and ``OUT/report.md``.

``DIR`` is a sweep folder (``covmj sweep``) or an archive of one (``docs/data/``: runs.csv and curves.jsonl);
every table comes from runs.csv alone, so both give the same tables. Runs are grouped by scenario, case,
preset, avoidance, physics (a table without a physics column: MuJoCo), duration and swept values.
"""

from __future__ import annotations

from pathlib import Path

from covmj.experiments import archive, figures, ledger, tables
from covmj.experiments.labels import label_groups

METHODS = (
    "How to read the numbers: a mean over seeds with its 95 % interval, n = the runs it averages (a cell says "
    "its own n where fewer runs have the figure, e.g. only those that converged). Runs with contact: k/n with the "
    "exact Clopper–Pearson interval. Onsets, encounters and border onsets per run: the exact Poisson interval of "
    "the total, or a negative binomial profile-likelihood interval (marked NB) where the counts are overdispersed "
    "(index-of-dispersion test p < 0.05 on at least 8 runs: a few runs with many onsets, most with none). Other figures: Student's "
    "t-interval, cut to what the quantity can be (H / bound ≥ 1, distances ≥ 0, times within the run). "
    "Orderings are paired on seeds where both settings have them (the same seed is the same start): the mean "
    "difference with its t-interval, the Wilcoxon signed-rank p and the effect size d_z (Welch's t where "
    "unpaired); \"lower\" is said only where p < 0.05.")


def make_report(sweep: Path, out: Path, window: float | None = None) -> list[Path]:
    """Write ``out/figures/*.{png,svg}`` and ``out/report.md``; return the files written.

    ``window`` (s): also count encounters with this window where the runs' events are at hand (a sweep folder).
    """
    if not archive.is_input(sweep):
        raise ValueError(f"{sweep}: not a sweep folder (no runs.csv; see covmj sweep) nor an archive of one")
    groups, failed = archive.load(sweep)
    if not groups:
        raise ValueError(f"{sweep}: no complete run to report on")
    label_groups(groups)
    written = figures.make_all(groups, out / "figures")
    sections = [
        ("Claims ledger", "Each claim of §3.3 and §4.1–§4.4 as the paper states it, under each physics and method "
         "these runs have.", ledger.ledger(groups)),
        ("The paper's numbers beside ours", "Mean [95 % interval] (n = runs); counts exact Poisson (NB: negative "
         "binomial).", tables.paper_beside_ours(groups)),
        ("Collisions per setting", "Runs with contact (Clopper–Pearson), onsets and encounters per run (exact "
         "Poisson / NB), the smallest gap between bodies.", tables.collisions_per_setting(groups)),
        ("Coverage per setting", "The cost as an end point and as a curve (H / bound at 10 s, its mean over the "
         "second half, the area under it, when it settled within 1 % of its end), convergence and the use cases' "
         "figures; t-intervals.", tables.coverage_per_setting(groups)),
        ("Onsets and encounters", "Onsets of one pair merged into encounters when each follows the pair's previous "
         "one within the window: how much a count depends on the window (totals over the runs).",
         tables.encounter_sensitivity(groups, window)),
        ("Collisions by kind", "Onsets per run, exact Poisson / NB.", tables.collisions_by(groups, "by_kind")),
        ("Collisions by taxonomy class", "Onsets per run (phase × relation × cooperative), exact Poisson / NB.",
         tables.collisions_by(groups, "by_class")),
        ("Collisions by cause", "Onsets per run, exact Poisson / NB.", tables.collisions_by(groups, "by_cause")),
        ("Orderings", "A against B: paired on seeds (Wilcoxon signed-rank p, d_z), Welch's t where unpaired; the "
         "verdict names the lower setting only where p < 0.05.", tables.orderings(groups)),
        ("What stays covmj's under the paper preset", "`covmj/experiments/presets/paper.toml`, [deviations].",
         tables.deviations()),
    ]
    text = [f"# Sweep report: {sweep}\n", f"{sum(len(g.runs) for g in groups)} complete runs in {len(groups)} "
            f"settings; {len(failed)} failed or stopped early." + "\n", METHODS + "\n"]
    for title, note, body in sections:
        if body:
            text += [f"## {title}\n", note + "\n", body]
    if failed:
        rows = [[f.get("id", "?"), f.get("error") or f.get("run_status") or f.get("status")] for f in failed]
        text += ["## Failed runs\n", tables.markdown_table(["run", "error"], rows)]
    text += ["## Figures\n"] + [f"![{p.stem}](figures/{p.name})\n" for p in written if p.suffix == ".png"]
    md = out / "report.md"
    md.parent.mkdir(parents=True, exist_ok=True)
    md.write_text("\n".join(text))
    return written + [md]


__all__ = ["make_report"]
