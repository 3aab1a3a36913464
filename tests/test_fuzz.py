"""Fuzzing the bundled scenario files: every mutant runs cleanly or fails in one line naming the file.

A mutant is a bundled file with one to three changes: a key dropped, a value swapped for another type, an
extreme number, a polygon's vertices shuffled, a team duplicated. Through ``covmj.cli.main`` in-process
(for speed; a few through a real subprocess), each must either run 0.5 s and write a strict-JSON summary
with status "ok", or exit 2 with exactly one ``covmj: error:`` line that names the file, and no traceback.

The extremes are tried exhaustively, not by chance: every ``EXTREMES`` value on every key of every bundled
file and case (the first element of each array standing for the rest) is loaded, and must load or be one
line naming the file; each accepted one that is extreme in its own way (zero, tiny, huge, or one of the
ordinary values) then runs. 200 random draws missed ``physics.ctrl_dt = 1e308`` and its kind. The random
mutants (combinations, drops, types, shuffles) stay: 50 derandomized examples by default; ``-m slow`` runs 2000.
"""

from __future__ import annotations

import functools
import io
import json
import math
import warnings
import os
import shutil
import subprocess
import sys
import tempfile
from contextlib import redirect_stderr, redirect_stdout
from pathlib import Path
from typing import Any

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from covmj.cli import main
from covmj.scenario import ScenarioError, bundled_scenarios, scenario_from_dict

try:
    import tomllib
except ModuleNotFoundError:  # pragma: no cover - Python 3.10
    import tomli as tomllib

REPO = Path(__file__).resolve().parents[1]
FILES = {p.stem: tomllib.loads(p.read_text()) for p in bundled_scenarios()}
EXTREMES = [0, -1, 0.0, -0.0, 1e308, -1e308, 1e-308, 5e-324, math.inf, -math.inf, math.nan, 2**63 - 1, -2**63,
            1e-9, 1e9, 0.5, 5.0, 100000]
OTHER_TYPES = ["x", "", "a/b", True, False, [], {}, [1, 2], [[0, 0], [1, 0]], {"a": 1}, 1, 2.5]


# ---------------------------------------------------------------------------------------------- TOML out


def to_toml(table: dict) -> str:
    """Write a parsed TOML document back, every table inline (valid TOML for any nesting of values)."""
    return "\n".join(f"{_key(k)} = {_value(v)}" for k, v in table.items()) + "\n"


def _key(k: str) -> str:
    return json.dumps(k, ensure_ascii=False)


def _value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        return "nan" if math.isnan(v) else ("inf" if v > 0 else "-inf") if math.isinf(v) else repr(v)
    if isinstance(v, str):
        return json.dumps(v, ensure_ascii=False)  # JSON's escapes are TOML basic-string escapes
    if isinstance(v, list):
        return "[" + ", ".join(_value(x) for x in v) + "]"
    return "{" + ", ".join(f"{_key(k)} = {_value(x)}" for k, x in v.items()) + "}"


# ---------------------------------------------------------------------------------------------- mutations


def _paths(node: Any, prefix: tuple = ()) -> list[tuple]:
    """Every key path below ``node`` (dict keys and list indices), parents before children."""
    out = []
    items = node.items() if isinstance(node, dict) else enumerate(node) if isinstance(node, list) else ()
    for k, v in items:
        out.append(prefix + (k,))
        out.extend(_paths(v, prefix + (k,)))
    return out


def _parent(doc: Any, path: tuple) -> Any:
    for k in path[:-1]:
        doc = doc[k]
    return doc


def _is_polygon(v: Any) -> bool:
    return isinstance(v, list) and len(v) >= 3 and all(isinstance(p, list) and len(p) in (2, 3) for p in v)


@st.composite
def mutants(draw) -> tuple[str, dict, list[str]]:
    name = draw(st.sampled_from(sorted(FILES)))
    doc = json.loads(json.dumps(FILES[name]))  # a deep copy
    done = []
    for _ in range(draw(st.integers(1, 3))):
        paths = _paths(doc)
        if not paths:
            break
        path = draw(st.sampled_from(paths))
        parent, key = _parent(doc, path), path[-1]
        value = parent[key]
        ops = ["drop", "type", "extreme"] + (["shuffle"] if _is_polygon(value) else []) + \
            (["duplicate"] if isinstance(parent, list) and isinstance(value, dict) else [])
        op = draw(st.sampled_from(ops))
        if op == "drop":
            del parent[key]
        elif op == "type":
            parent[key] = json.loads(json.dumps(draw(st.sampled_from(OTHER_TYPES))))
        elif op == "extreme":
            parent[key] = draw(st.sampled_from(EXTREMES))
        elif op == "shuffle":
            parent[key] = draw(st.permutations(value))
        else:
            parent.append(json.loads(json.dumps(value)))
        done.append(f"{op} {'.'.join(map(str, path))}")
    return name, doc, done


# ---------------------------------------------------------------------------------------------- the property


def _strict(text: str) -> Any:
    def refuse(constant: str) -> None:
        raise ValueError(f"non-finite {constant} in summary.json")

    return json.loads(text, parse_constant=refuse)


