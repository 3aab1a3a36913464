"""The validators every door uses: one-line ``ValueError("KEY: expected ..., got ...")``.

Each returns the checked value in its plain Python type (``float``, ``int``, an array of points, a
``geometry.ConvexPolygon``), so a caller writes ``dt = checks.positive(dt, "ctrl_dt")``. ``require`` is
the general case. Scenario files name their file in front of the message (``covmj.scenario``); the
others (constructors, the command line, the envs) raise the message as is.

| validator       | accepts                                                              |
|-----------------|----------------------------------------------------------------------|
| finite          | a real number (not a bool), not NaN or infinite                      |
| positive        | finite and > 0 (``most``: and <= most)                               |
| non_negative    | finite and >= 0 (``most``: and <= most)                              |
| in_range        | finite and in [low, high] (either end open on request)               |
| integer         | an integer (not a bool; a whole float is not one), in [low, high]    |
| whole_multiple  | ``value = k * step`` for a whole k >= 1 (the timestep-multiple rule) |
| points          | an (n, dim) array of finite numbers (``count``: exactly n rows)      |
| polygon         | a convex polygon of at most ``MAX_VERTICES`` vertices                |
| seed            | an integer in [0, 2**63): what numpy and run.npz hold as int64       |
| array           | an array of a given shape (or as many numbers), finite               |
| plain_name      | a name that may name a folder: no ``/``, ``\\`` or leading ``.``     |
"""

from __future__ import annotations

import math
import numbers
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:  # numpy loads inside the array validators: the command line imports this before its handlers
    import numpy as np

MAX_VERTICES = 1000  # vertices of a polygon given by a user (a mission space has a handful)
SEED_LIMIT = 2**63  # seeds are stored as int64 (run.npz); numpy takes any integer >= 0 below it
_WHOLE_RTOL = 1e-6  # "a whole number of steps": within a millionth of a step


def require(ok: bool, key: str, message: str) -> None:
    """Raise ``ValueError(f"{key}: {message}")`` unless ``ok``."""
    if not ok:
        raise ValueError(f"{key}: {message}")


