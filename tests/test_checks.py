"""covmj.checks: the validators every door uses, each a one-line "KEY: expected ..., got ..."."""

from __future__ import annotations

import math

import numpy as np
import pytest

from covmj import checks


@pytest.mark.parametrize("call, message", [
    (lambda: checks.positive(-1, "k"), "k: expected a number > 0, got -1"),
    (lambda: checks.positive(True, "k"), "k: expected a number, got true"),
    (lambda: checks.positive(math.nan, "k"), "k: expected a finite number, got nan"),
    (lambda: checks.positive(10**400, "k"), "k: expected a finite number, got an integer of 401 digits"),
    (lambda: checks.positive(5.0, "k", most=2, unit=" s"), "k: expected at most 2 s, got 5"),
    (lambda: checks.non_negative(-0.5, "k"), "k: expected a number >= 0, got -0.5"),
    (lambda: checks.in_range(1.0, "k", 0.5, 1, high_open=True), "k: expected a number in [0.5, 1), got 1"),
    (lambda: checks.in_range(9, "k", 0, 1, what="a time", unit=" s", why="because"),
     "k: expected a time in [0, 1] s (because), got 9"),
    (lambda: checks.integer(2.0, "k"), "k: expected an integer, got 2"),
    (lambda: checks.integer(0, "k", low=1), "k: expected an integer >= 1, got 0"),
    (lambda: checks.seed(2**64, "--seed"), "--seed: expected an integer in [0, 9223372036854775807], got "
                                           "18446744073709551616"),
    (lambda: checks.plain_name("../x", "scenario.name"), "scenario.name: expected a plain name"),
    (lambda: checks.array(np.zeros(5), "action", (4,)), "action: expected an array of shape (4,), got one of shape (5,)"),
    (lambda: checks.array(0.5, "action", (4,)), "action: expected an array of shape (4,), got one of shape ()"),
    (lambda: checks.points([[0, 0], [1]], "p"), "p: expected a list of 2-number points"),
    (lambda: checks.points([[0, 0]] * 3, "p", most=2), "p: expected at most 2 points, got 3"),
    (lambda: checks.polygon([[0, 0], [1e308, 0], [0, 1e308]], "q"), "q: expected coordinates within ±1e+09 m"),
])
def test_each_validator_says_key_expected_and_got_in_one_line(call, message: str) -> None:
    with pytest.raises(ValueError) as err:
        call()
    assert str(err.value).startswith(message) and "\n" not in str(err.value), str(err.value)


@pytest.mark.parametrize("value, step, k", [(0.05, 0.002, 25), (60.0, 0.05, 1200), (0.3, 0.05, 6), (86400, 1e-4, 864000000)])
def test_whole_multiple_returns_the_count(value: float, step: float, k: int) -> None:
    assert checks.whole_multiple(value, step, "t", step_key="dt", steps="period") == k


@pytest.mark.parametrize("value, message", [
    (0.07, "t: expected a whole number of periods (dt = 0.05 s), e.g. 0.05 or 0.1, got 0.07"),
    (1e-12, "t: expected at least one period (dt = 0.05 s), got 1e-12"),
    (1e308, "t: expected fewer than 2^53 periods (dt = 0.05 s), got 1e+308"),
    (2.0, "t: expected at most 1 s, got 2"),
])
def test_whole_multiple_refuses_rather_than_rounds(value: float, message: str) -> None:
    with pytest.raises(ValueError) as err:
        checks.whole_multiple(value, 0.05, "t", step_key="dt", steps="period", most=1.0 if value == 2.0 else None)
    assert str(err.value) == message


def test_validators_return_plain_values() -> None:
    assert checks.positive(np.float32(0.5), "k") == 0.5 and type(checks.positive(np.float32(0.5), "k")) is float
    assert checks.integer(np.int64(3), "k") == 3 and type(checks.integer(np.int64(3), "k")) is int
    assert checks.seed(2**63 - 1) == 2**63 - 1
    assert checks.array([[1, 2], [3, 4]], "a", (4,)).tolist() == [1, 2, 3, 4]
    assert checks.polygon([[0, 0], [1, 0], [1, 1], [0, 1]], "q").area == 1.0
