"""A recorded run read back for a video: ``run.npz`` and ``summary.json``, each checked, and checked against
each other, before anything is drawn. Every problem is one ``ValueError`` line naming the file."""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from covmj import drawn

# What a video reads from run.npz (the recorder writes them; see covmj.recorder and covmj.drawn).
NEEDED = ("t", "poses", "v_pref", "v_safe", "cost", "bound", "states", "names", "seed", "scenario", "case",
          "avoidance", "drawn_team", "drawn_name", "video_digest")


@dataclass(frozen=True)
class Recorded:
    """A run folder's two files, read and checked: ``series`` (run.npz), ``summary`` (summary.json) and
    ``drawn``, each tick's drawings (``covmj.drawn.read``)."""

    npz: Path
    json: Path
    series: dict[str, np.ndarray]
    summary: dict[str, Any]
    drawn: list[dict[str, dict[str, np.ndarray]]]

    @property
    def ticks(self) -> int:
        return len(self.series["t"])


def read_run(run_dir: str | Path) -> Recorded:
    """Read and check the run folder ``run_dir``.

    Raises:
        ValueError: one line naming the file: missing, unreadable, of the wrong shape, written by an older
            covmj, or the two files of different runs.
    """
    run_dir = Path(run_dir)
    npz, js = run_dir / "run.npz", run_dir / "summary.json"
    for f in (npz, js):
        if not f.is_file():
            raise ValueError(f"{f}: no such file (covmj render needs a folder written by covmj run)")
    try:
        with np.load(npz, allow_pickle=False) as z:
            series = {k: z[k] for k in z.files}
    except Exception as err:  # noqa: BLE001 (a truncated zip fails in zipfile, zlib, numpy or the OS: all one answer)
        raise ValueError(f"{npz}: cannot be read ({_first_line(err)}); expected a run.npz written by covmj run") \
            from None
    try:
        summary = json.loads(js.read_text(encoding="utf-8"))
    except (OSError, ValueError) as err:
        raise ValueError(f"{js}: cannot be read ({_first_line(err)}); expected the summary.json of covmj run") from None
    if not isinstance(summary, dict):
        raise ValueError(f"{js}: expected a JSON object (the summary of covmj run), got {type(summary).__name__}")
    missing = [k for k in NEEDED if k not in series]
    if missing:
        raise ValueError(f"{npz}: lacks {', '.join(missing)} (written by an older covmj? run it again)")
    try:
        _check_series(series)
        ticks = drawn.read(series, len(series["t"]))
    except ValueError as err:
        raise ValueError(f"{npz}: {err}") from None
    _check_pair(series, summary, npz, js)
    return Recorded(npz=npz, json=js, series=series, summary=summary, drawn=ticks)


def _first_line(err: BaseException) -> str:
    lines = str(err).strip().splitlines()
    return f"{type(err).__name__}: {lines[0]}" if lines else type(err).__name__


def _check_series(s: dict[str, np.ndarray]) -> None:
    t, names = s["t"], s["names"]
    _need(t.ndim == 1 and t.dtype.kind == "f" and bool(np.all(np.isfinite(t))) and bool(np.all(np.diff(t) > 0)),
          "t", "increasing finite times (T,)", t)
    _need(names.ndim == 1 and names.dtype.kind == "U", "names", "agent names (n,)", names)
    ticks, n = len(t), len(names)
    for key, shape in (("poses", (ticks, n, 3)), ("v_pref", (ticks, n, 2)), ("v_safe", (ticks, n, 2))):
        a = s[key]
        _need(a.shape == shape and a.dtype.kind == "f" and bool(np.all(np.isfinite(a))), key,
              f"finite numbers of shape {shape}", a)
    for key in ("cost", "bound"):
        _need(s[key].shape == (ticks,) and s[key].dtype.kind == "f", key, f"numbers of shape ({ticks},)", s[key])
    _need(s["states"].shape == (ticks, n) and s["states"].dtype.kind == "U", "states", f"labels ({ticks}, {n})",
          s["states"])
    _need(s["seed"].shape == () and s["seed"].dtype.kind in "iu" and int(s["seed"]) >= 0, "seed",
          "an integer >= 0", s["seed"])
    for key in ("scenario", "case", "video_digest") + (("scenario_path",) if "scenario_path" in s else ()):
        _need(s[key].shape == () and s[key].dtype.kind == "U", key, "a string", s[key])
    _need(s["avoidance"].shape == () and s["avoidance"].dtype.kind == "b", "avoidance", "true or false",
          s["avoidance"])


def _need(ok: bool, key: str, expected: str, got: np.ndarray) -> None:
    if not ok:
        raise ValueError(f"{key}: expected {expected}, got {got.dtype} of shape {got.shape}")


def _check_pair(s: dict[str, np.ndarray], summary: dict[str, Any], npz: Path, js: Path) -> None:
    """The summary and the series of one run: what both record must agree (a run's final cost, to the bit)."""
    t, cost = s["t"], s["cost"]
    final = float(cost[-1]) if len(cost) and math.isfinite(cost[-1]) else None
    pairs = (("scenario", str(s["scenario"])), ("case", str(s["case"]) or None), ("seed", int(s["seed"])),
             ("avoidance", bool(s["avoidance"])), ("agents", len(s["names"])),
             ("sim_time_s", round(float(t[-1]), 6) if len(t) else 0.0), ("coverage_cost_final", final))
    for key, value in pairs:
        if key not in summary:
            raise ValueError(f"{js}: lacks {key!r}; expected the summary.json of covmj run")
        theirs = summary[key]
        number = isinstance(theirs, (int, float)) and not isinstance(theirs, bool)
        same = math.isclose(theirs, value, abs_tol=1e-9) if key == "sim_time_s" and number else theirs == value
        if not same or isinstance(theirs, bool) != isinstance(value, bool):  # 1 is not True here
            raise ValueError(f"{js}: is not the summary of {npz} ({key} {theirs!r} there, {value!r} in run.npz); "
                             "expected the two files of one run")
    events = summary.get("collisions", {}).get("events", []) if isinstance(summary.get("collisions"), dict) else None
    ok = isinstance(events, list) and all(
        isinstance(e, dict) and isinstance(e.get("t"), (int, float)) and not isinstance(e.get("t"), bool) and
        math.isfinite(e["t"]) and isinstance(e.get("kind"), str) and isinstance(e.get("agents"), list) and
        len(e["agents"]) == 2 and all(isinstance(a, str) for a in e["agents"]) for e in events)
    if not ok:
        raise ValueError(f"{js}: collisions.events: expected a list of events (t, agents, kind)")
