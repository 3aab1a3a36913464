"""Statistics that fit the data: t-intervals on means, exact intervals for proportions and counts, paired tests.

| quantity                         | interval / test                                                            |
|----------------------------------|----------------------------------------------------------------------------|
| a mean over seeds (H, clearance) | Student's t: t_{(1+c)/2, n-1} s / sqrt(n) (n is small; 1.6x the normal at n = 4) |
| runs with contact, k of n        | Clopper-Pearson (exact binomial): 0 of 10 is [0, 0.31], not "0 [0, 0]"     |
| onsets (or encounters) per run   | exact Poisson (Garwood) on the total; negative binomial (profile likelihood) where the counts are overdispersed (dispersion test p < 0.05, at least 8 runs): one run with 38 onsets and nine with none are not Poisson |
| A against B on shared seeds      | paired: mean difference with its t-interval, Wilcoxon signed-rank p, d_z   |
| A against B on other seeds       | Welch's t (difference interval, p) and Hedges' g                           |
| two proportions                  | Fisher's exact test                                                        |

Every interval is an ``Interval`` (mean, low, high, n = the number of values it used, method). Fewer than
two finite samples give a t-interval without bounds (NaN). ``Interval.clip`` cuts an interval to what the
quantity can be (a distance is not negative, a time not past the run, H / bound not below 1).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Sequence

import numpy as np
from scipy import optimize, stats

from covmj.metrics.curves import envelope as curves_envelope

T, CLOPPER_PEARSON, POISSON, NEG_BINOMIAL = "t", "Clopper–Pearson", "exact Poisson", "negative binomial"


@dataclass(frozen=True)
class Interval:
    mean: float
    low: float
    high: float
    n: int
    method: str = T

    def format(self, digits: int = 3) -> str:
        """``mean [low, high]`` with ``digits`` significant digits (just the mean when there is no interval)."""
        if self.n == 0:
            return "–"
        m = f"{self.mean:.{digits}g}"
        if math.isnan(self.low):
            return m
        return f"{m} [{self.low:.{digits}g}, {self.high:.{digits}g}]"

    def text(self, at_least: int = 3) -> str:
        """``mean [low, high]`` with as many decimals as the interval's width needs (down to the first
        significant digit of the half-width, at least ``at_least`` significant digits of the mean)."""
        if self.n == 0:
            return "–"
        d = decimals(self.mean, self.low, self.high, at_least)
        m = f"{self.mean:.{d}f}"
        if math.isnan(self.low):
            return m
        return f"{m} [{self.low:.{d}f}, {self.high:.{d}f}]"

    def clip(self, low: float = -math.inf, high: float = math.inf) -> "Interval":
        """The interval cut to ``[low, high]``, where the quantity lives (the mean lies there already)."""
        if math.isnan(self.low):
            return self
        return replace(self, low=min(max(self.low, low), high), high=max(min(self.high, high), low))


def decimals(mean: float, low: float, high: float, at_least: int = 3) -> int:
    """Decimals that reach the half-width's first significant digit and ``at_least`` digits of the mean (at most 6)."""
    out = 0
    if math.isfinite(mean) and mean != 0:
        out = at_least - 1 - math.floor(math.log10(abs(mean)))
    if math.isfinite(low) and math.isfinite(high) and high > low:
        out = max(out, -math.floor(math.log10((high - low) / 2)))
    return int(min(max(out, 0), 6))


def _finite(samples: Sequence[float | None]) -> np.ndarray:
    x = np.asarray([s for s in samples if s is not None], dtype=float)
    return x[np.isfinite(x)]


def t_interval(samples: Sequence[float | None], confidence: float = 0.95) -> Interval:
    """Return the mean of the finite ``samples`` and its two-sided t-interval."""
    x = _finite(samples)
    n = len(x)
    if n == 0:
        return Interval(math.nan, math.nan, math.nan, 0)
    mean = float(x.mean())
    if n < 2:
        return Interval(mean, math.nan, math.nan, n)
    half = float(stats.t.ppf(0.5 + confidence / 2, n - 1) * x.std(ddof=1) / math.sqrt(n))
    return Interval(mean, mean - half, mean + half, n)


