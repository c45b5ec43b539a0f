"""dcg.analysis.statistics against slow, obvious computations: the t statistic and Welch-Satterthwaite degrees of
freedom by formula, every split of the pooled seeds enumerated, Holm's step-down procedure as a loop."""

import itertools
import math

import pytest
from scipy import stats

from dcg.analysis.statistics import difference_p, holm, is_constant, permutation_p, tost_p, verdict, welch_p


def welch_by_formula(a, b, shift=0.0):
    """t and degrees of freedom of Welch's test of mean(a) - mean(b) = shift."""
    ma, mb = sum(a) / len(a), sum(b) / len(b)
    va = sum((x - ma) ** 2 for x in a) / (len(a) - 1) / len(a)
    vb = sum((x - mb) ** 2 for x in b) / (len(b) - 1) / len(b)
    t = (ma - mb - shift) / math.sqrt(va + vb)
    dof = (va + vb) ** 2 / (va**2 / (len(a) - 1) + vb**2 / (len(b) - 1))
    return t, dof


def enumerated_permutation_p(a, b):
    """Every split of the pooled values: twice the smaller share of splits at least as far out on one side."""
    pooled, n = list(a) + list(b), len(a)
    observed = sum(a) / len(a) - sum(b) / len(b)
    above = below = total = 0
    for chosen in itertools.combinations(range(len(pooled)), n):
        x = [pooled[i] for i in chosen]
        y = [pooled[i] for i in range(len(pooled)) if i not in chosen]
        diff = sum(x) / len(x) - sum(y) / len(y)
        total += 1
        above += diff >= observed - 1e-12
        below += diff <= observed + 1e-12
    return min(1.0, 2 * min(above, below) / total)


A = [0.41, 0.55, 0.30, 0.62, 0.47, 0.38]
B = [0.28, 0.35, 0.22, 0.40, 0.31]


def test_welch_p_is_the_two_sided_t_test_with_welch_satterthwaite_degrees_of_freedom():
    t, dof = welch_by_formula(A, B)
    assert welch_p(A, B) == pytest.approx(2 * stats.t.sf(abs(t), dof), rel=1e-10)
    assert welch_p([1.0, 1.0], [1.0, 1.0]) == 1.0 and welch_p([1.0, 1.0], [0.0, 0.0]) == 0.0


@pytest.mark.parametrize(
    "a, b",
    [(A, B), ([0.9, 0.8, 1.0, 0.95, 0.7], [0.0, 0.0, 0.0, 0.0]), ([0.0, 1.0, 1.0], [0.0, 0.0, 1.0, 1.0])],
)
def test_permutation_p_enumerates_every_split_where_they_are_few(a, b):
    assert permutation_p(a, b) == pytest.approx(enumerated_permutation_p(a, b), abs=1e-12)


def test_permutation_p_with_many_splits_is_seeded_and_close_to_the_exact_value():
    a, b = [0.3, 0.5, 0.4, 0.6, 0.45, 0.55, 0.35, 0.5], [0.2, 0.4, 0.3, 0.35, 0.25, 0.45, 0.3, 0.38]
    exact = enumerated_permutation_p(a, b)  # 12,870 splits
    sampled = permutation_p(a, b, resamples=2000, seed=3)
    assert sampled == permutation_p(a, b, resamples=2000, seed=3)
    assert sampled == pytest.approx(exact, abs=0.02) and sampled != exact


def test_difference_p_lets_the_permutation_test_decide_where_a_group_is_constant():
    assert difference_p(A, B)[2] == "welch"
    welch, permutation, decides = difference_p([0.9, 0.8, 1.0, 0.95, 0.7], [0.0] * 4)
    assert decides == "permutation" and permutation == pytest.approx(2 / 126)
    assert welch < permutation  # the one-sample test in disguise claims more than the data can show
    assert is_constant([0.5, 0.5]) and not is_constant([0.5, 0.6])


def test_tost_p_is_the_larger_of_two_one_sided_welch_tests():
    a, b, margin = [0.50, 0.56, 0.47, 0.52], [0.49, 0.45, 0.53, 0.50], 0.1
    t_low, dof = welch_by_formula(a, b, shift=-margin)
    t_high, _ = welch_by_formula(a, b, shift=margin)
    expected = max(stats.t.sf(t_low, dof), stats.t.cdf(t_high, dof))
    assert tost_p(a, b, margin) == pytest.approx(expected, rel=1e-10)
    assert tost_p([0.2, 0.2], [0.25, 0.25], 0.1) == 0.0 and tost_p([0.2, 0.2], [0.5, 0.5], 0.1) == 1.0
    with pytest.raises(ValueError, match="margin"):
        tost_p(a, b, 0.0)


def holm_by_step_down(pvalues, alpha):
    """Which hypotheses Holm rejects at alpha: smallest p first, against alpha / (m - rank), until one fails."""
    order = sorted(range(len(pvalues)), key=lambda i: pvalues[i])
    rejected = set()
    for rank, i in enumerate(order):
        if pvalues[i] >= alpha / (len(pvalues) - rank):
            break
        rejected.add(i)
    return rejected


@pytest.mark.parametrize(
    "pvalues", [[0.01, 0.04, 0.03, 0.005], [0.001, 0.2, 0.0125, 0.013, 0.5, 0.002], [0.3], [0.02, 0.02, 0.02]]
)
def test_holm_rejects_what_the_step_down_procedure_rejects_at_every_level(pvalues):
    adjusted = holm(pvalues)
    assert all(q >= p for p, q in zip(pvalues, adjusted, strict=True)) and max(adjusted) <= 1
    for alpha in (0.01, 0.025, 0.05, 0.1):
        assert {i for i, q in enumerate(adjusted) if q < alpha} == holm_by_step_down(pvalues, alpha)


def test_holm_by_hand():
    # sorted 0.005, 0.01, 0.03, 0.04 times 4, 3, 2, 1 = 0.02, 0.03, 0.06, 0.04; running maximum 0.02, 0.03, 0.06, 0.06
    assert holm([0.01, 0.04, 0.03, 0.005]) == pytest.approx([0.03, 0.06, 0.06, 0.02])
    with pytest.raises(ValueError, match="pvalues"):
        holm([0.1, 1.5])


def test_verdict_words_say_only_what_the_tests_show():
    assert verdict("greater", 0.1, 0.049) == "supported"
    assert verdict("greater", 0.1, 0.05) == "not decided"
    assert verdict("less", 0.1, 0.001) == "contradicted"
    assert verdict("less", -0.1, 0.001) == "supported"
    assert verdict("equal", 0.0, 0.9, 0.9, margin=0.1) == "not decided"  # failing to reject is not equivalence
    assert verdict("equal", 0.0, 0.9, 0.01, margin=0.1) == "supported (equivalent within ±0.1)"
    assert verdict("equal", 0.3, 0.001, 0.9, margin=0.1) == "contradicted (they differ)"
    assert verdict("equal", 0.05, 0.001, 0.01, margin=0.1) == "they differ, by less than 0.1"
    with pytest.raises(ValueError, match="tost_adjusted"):
        verdict("equal", 0.0, 0.5)