def check_mutant(name: str, doc: dict, done: list[str], case: str | None = None) -> None:
    work = Path(tempfile.mkdtemp(prefix="covmj-fuzz-"))
    try:
        path = work / "mutant.toml"
        path.write_text(to_toml(doc))
        out, err = io.StringIO(), io.StringIO()
        with redirect_stdout(out), redirect_stderr(err):
            code = main(["run", str(path), "--duration", "0.5", "--quiet", "--out", str(work / "out")] +
                        (["--case", case] if case else []))
        lines = err.getvalue().strip().splitlines()
        errors = [line for line in lines if not line.startswith("covmj: warning: ")]
        context = f"{name} mutated by {done}: exit {code}, stderr {err.getvalue()[-400:]!r}"
        assert "Traceback" not in err.getvalue(), context
        if code == 0:
            summary = _strict((work / "out" / "summary.json").read_text())
            assert summary["status"] == "ok" and summary["sim_time_s"] == 0.5, context
            assert not errors, context
        else:
            assert code == 2, context  # a mutant that passes the checks must run: else a check is missing
            assert len(errors) == 1 and errors[0].startswith("covmj: error: ") and "mutant.toml" in errors[0], context
            assert not (work / "out").exists(), context
    finally:
        shutil.rmtree(work, ignore_errors=True)


@settings(max_examples=50, deadline=None, derandomize=True, database=None,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
@given(mutants())
def test_mutants_run_or_fail_in_one_line(mutant) -> None:
    check_mutant(*mutant)


@pytest.mark.slow
@settings(max_examples=2000, deadline=None, database=None,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
@given(mutants())
def test_many_mutants_run_or_fail_in_one_line(mutant) -> None:
    check_mutant(*mutant)


# ---------------------------------------------------------------------------------------------- every extreme


def _leaves(doc: dict) -> list[tuple]:
    """Every key path to a scalar, the first element of each array standing for the others."""
    return [path for path in _paths(doc) if not isinstance(_parent(doc, path)[path[-1]], (dict, list))
            and not any(isinstance(k, int) and k > 0 for k in path)]


def _mutant(doc: dict, path: tuple, value: Any) -> dict:
    out = json.loads(json.dumps(doc))
    _parent(out, path)[path[-1]] = value
    return out


def _kind(value: Any) -> str:
    """Which way a value is extreme: accepted mutants run once per file, key and kind."""
    if value == 0:
        return "zero"
    return "tiny" if abs(value) < 1e-5 else "huge" if abs(value) > 1e4 else repr(value)


@functools.lru_cache(maxsize=1)
def _grid() -> tuple[list[str], dict[tuple, Any]]:
    """Load every extreme on every key; return the failures and the accepted mutants to run (one per kind)."""
    failures: list[str] = []
    accepted: dict[tuple, list] = {}
    with warnings.catch_warnings():
        warnings.simplefilter("error", RuntimeWarning)  # an overflow on the way is a check missing
        for name, doc in sorted(FILES.items()):
            for path in _leaves(doc):
                case = path[1] if path[0] == "cases" else None  # a case's table is checked when it is chosen
                for value in EXTREMES:
                    what = f"{name}: {'.'.join(map(str, path))} = {value!r}"
                    try:
                        scenario_from_dict(_mutant(doc, path, value), where="mutant.toml", case=case)
                    except ScenarioError as err:
                        message = str(err)
                        if "\n" in message or not message.startswith("mutant.toml: "):
                            failures.append(f"{what}: {message!r}")
                        continue
                    except Exception as err:  # noqa: BLE001 - every other exception is the finding
                        failures.append(f"{what}: {type(err).__name__}: {err}")
                        continue
                    if not isinstance(value, bool):
                        accepted.setdefault((name, path, case, _kind(value)), []).append(value)
    # One run per kind: the largest of the huge values, the smallest of the tiny ones.
    return failures, {key: max(values, key=abs) if key[3] == "huge" else min(values, key=abs)
                      for key, values in accepted.items()}


def test_every_extreme_on_every_key_loads_or_is_one_line() -> None:
    failures, accepted = _grid()
    assert not failures, f"{len(failures)} extremes slipped through:\n" + "\n".join(failures[:20])
    assert len(accepted) > 100  # most keys take some extreme: the grid ran


def test_every_accepted_extreme_runs_cleanly() -> None:
    _, accepted = _grid()
    for (name, path, case, _), value in sorted(accepted.items(), key=str):
        if name == "large_coverage":  # 1000 to 5000 agents: seconds per run; the same keys run in the others
            continue
        check_mutant(name, _mutant(FILES[name], path, value), [f"{'.'.join(map(str, path))} = {value!r}"], case)


def test_the_toml_writer_round_trips_every_bundled_file() -> None:
    for name, doc in FILES.items():
        assert tomllib.loads(to_toml(doc)) == doc, name


@pytest.mark.parametrize("change", [
    lambda d: d["physics"].update(sim_dt="fast"),
    lambda d: d["mission_space"].update(polygon=d["mission_space"]["polygon"][::-1][:2]),
    lambda d: d["teams"][0].update(count=-3),
])
def test_mutants_through_a_real_process(tmp_path: Path, change) -> None:
    doc = json.loads(json.dumps(FILES["recharging"]))
    change(doc)
    path = tmp_path / "mutant.toml"
    path.write_text(to_toml(doc))
    env = dict(os.environ, PYTHONPATH=str(REPO))
    p = subprocess.run([sys.executable, "-m", "covmj", "run", str(path), "--duration", "0.5", "--quiet", "--out",
                        str(tmp_path / "out")], capture_output=True, text=True, env=env, cwd=tmp_path, timeout=120)
    assert p.returncode == 2 and p.stdout == ""
    assert len(p.stderr.splitlines()) == 1 and p.stderr.startswith("covmj: error: mutant.toml: "), p.stderr
    assert sorted(x.name for x in tmp_path.iterdir()) == ["mutant.toml"]  # no MUJOCO_LOG.TXT, no output