def envelope(curves: np.ndarray, confidence: float = 0.95) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Return the pointwise mean and t-interval bounds of ``curves`` (runs x time); NaN bounds for one run."""
    return curves_envelope(curves, confidence)


# ------------------------------------------------------------------------------------------------ proportions
def clopper_pearson(k: int, n: int, confidence: float = 0.95) -> Interval:
    """The proportion k / n with its exact (Clopper-Pearson) interval: beta quantiles, 0 and 1 at the ends."""
    if n <= 0:
        return Interval(math.nan, math.nan, math.nan, 0, CLOPPER_PEARSON)
    if not 0 <= k <= n:
        raise ValueError(f"k: expected an integer in [0, {n}], got {k}")
    a = (1 - confidence) / 2
    low = 0.0 if k == 0 else float(stats.beta.ppf(a, k, n - k + 1))
    high = 1.0 if k == n else float(stats.beta.ppf(1 - a, k + 1, n - k))
    return Interval(k / n, low, high, n, CLOPPER_PEARSON)


def rate_target(k: int, n: int, target: float, confidence: float = 0.95) -> str:
    """Judge "a rate of at most ``target``" on the exact interval of k in n, not on k / n.

    "met" when the whole interval lies at or below ``target``, "exceeded" when it lies above, otherwise
    "undecided" (the runs are compatible with either: 0 in 100 has an upper bound of 3.6 %).
    """
    iv = clopper_pearson(k, n, confidence)
    if iv.high <= target:
        return "met"
    if iv.low > target:
        return "exceeded"
    return "undecided"


def fisher(k1: int, n1: int, k2: int, n2: int) -> float:
    """Two-sided p of Fisher's exact test: k1 of n1 against k2 of n2."""
    return float(stats.fisher_exact([[k1, n1 - k1], [k2, n2 - k2]]).pvalue)


# ------------------------------------------------------------------------------------------------ counts
def poisson_interval(counts: Sequence[float], confidence: float = 0.95) -> Interval:
    """Mean count per run with the exact (Garwood) Poisson interval of the total: chi-square quantiles."""
    x = _finite(counts)
    n = len(x)
    if n == 0:
        return Interval(math.nan, math.nan, math.nan, 0, POISSON)
    k = float(x.sum())
    a = (1 - confidence) / 2
    low = 0.0 if k == 0 else float(stats.chi2.ppf(a, 2 * k)) / 2
    high = float(stats.chi2.ppf(1 - a, 2 * k + 2)) / 2
    return Interval(k / n, low / n, high / n, n, POISSON)


def dispersion_p(counts: Sequence[float]) -> float:
    """p of the index-of-dispersion test (sum (x - mean)^2 / mean ~ chi^2_{n-1} for Poisson counts), one-sided
    for overdispersion; 1 when there is nothing to test (fewer than two runs, or no count at all)."""
    x = _finite(counts)
    if len(x) < 2 or x.mean() == 0:
        return 1.0
    d = float(((x - x.mean()) ** 2).sum() / x.mean())
    return float(stats.chi2.sf(d, len(x) - 1))


def _nb_loglik(x: np.ndarray, mu: float, log_size: float) -> float:
    r = math.exp(log_size)
    return float(stats.nbinom.logpmf(x, r, r / (r + mu)).sum())


def _nb_profile(x: np.ndarray, mu: float) -> float:
    """The negative binomial log-likelihood at mean ``mu``, maximised over the size (dispersion)."""
    best = optimize.minimize_scalar(lambda s: -_nb_loglik(x, mu, s), bounds=(-8.0, 16.0), method="bounded",
                                    options={"xatol": 1e-7})
    return max(-float(best.fun), _nb_loglik(x, mu, 16.0))  # the Poisson end of the range, in case it is best


def negative_binomial_interval(counts: Sequence[float], confidence: float = 0.95) -> Interval:
    """Mean count per run with the profile-likelihood interval of a negative binomial (size profiled out).

    The bounds are where twice the log-likelihood ratio of the mean reaches chi^2_1's ``confidence`` quantile.
    """
    x = _finite(counts)
    n = len(x)
    if n == 0:
        return Interval(math.nan, math.nan, math.nan, 0, NEG_BINOMIAL)
    mean = float(x.mean())
    if mean == 0:
        return poisson_interval(x, confidence)
    top = _nb_profile(x, mean)
    cut = float(stats.chi2.ppf(confidence, 1)) / 2

    def gap(mu: float) -> float:
        return top - _nb_profile(x, mu) - cut

    low = optimize.brentq(gap, mean * 1e-9, mean, xtol=1e-10 * mean)
    hi_end = mean * 2
    while gap(hi_end) < 0:
        hi_end *= 2
    high = optimize.brentq(gap, mean, hi_end, xtol=1e-10 * mean)
    return Interval(mean, float(low), float(high), n, NEG_BINOMIAL)


NB_MIN_RUNS = 8  # fewer runs leave the negative binomial's dispersion unidentified (3 runs: bounds of 1e7)


def count_interval(counts: Sequence[float], confidence: float = 0.95, overdispersed_below: float = 0.05) -> Interval:
    """Exact Poisson, or negative binomial where the dispersion test rejects Poisson (p < ``overdispersed_below``)
    on at least ``NB_MIN_RUNS`` runs."""
    if len(_finite(counts)) >= NB_MIN_RUNS and dispersion_p(counts) < overdispersed_below:
        return negative_binomial_interval(counts, confidence)
    return poisson_interval(counts, confidence)


