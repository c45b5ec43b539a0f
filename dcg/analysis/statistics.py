"""The tests of a confirmatory comparison over seeds: Welch, a permutation test, TOST, Holm's correction, verdicts.

What ``docs/preregistration.md`` declares, one function each, so that ``recipes/verdicts.py claims=confirm`` only
puts them together:

* :func:`welch_p`: Welch's two-sided t-test of the difference in means (``scipy.stats.ttest_ind(equal_var=False)``).
* :func:`permutation_p`: a two-sided permutation test of the difference in means (``scipy.stats.permutation_test``;
  exact, every split enumerated, where there are no more distinct splits than resamples).
* :func:`difference_p`: the p that decides a difference: Welch's, or the permutation test's where a group is
  constant (Welch's test then is a one-sample test of the other group in disguise).
* :func:`tost_p`: two one-sided Welch tests of equivalence within ``±margin``.
* :func:`holm`: Holm-Bonferroni adjusted p-values over a family.
* :func:`verdict`: the word a claim gets from its adjusted p-values, saying only what the tests show.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from scipy import stats

__all__ = ["difference_p", "holm", "is_constant", "permutation_p", "tost_p", "verdict", "welch_p"]


def _values(name: str, x: Sequence[float]) -> np.ndarray:
    array = np.asarray(x, dtype=np.float64)
    if array.ndim != 1 or len(array) < 2 or not np.isfinite(array).all():
        raise ValueError(f"{name} must hold at least 2 finite values (one per seed), got {list(x)!r}.")
    return array


def is_constant(x: Sequence[float]) -> bool:
    """Whether every value of ``x`` is the same (a group whose variance is 0).

    Examples:
        >>> is_constant([0.0, 0.0, 0.0]), is_constant([0.0, 0.1])
        (True, False)
    """
    array = np.asarray(x, dtype=np.float64)
    return bool(np.all(array == array[0]))


def welch_p(a: Sequence[float], b: Sequence[float]) -> float:
    """Welch's two-sided t-test of ``mean(a) == mean(b)``.

    Two constant groups give ``1.0`` if they are equal and ``0.0`` if not (the limit of the test as both variances
    go to 0); one constant group gives scipy's value, a one-sample test of the other group (see
    :func:`difference_p`).

    Examples:
        >>> round(welch_p([1.0, 2.0, 3.0], [4.0, 5.0, 6.0]), 4)
        0.0213
    """
    a, b = _values("a", a), _values("b", b)
    if is_constant(a) and is_constant(b):
        return 1.0 if a[0] == b[0] else 0.0
    return float(stats.ttest_ind(a, b, equal_var=False).pvalue)


def permutation_p(a: Sequence[float], b: Sequence[float], *, resamples: int = 100_000, seed: int = 0) -> float:
    """A two-sided permutation test of the difference in means between ``a`` and ``b``.

    Every split of the pooled values into groups of ``len(a)`` and ``len(b)`` is as likely under the null; the
    two-sided p is twice the smaller of the shares of splits whose mean difference is at least, or at most, the
    observed one (scipy's convention), clipped at 1. Where there are at most
    ``resamples`` distinct splits all are enumerated (an exact test); otherwise ``resamples`` random splits from a
    generator seeded with ``seed`` are drawn and the observed split is counted among them (scipy's
    ``permutation_test``).

    Args:
        a, b (sequence of float): one value per seed.

    Keyword Args:
        resamples (int): random splits where enumerating them all would take more. Default ``100_000``.
        seed (int): the random generator's seed. Default ``0``.

    Examples:
        Five learning seeds against four that learn nothing: 2 of the 126 splits are as extreme.

        >>> round(permutation_p([0.9, 0.8, 1.0, 0.95, 0.7], [0.0, 0.0, 0.0, 0.0]), 4)
        0.0159
    """
    a, b = _values("a", a), _values("b", b)
    if is_constant(np.concatenate([a, b])):
        return 1.0

    def mean_difference(x: np.ndarray, y: np.ndarray, axis: int) -> np.ndarray:
        return np.mean(x, axis=axis) - np.mean(y, axis=axis)

    result = stats.permutation_test(
        (a, b),
        mean_difference,
        permutation_type="independent",
        vectorized=True,
        n_resamples=resamples,
        alternative="two-sided",
        rng=np.random.default_rng(seed),
    )
    return float(min(1.0, result.pvalue))


def difference_p(
    a: Sequence[float], b: Sequence[float], *, resamples: int = 100_000, seed: int = 0
) -> tuple[float, float, str]:
    """The p-values of "a and b differ": ``(welch, permutation, which decides)``.

    Welch's test decides, except where either group is constant: then the permutation test does.

    Examples:
        >>> welch, permutation, decides = difference_p([0.9, 0.8, 1.0, 0.95, 0.7], [0.0, 0.0, 0.0, 0.0])
        >>> decides, round(permutation, 4)
        ('permutation', 0.0159)
    """
    welch, permutation = welch_p(a, b), permutation_p(a, b, resamples=resamples, seed=seed)
    decides = "permutation" if is_constant(a) or is_constant(b) else "welch"
    return welch, permutation, decides


def tost_p(a: Sequence[float], b: Sequence[float], margin: float) -> float:
    """Two one-sided Welch tests (TOST) of equivalence: ``|mean(a) - mean(b)| < margin``.

    The null hypotheses are ``mean(a) - mean(b) <= -margin`` and ``mean(a) - mean(b) >= margin``; the p is the larger
    of their one-sided p-values, so a small p says the difference lies within ``±margin``. Where both groups are
    constant the difference is known exactly: ``0.0`` inside the margin, ``1.0`` outside (the limit of the tests as
    the variances go to 0).

    Args:
        a, b (sequence of float): one value per seed.
        margin (float): the equivalence margin, > 0.

    Examples:
        >>> round(tost_p([0.50, 0.52, 0.48, 0.51], [0.50, 0.49, 0.51, 0.50], margin=0.1), 6)
        0.000171
        >>> round(tost_p([0.1, 0.3, 0.2], [0.6, 0.8, 0.7], margin=0.1), 3)
        0.996
    """
    a, b = _values("a", a), _values("b", b)
    if not margin > 0:
        raise ValueError(f"margin must be > 0, got {margin!r}.")
    if is_constant(a) and is_constant(b):
        return 0.0 if abs(a[0] - b[0]) < margin else 1.0
    lower = stats.ttest_ind(a + margin, b, equal_var=False, alternative="greater").pvalue
    upper = stats.ttest_ind(a - margin, b, equal_var=False, alternative="less").pvalue
    return float(max(lower, upper))


def holm(pvalues: Sequence[float]) -> list[float]:
    """Holm-Bonferroni adjusted p-values, in the order given.

    Sorted ascending, the ``i``-th smallest of ``m`` p-values (``i`` from 1) is multiplied by ``m - i + 1``; the
    running maximum keeps the adjusted values in the same order as the raw ones, and they are clipped at 1. A
    hypothesis is rejected at familywise level ``alpha`` where its adjusted p is below ``alpha``.

    Examples:
        >>> holm([0.01, 0.04, 0.03, 0.005])
        [0.03, 0.06, 0.06, 0.02]
    """
    p = np.asarray(pvalues, dtype=np.float64)
    if p.ndim != 1 or not np.all((p >= 0) & (p <= 1)):
        raise ValueError(f"pvalues must be a list of numbers in [0, 1], got {list(pvalues)!r}.")
    m = len(p)
    order = np.argsort(p, kind="stable")
    scaled = np.maximum.accumulate(p[order] * (m - np.arange(m)))
    adjusted = np.empty(m)
    adjusted[order] = np.minimum(scaled, 1.0)
    return [round(float(x), 12) for x in adjusted]


def verdict(
    relation: str,
    difference: float,
    difference_adjusted: float,
    tost_adjusted: float | None = None,
    *,
    alpha: float = 0.05,
    margin: float | None = None,
) -> str:
    """The verdict of a claim "a ``relation`` b" from its Holm-adjusted p-values.

    * ``"greater"`` / ``"less"``: ``"supported"`` when the difference's adjusted p is below ``alpha`` and the
      difference has the claimed sign, ``"contradicted"`` when it is below ``alpha`` with the other sign, else
      ``"not decided"``.
    * ``"equal"``: ``"supported (equivalent within ±margin)"`` when the TOST's adjusted p is below ``alpha``,
      ``"contradicted (they differ)"`` when the difference's is, ``"they differ, by less than margin"`` when both
      are, else ``"not decided"``.

    Args:
        relation (str): ``"greater"``, ``"less"`` or ``"equal"``.
        difference (float): ``mean(a) - mean(b)``.
        difference_adjusted (float): the adjusted p of the difference (two-sided).
        tost_adjusted (float, optional): the adjusted TOST p; required for ``"equal"``.

    Keyword Args:
        alpha (float): the familywise level. Default ``0.05``.
        margin (float, optional): the equivalence margin, for the words of ``"equal"``.

    Examples:
        >>> verdict("greater", 0.2, 0.01), verdict("greater", -0.2, 0.01), verdict("less", -0.2, 0.3)
        ('supported', 'contradicted', 'not decided')
        >>> verdict("equal", 0.01, 0.8, 0.004, margin=0.1)
        'supported (equivalent within ±0.1)'
    """
    if relation in ("greater", "less"):
        if not difference_adjusted < alpha:
            return "not decided"
        claimed = difference > 0 if relation == "greater" else difference < 0
        return "supported" if claimed else "contradicted"
    if relation != "equal":
        raise ValueError(f"relation must be 'greater', 'less' or 'equal', got {relation!r}.")
    if tost_adjusted is None or math.isnan(tost_adjusted):
        raise ValueError("relation 'equal' needs the adjusted TOST p (tost_adjusted).")
    equivalent, differ = tost_adjusted < alpha, difference_adjusted < alpha
    if equivalent and differ:
        return f"they differ, by less than {margin:g}"
    if equivalent:
        return f"supported (equivalent within ±{margin:g})"
    return "contradicted (they differ)" if differ else "not decided"
