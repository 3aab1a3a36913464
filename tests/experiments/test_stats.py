"""Intervals on the mean against scipy.stats.t.interval."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import stats

from covmj.experiments.stats import envelope, t_interval


@pytest.mark.parametrize("n", [2, 3, 4, 10, 15, 40])
@pytest.mark.parametrize("confidence", [0.9, 0.95, 0.99])
def test_t_interval_matches_scipy(n: int, confidence: float) -> None:
    rng = np.random.default_rng(n)
    for _ in range(5):
        x = rng.normal(rng.uniform(-5, 5), rng.uniform(0.1, 3), size=n)
        low, high = stats.t.interval(confidence, n - 1, loc=x.mean(), scale=stats.sem(x))
        iv = t_interval(x.tolist(), confidence)
        assert (iv.mean, iv.low, iv.high, iv.n) == pytest.approx((x.mean(), low, high, n), rel=1e-12)


def test_t_interval_is_wider_than_the_normal_approximation_for_four_runs() -> None:
    x = [1.0, 2.0, 4.0, 3.5]
    iv = t_interval(x)
    normal = 1.96 * np.std(x, ddof=1) / 2
    assert (iv.high - iv.mean) / normal == pytest.approx(3.182446 / 1.96, rel=1e-5)


def test_t_interval_drops_missing_values_and_has_no_bounds_below_two() -> None:
    assert t_interval([2.0, None, math.nan]).n == 1
    one = t_interval([2.0])
    assert one.mean == 2.0 and math.isnan(one.low) and math.isnan(one.high)
    assert t_interval([]).n == 0 and t_interval([]).format() == "–"
    assert t_interval([1.0, 3.0]).format() == f"2 [{2 - 12.706 :.3g}, {2 + 12.706:.3g}]"


def test_envelope_is_the_interval_at_every_time() -> None:
    rng = np.random.default_rng(7)
    curves = rng.normal(size=(6, 50))
    mean, lo, hi = envelope(curves)
    for k in (0, 17, 49):
        iv = t_interval(curves[:, k].tolist())
        assert (mean[k], lo[k], hi[k]) == pytest.approx((iv.mean, iv.low, iv.high), rel=1e-12)
    _, lo1, _ = envelope(curves[:1])
    assert np.isnan(lo1).all()


# ------------------------------------------------------------------------------------------------ proportions
@pytest.mark.parametrize("n", [1, 5, 10, 15, 100])
def test_clopper_pearson_matches_scipy_exact_binomial_interval(n: int) -> None:
    from covmj.experiments.stats import clopper_pearson

    for k in sorted({0, 1, n // 3, n // 2, n - 1, n} - {-1}):
        for confidence in (0.9, 0.95, 0.99):
            ref = stats.binomtest(k, n).proportion_ci(confidence_level=confidence, method="exact")
            iv = clopper_pearson(k, n, confidence)
            assert (iv.low, iv.high) == pytest.approx((ref.low, ref.high), rel=1e-9, abs=1e-12)
            assert iv.mean == k / n and iv.n == n and iv.method == "Clopper–Pearson"


def test_zero_of_ten_is_compatible_with_almost_a_third() -> None:
    from covmj.experiments.stats import clopper_pearson

    iv = clopper_pearson(0, 10)
    assert iv.low == 0 and iv.high == pytest.approx(0.3085, abs=1e-4)


def test_a_rate_target_is_judged_on_the_interval_not_the_point() -> None:
    from covmj.experiments.stats import clopper_pearson, rate_target

    assert rate_target(2, 100, 0.02) == "undecided"  # the point meets "<= 2 in 100", the interval reaches 7 %
    assert rate_target(0, 100, 0.02) == "undecided"  # 0 in 100: up to 3.6 %
    assert clopper_pearson(0, 200).high < 0.02 and rate_target(0, 200, 0.02) == "met"
    assert rate_target(44, 100, 0.02) == "exceeded"


def test_fisher_matches_scipy() -> None:
    from covmj.experiments.stats import fisher

    assert fisher(4, 15, 2, 100) == pytest.approx(stats.fisher_exact([[4, 11], [2, 98]]).pvalue)
    assert fisher(4, 15, 2, 100) < 0.01


# ------------------------------------------------------------------------------------------------ counts
@pytest.mark.parametrize("counts", [[0] * 10, [0, 1, 0, 0, 0, 0, 0, 0, 0, 0], [5, 6, 4, 7, 5, 6, 5, 4, 6, 6],
                                    [3], [0, 2, 1, 0, 3]])
@pytest.mark.parametrize("confidence", [0.9, 0.95])
def test_poisson_interval_is_exact_against_scipy_poisson(counts: list[int], confidence: float) -> None:
    # Garwood's interval: the bounds of the total's mean are where the tail probabilities equal (1 - c) / 2.
    from covmj.experiments.stats import poisson_interval

    iv = poisson_interval(counts, confidence)
    n, k, a = len(counts), sum(counts), (1 - confidence) / 2
    assert iv.mean == pytest.approx(k / n) and iv.n == n and iv.method == "exact Poisson"
    if k == 0:
        assert iv.low == 0
    else:
        assert stats.poisson.sf(k - 1, iv.low * n) == pytest.approx(a, rel=1e-9)  # P(X >= k) at the low bound
    assert stats.poisson.cdf(k, iv.high * n) == pytest.approx(a, rel=1e-9)  # P(X <= k) at the high bound


def test_no_count_in_ten_runs_is_not_certainty() -> None:
    from covmj.experiments.stats import poisson_interval

    iv = poisson_interval([0] * 10)
    assert iv.low == 0 and iv.high == pytest.approx(-math.log(0.025) / 10, rel=1e-9)  # 0.369 per run


def test_dispersion_test_matches_the_chi_square_index() -> None:
    from covmj.experiments.stats import dispersion_p

    x = np.array([38, 0, 0, 2, 0, 0, 1, 0, 0, 0])
    d = ((x - x.mean()) ** 2).sum() / x.mean()
    assert dispersion_p(x.tolist()) == pytest.approx(stats.chi2.sf(d, len(x) - 1))
    assert dispersion_p([5, 6, 4, 7, 5, 6, 5, 4, 6, 6]) > 0.5 and dispersion_p([0, 0, 0]) == 1.0


def test_negative_binomial_profile_interval_is_where_the_likelihood_ratio_reaches_chi_square() -> None:
    # The profile log-likelihood (size maximised at each mean, with scipy's nbinom) drops by chi2_1(0.95) / 2
    # at both bounds, and the interval holds the sample mean.
    from scipy import optimize

    from covmj.experiments.stats import count_interval, negative_binomial_interval

    x = np.array([38, 0, 0, 2, 0, 0, 1, 0, 5, 0])

    def profile(mu: float) -> float:
        f = lambda s: -stats.nbinom.logpmf(x, math.exp(s), math.exp(s) / (math.exp(s) + mu)).sum()  # noqa: E731
        return -optimize.minimize_scalar(f, bounds=(-8, 16), method="bounded", options={"xatol": 1e-9}).fun

    iv = negative_binomial_interval(x.tolist())
    assert iv.low < x.mean() < iv.high and iv.method == "negative binomial"
    top = profile(x.mean())
    for bound in (iv.low, iv.high):
        assert 2 * (top - profile(bound)) == pytest.approx(stats.chi2.ppf(0.95, 1), rel=1e-4)
    assert count_interval(x.tolist()).method == "negative binomial"  # overdispersed: the test picks it
    poisson = count_interval([5, 6, 4, 7, 5, 6, 5, 4, 6, 6])
    assert poisson.method == "exact Poisson"
    assert iv.high - iv.low > 2 * (count_interval([5] * 10).high - count_interval([5] * 10).low)
    assert count_interval([0, 7, 0]).method == "exact Poisson"  # 3 runs cannot identify a dispersion


# ------------------------------------------------------------------------------------------------ comparisons
def test_paired_comparison_matches_scipy() -> None:
    from covmj.experiments.stats import paired

    rng = np.random.default_rng(3)
    a = rng.normal(1.08, 0.01, 15)
    b = a + rng.normal(-0.004, 0.003, 15)
    c = paired(a.tolist(), b.tolist())
    d = a - b
    low, high = stats.t.interval(0.95, len(d) - 1, loc=d.mean(), scale=stats.sem(d))
    assert c.paired and c.n == 15 and c.test == "Wilcoxon signed-rank"
    assert (c.diff.mean, c.diff.low, c.diff.high) == pytest.approx((d.mean(), low, high), rel=1e-12)
    assert c.p == pytest.approx(stats.wilcoxon(a, b).pvalue, rel=1e-12)
    assert c.t_p == pytest.approx(stats.ttest_rel(a, b).pvalue, rel=1e-12)
    assert c.effect == pytest.approx(d.mean() / d.std(ddof=1))
    w = stats.wilcoxon(d)  # statistic = the smaller rank sum; rank-biserial = (W+ - W-) / (W+ + W-)
    total = 15 * 16 / 2
    assert abs(c.rank_biserial) == pytest.approx((total - 2 * w.statistic) / total)


def test_paired_drops_incomplete_pairs_and_gives_p_one_without_differences() -> None:
    from covmj.experiments.stats import paired

    c = paired([1.0, 2.0, math.nan, 4.0], [1.0, 2.0, 3.0, 4.0])
    assert c.n == 3 and c.p == 1.0 and c.diff.mean == 0
    with pytest.raises(ValueError, match="one length"):
        paired([1.0], [1.0, 2.0])


def test_welch_matches_scipy_and_hedges_g() -> None:
    from covmj.experiments.stats import welch

    rng = np.random.default_rng(5)
    a, b = rng.normal(0, 1, 12), rng.normal(0.8, 2, 9)
    c = welch(a.tolist(), b.tolist())
    ref = stats.ttest_ind(a, b, equal_var=False)
    ci = ref.confidence_interval(0.95)
    assert not c.paired and c.test == "Welch's t"
    assert c.p == pytest.approx(ref.pvalue) and (c.diff.low, c.diff.high) == pytest.approx((ci.low, ci.high))
    pooled = math.sqrt((11 * a.var(ddof=1) + 8 * b.var(ddof=1)) / 19)
    assert c.effect == pytest.approx((a.mean() - b.mean()) / pooled * (1 - 3 / (4 * 21 - 9)))


def test_compare_pairs_on_shared_seeds_and_falls_back_to_welch() -> None:
    from covmj.experiments.stats import compare

    a, b = [1.0, 2.0, 3.0, 4.0], [1.5, 2.1, 3.3, 4.2]
    assert compare(a, b, [0, 1, 2, 3], [3, 2, 1, 0]).paired
    assert compare(a, b[::-1], [0, 1, 2, 3], [3, 2, 1, 0]).diff.mean == pytest.approx(-0.275)
    assert not compare(a, b, [0, 1, 2, 3], [10, 11, 12, 13]).paired
    assert not compare(a, b).paired


def test_intervals_clip_to_what_the_quantity_can_be_and_show_enough_digits() -> None:
    iv = t_interval([0.0, 0.0, 0.0, 0.3])
    assert iv.low < 0 and iv.clip(0.0).low == 0.0 and iv.clip(0.0).high == iv.high
    assert t_interval([1.0834, 1.0831, 1.0829, 1.0840]).text() == "1.0834 [1.0826, 1.0841]"
    assert t_interval([5.0, 5.0]).text() == "5.00 [5.00, 5.00]"
    assert t_interval([39.2]).text() == "39.2"