# ------------------------------------------------------------------------------------------------ two groups
@dataclass(frozen=True)
class Comparison:
    """A against B: the mean difference A - B with its t-interval, a p-value and an effect size.

    ``paired``: seeds matched (``n`` pairs; ``p`` is the Wilcoxon signed-rank test's, ``t_p`` the paired t's,
    ``effect`` Cohen's d_z = mean / sd of the differences, ``rank_biserial`` the matched-pairs rank-biserial
    correlation). Unpaired: ``n`` = (n_a, n_b) summed, ``p`` = ``t_p`` Welch's, ``effect`` Hedges' g.
    """

    paired: bool
    n: int
    mean_a: float
    mean_b: float
    diff: Interval
    p: float
    t_p: float
    effect: float
    rank_biserial: float = math.nan

    @property
    def test(self) -> str:
        return "Wilcoxon signed-rank" if self.paired else "Welch's t"


def paired(a: Sequence[float], b: Sequence[float], confidence: float = 0.95) -> Comparison:
    """Compare matched values (same seed, same start): pairs with a non-finite member are dropped.

    Wilcoxon's test drops zero differences (scipy's default ``zero_method="wilcox"``); when every
    difference is zero there is nothing to test and p = 1.
    """
    if len(a) != len(b):
        raise ValueError(f"paired: expected two sequences of one length, got {len(a)} and {len(b)}")
    xa, xb = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    keep = np.isfinite(xa) & np.isfinite(xb)
    xa, xb = xa[keep], xb[keep]
    d = xa - xb
    n = len(d)
    diff = t_interval(d.tolist(), confidence)
    if n < 2:
        return Comparison(True, n, float(np.mean(xa)) if n else math.nan, float(np.mean(xb)) if n else math.nan,
                          diff, math.nan, math.nan, math.nan)
    nonzero = d[d != 0]
    if len(nonzero) == 0:
        p = t_p = 1.0
        rb = 0.0
    else:
        p = float(stats.wilcoxon(d).pvalue)
        ranks = stats.rankdata(np.abs(nonzero))
        rb = float((ranks[nonzero > 0].sum() - ranks[nonzero < 0].sum()) / ranks.sum())
    sd = float(d.std(ddof=1))
    if len(nonzero):
        t_p = float(stats.ttest_rel(xa, xb).pvalue) if sd > 0 else 0.0
    dz = float(d.mean() / sd) if sd > 0 else (0.0 if d.mean() == 0 else math.copysign(math.inf, d.mean()))
    return Comparison(True, n, float(xa.mean()), float(xb.mean()), diff, p, t_p, dz, rb)


def welch(a: Sequence[float], b: Sequence[float], confidence: float = 0.95) -> Comparison:
    """Compare unmatched values: Welch's difference interval (Welch-Satterthwaite df), p and Hedges' g."""
    xa, xb = _finite(a), _finite(b)
    na, nb = len(xa), len(xb)
    ma = float(xa.mean()) if na else math.nan
    mb = float(xb.mean()) if nb else math.nan
    if min(na, nb) < 2:
        return Comparison(False, na + nb, ma, mb, Interval(ma - mb, math.nan, math.nan, na + nb), math.nan,
                          math.nan, math.nan)
    va, vb = xa.var(ddof=1) / na, xb.var(ddof=1) / nb
    se = math.sqrt(va + vb)
    if se == 0:
        diff = Interval(ma - mb, ma - mb, ma - mb, na + nb)
        p = 1.0 if ma == mb else 0.0
    else:
        df = (va + vb) ** 2 / (va ** 2 / (na - 1) + vb ** 2 / (nb - 1))
        half = float(stats.t.ppf(0.5 + confidence / 2, df)) * se
        diff = Interval(ma - mb, ma - mb - half, ma - mb + half, na + nb)
        p = float(stats.ttest_ind(xa, xb, equal_var=False).pvalue)
    pooled = math.sqrt(((na - 1) * xa.var(ddof=1) + (nb - 1) * xb.var(ddof=1)) / (na + nb - 2))
    g = (ma - mb) / pooled * (1 - 3 / (4 * (na + nb) - 9)) if pooled > 0 else 0.0
    return Comparison(False, na + nb, ma, mb, diff, p, p, float(g))


def compare(a: Sequence[float], b: Sequence[float], seeds_a: Sequence[int] | None = None,
            seeds_b: Sequence[int] | None = None, confidence: float = 0.95) -> Comparison:
    """Paired on the seeds both have when seeds are given and at least two are shared; Welch's otherwise."""
    if seeds_a is not None and seeds_b is not None:
        ia = {s: v for s, v in zip(seeds_a, a)}
        ib = {s: v for s, v in zip(seeds_b, b)}
        shared = sorted(set(ia) & set(ib))
        if len(shared) >= 2:
            return paired([ia[s] for s in shared], [ib[s] for s in shared], confidence)
    return welch(a, b, confidence)


def format_p(p: float) -> str:
    """A p-value as a reader wants it: two significant digits, ``< 0.001`` below that."""
    if not math.isfinite(p):
        return "–"
    return "< 0.001" if p < 0.001 else f"{p:.2g}"
