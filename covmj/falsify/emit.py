"""``--emit-test``: the found run as a pytest file that needs nothing but covmj (the scenario is inside it).

Each test runs the found scenario with the ``covmj_run`` fixture and asserts its collisions with
``covmj.testing.assert_collisions``. A run with contact becomes a strict ``xfail`` whose reason says what was
found (it fails the day the contact is gone, so that the mark is removed and the test kept); a run without
contact becomes a passing bound (no collision, and a minimum clearance no lower than found).
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from typing import Any

_HEAD = '''"""Found by `covmj falsify`: {what}.

Command: {command}
Runs under plain pytest with covmj installed (its pytest plugin provides the covmj_run fixture); the scenario
file is held below, so the test needs no other file.
"""

from pathlib import Path

import pytest

from covmj.testing import assert_collisions

pytest_plugins = ["covmj.pytest_plugin"]  # the fixture, also where covmj's entry point is not loaded
'''

_SCENARIO = '''
{const} = {text}


@pytest.fixture(scope="module")
def {fixture}(tmp_path_factory) -> str:
    path = Path(tmp_path_factory.mktemp("falsified")) / "{file}"
    path.write_text({const}, encoding="utf-8")
    return str(path)
'''

_XFAIL = '''

@pytest.mark.xfail(strict=True, raises=AssertionError, reason={reason})
def test_{name}(covmj_run, {fixture}) -> None:
    result = covmj_run({fixture})
    assert_collisions(result, total=0)
'''

_BOUND = '''

def test_{name}(covmj_run, {fixture}) -> None:
    result = covmj_run({fixture})
    assert_collisions(result, total=0)
    # the closest the search brought this run: a change that brings it closer fails
    assert result.summary["min_clearance_m"] >= {clearance!r} - 1e-9
'''


@dataclass(frozen=True)
class Found:
    """One found run to assert: its scenario file's text, under which plant, and its outcome."""

    name: str  # the test's name part, e.g. "kinematic"
    file: str  # the scenario file's name
    text: str  # its TOML
    collisions: int
    clearance: float | None
    by_cause: dict[str, int]
    note: str = ""  # e.g. how it fared under MuJoCo


def module_text(found: list[Found], what: str, command: str) -> str:
    """The pytest module asserting each of ``found``."""
    out = _HEAD.format(what=what, command=command)
    for k, f in enumerate(found):
        const, fixture = f"SCENARIO_{k}", f"scenario_{k}"
        out += _SCENARIO.format(const=const, text=_literal(f.text), fixture=fixture, file=f.file)
        if f.collisions:
            causes = ", ".join(f"{c} {n}" for c, n in sorted(f.by_cause.items())) or "no cause"
            reason = (f"covmj falsify found {f.collisions} collision(s) ({causes}), min clearance "
                      f"{_m(f.clearance)}" + (f"; {f.note}" if f.note else ""))
            out += _XFAIL.format(name=f"{f.name}_run_has_no_collision", fixture=fixture, reason=json.dumps(reason))
        else:
            out += _BOUND.format(name=f"{f.name}_run_keeps_its_clearance", fixture=fixture,
                                 clearance=float(f.clearance if f.clearance is not None else 0.0))
    return out


def _literal(text: str) -> str:
    """``text`` as a Python string literal that reads back exactly (a raw triple-quoted one where it can)."""
    if '"""' not in text and "\\" not in text and not text.endswith('"'):
        return 'r"""' + text + '"""'
    return repr(text)


def _m(value: Any) -> str:
    return "n/a" if value is None else f"{value:.4g} m"
