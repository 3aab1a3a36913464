"""The benchmark suite runs end to end at tiny sizes (so it cannot rot); no timings are asserted."""

from __future__ import annotations

import math

from benchmarks.__main__ import BEGIN, END, Series, main


def test_growth_exponent_is_the_log_log_slope():
    s = Series("x", "ms", [(10, 2.0, ""), (100, 200.0, ""), (1000, 20000.0, "")])
    assert math.isclose(s.exponent(), 2.0)
    assert math.isnan(Series("y", "ms", [(10, 1.0, "")]).exponent())


def test_tiny_suite_prints_one_table_and_replaces_only_its_block(tmp_path, capsys):
    doc = tmp_path / "performance.md"
    doc.write_text(f"# Performance\n\nbefore\n\n{BEGIN}\nold numbers\n{END}\n\nafter\n")
    assert main(["--tiny", "--docs", str(doc)]) == 0
    captured = capsys.readouterr()
    out = captured.out
    for name in ("orca: covmj solve", "orca: RVO2 do_step", "coverage: one step", "loop: whole loop",
                 "loop: bare mj_step", "build: Simulation(...)", "memory: holonomic5000 RSS"):
        assert f"| {name} |" in out
    # Video frames where an OpenGL backend starts (the suite skips them, saying so, where none does).
    assert "| render: plain, recharging |" in out or "render: skipped" in captured.err
    text = doc.read_text()
    assert text.startswith("# Performance\n\nbefore\n\n") and text.endswith("\n\nafter\n")
    assert "old numbers" not in text and text.count(BEGIN) == 1 and "| loop: whole loop |" in text