def describe(value: Any) -> str:
    """``value`` as an error message shows it: numbers with ``:g``, tables and arrays by kind, others by repr."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, numbers.Real) and not isinstance(value, numbers.Integral):
        return f"{float(value):g}"
    if isinstance(value, numbers.Integral):
        text = str(int(value))
        return text if len(text) <= 24 else f"an integer of {len(text)} digits"
    if isinstance(value, dict):
        return "a table"
    if isinstance(value, (list, tuple)):
        return "an empty array" if not value else "an array"
    text = repr(value)
    return text if len(text) <= 60 else text[:57] + "..."


def _is_number(value: Any) -> bool:
    return isinstance(value, numbers.Real) and not isinstance(value, bool)  # numpy's bool is no Real


def finite(value: Any, key: str) -> float:
    """``value`` as a float; it must be a real number, not NaN or infinite."""
    require(_is_number(value), key, f"expected a number, got {describe(value)}")
    try:
        out = float(value)
    except OverflowError:  # an int beyond 1e308
        out = math.inf
    require(math.isfinite(out), key, f"expected a finite number, got {describe(value)}")
    return out


def _at_most(value: float, most: float | None, key: str, unit: str) -> float:
    if most is not None:
        require(value <= most, key, f"expected at most {most:g}{unit}, got {value:g}")
    return value


def positive(value: Any, key: str, *, most: float | None = None, unit: str = "") -> float:
    """``value`` as a float > 0 (and <= ``most``); ``unit`` (e.g. " s") is shown after the bound."""
    v = finite(value, key)
    require(v > 0, key, f"expected a number > 0, got {v:g}")
    return _at_most(v, most, key, unit)


def non_negative(value: Any, key: str, *, most: float | None = None, unit: str = "") -> float:
    """``value`` as a float >= 0 (and <= ``most``)."""
    v = finite(value, key)
    require(v >= 0, key, f"expected a number >= 0, got {v:g}")
    return _at_most(v, most, key, unit)


def in_range(value: Any, key: str, low: float, high: float, *, low_open: bool = False, high_open: bool = False,
             what: str = "a number", unit: str = "", why: str = "") -> float:
    """``value`` as a float in [low, high] (``(`` / ``)`` where open).

    The message reads "expected {what} in [low, high]{unit} ({why}), got ...".
    """
    v = finite(value, key)
    ok = (v > low if low_open else v >= low) and (v < high if high_open else v <= high)
    require(ok, key, f"expected {what} in {'(' if low_open else '['}{low:g}, {high:g}{')' if high_open else ']'}"
                     f"{unit}{f' ({why})' if why else ''}, got {v:g}")
    return v


def integer(value: Any, key: str, *, low: int | None = None, high: int | None = None) -> int:
    """``value`` as an int (a bool or a float is not one) in [low, high] where given."""
    require(isinstance(value, numbers.Integral) and not isinstance(value, bool), key,
            f"expected an integer, got {describe(value)}")
    v = int(value)
    if low is not None and high is not None:
        require(low <= v <= high, key, f"expected an integer in [{low}, {high}], got {describe(v)}")
    elif low is not None:
        require(v >= low, key, f"expected an integer >= {low}, got {describe(v)}")
    elif high is not None:
        require(v <= high, key, f"expected an integer <= {high}, got {describe(v)}")
    return v


def seed(value: Any, key: str = "seed") -> int:
    """A seed: an integer in [0, 2**63) (what numpy's generators take and run.npz stores as int64)."""
    return integer(value, key, low=0, high=SEED_LIMIT - 1)


def plain_name(value: Any, key: str, *, most: int = 100) -> str:
    """A name that may become a file or folder name: non-empty, printable, no ``/`` or ``\\``, no leading ``.``.

    Names become paths (``runs/<scenario>-<case>-s<seed>``): ``../../x`` or ``/elsewhere/x`` must never
    get that far.
    """
    require(isinstance(value, str), key, f"expected a string, got {describe(value)}")
    ok = 0 < len(value) <= most and value.isprintable() and not value.startswith(".") and \
        not any(c in value for c in "/\\")
    require(ok, key, f"expected a plain name (it names a folder: no '/' or '\\', no leading '.', printable, 1 to "
                     f"{most} characters), got {describe(value)}")
    return value


def whole_multiple(value: Any, step: float, key: str, *, step_key: str, steps: str,
                   most: float | None = None) -> int:
    """The k >= 1 with ``value = k * step`` (within a millionth of a step); else a one-line error.

    The timestep-multiple rule: a control period is a whole number of physics steps, a duration a whole
    number of control periods. Refused rather than rounded (0.07 s of 0.05 s periods would silently be
    0.05 or 0.1 s). ``step_key`` names the step in the message, ``steps`` says what one step is ("control
    period"); ``most`` bounds ``value`` first (a huge value would overflow the count).
    """
    v = positive(value, key, most=most, unit=" s")
    where = f"({step_key} = {step:g} s)"
    ratio = v / step
    require(math.isfinite(ratio) and ratio < 2**53, key, f"expected fewer than 2^53 {steps}s {where}, got {v:g}")
    k = round(ratio)
    require(k >= 1, key, f"expected at least one {steps} {where}, got {v:g}")
    if abs(ratio - k) > _WHOLE_RTOL:
        below, above = max(math.floor(ratio), 1) * step, math.ceil(ratio) * step
        raise ValueError(f"{key}: expected a whole number of {steps}s {where}, e.g. {below:.10g} or {above:.10g}, "
                         f"got {v:g}")
    return int(k)


def points(value: Any, key: str, *, dim: int = 2, count: int | None = None, most: int | None = None,
           bound: float | None = None) -> np.ndarray:
    """``value`` as an (n, dim) float array of finite numbers: exactly ``count`` rows, at most ``most``,
    every coordinate within ±``bound`` (m) where given."""
    import numpy as np

    if most is not None and isinstance(value, (list, tuple)):  # before converting: a huge array costs memory
        require(len(value) <= most, key, f"expected at most {most} points, got {len(value)}")
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError, OverflowError):
        raise ValueError(f"{key}: expected a list of {dim}-number points, got {describe(value)}") from None
    if arr.size == 0 and count in (None, 0):
        return arr.reshape(0, dim)
    require(arr.ndim == 2 and arr.shape[1] == dim, key,
            f"expected a list of {dim}-number points, got an array of shape {arr.shape}")
    require(bool(np.all(np.isfinite(arr))), key, "expected finite coordinates (no NaN or inf)")
    if count is not None:
        require(len(arr) == count, key, f"expected {count} points, got {len(arr)}")
    if most is not None:
        require(len(arr) <= most, key, f"expected at most {most} points, got {len(arr)}")
    if bound is not None and arr.size:
        far = float(np.abs(arr).max())
        require(far <= bound, key, f"expected coordinates within ±{bound:g} m, got {far:g}")
    return arr


def array(value: Any, key: str, shape: tuple[int, ...]) -> np.ndarray:
    """``value`` as a float array of ``shape`` (any array of as many numbers is reshaped); finite numbers only.

    For actions and other arrays a caller hands in each step: a (5,) action for a (4,) space, a scalar
    or a NaN is one line naming ``key``, not an IndexError deep inside.
    """
    import numpy as np

    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError, OverflowError):
        raise ValueError(f"{key}: expected an array of shape {shape} of numbers, got {describe(value)}") from None
    require(arr.size == math.prod(shape), key, f"expected an array of shape {shape}, got one of shape {arr.shape}")
    require(bool(np.all(np.isfinite(arr))), key, "expected finite numbers (no NaN or inf)")
    return arr.reshape(shape)


def polygon(value: Any, key: str, *, bound: float = 1e9) -> Any:
    """A validated ``geometry.ConvexPolygon`` of at most ``MAX_VERTICES`` vertices, each coordinate within ±``bound`` m.

    Far coordinates lose the precision robot-scale geometry needs (and 1e308 overflows the area).
    """
    from covmj import geometry

    if isinstance(value, (list, tuple)):
        points(value, key, most=MAX_VERTICES, bound=bound)
    return geometry.convex_polygon(value, key)
