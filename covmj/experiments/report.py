"""``covmj report DIR -o OUT``: every figure and table the sweep's data allow, and ``OUT/report.md``."""

from __future__ import annotations

from pathlib import Path

from covmj.experiments import figures, runs, tables


def make_report(sweep: Path, out: Path) -> list[Path]:
    """Write ``out/figures/*.{png,svg}`` and ``out/report.md``; return the files written."""
    if not (sweep / "manifest.json").is_file():
        raise ValueError(f"{sweep}: not a sweep folder (no manifest.json; see covmj sweep)")
    groups, failed = runs.load(sweep)
    if not groups:
        raise ValueError(f"{sweep}: no complete run to report on")
    written = figures.make_all(groups, out / "figures")
    sections = [
        ("The paper's numbers beside ours", "Mean [95 % t-interval] over seeds; n = runs.",
         tables.paper_beside_ours(groups)),
        ("Figures per setting", "Mean [95 % t-interval] over seeds.", tables.per_setting(groups)),
        ("Collisions by kind", "Mean per run [95 % t-interval].", tables.collisions_by(groups, "by_kind")),
        ("Collisions by taxonomy class", "Mean per run [95 % t-interval] (phase × relation × cooperative).",
         tables.collisions_by(groups, "by_class")),
        ("Who ends lower", "Final coverage cost H; Welch's t-test p between the two.", tables.who_ends_lower(groups)),
    ]
    text = [f"# Sweep report: {sweep}\n", f"{sum(len(g.runs) for g in groups)} complete runs in {len(groups)} "
            f"settings; {len(failed)} failed." + "\n"]
    for title, note, body in sections:
        if body:
            text += [f"## {title}\n", note + "\n", body]
    if failed:
        rows = [[f["task"]["id"], f["error"]] for f in failed]
        text += ["## Failed runs\n", tables.markdown_table(["run", "error"], rows)]
    text += ["## Figures\n"] + [f"![{p.stem}](figures/{p.name})\n" for p in written if p.suffix == ".png"]
    md = out / "report.md"
    md.write_text("\n".join(text))
    return written + [md]


__all__ = ["make_report"]
