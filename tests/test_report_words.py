"""The report says in words what its seeds cannot show: the smallest p a number of seeds allows
(from scipy's exact Mann-Whitney distribution) and how many seeds can give p < 0.05 and `*`;
and what "never" in the reach column means at the panel's budget."""

from __future__ import annotations

import math

import pytest
from scipy.special import comb

from gesp_evo.analysis.stats import seeds_for, smallest_p
from gesp_evo.analysis.summary import VariantSummary
from gesp_evo.analysis.tables import markdown_table, never_note, seeds_note


def row(variant: str, finals: list[float], reach: float = math.nan) -> VariantSummary:
    n = len(finals)
    return VariantSummary(variant=variant, runs=n, evaluations=[100] * n, stopped_share=0.0,
                          steps_per_eval=4000.0, final_train=finals, reeval=finals,
                          ratio_total=1.0, ratio_per_seed=1.0, p_train=1.0, p_reeval=1.0,
                          steps_ratio=1.0, reach=reach)


@pytest.mark.parametrize(("n", "m"), [(1, 1), (2, 2), (2, 3), (3, 3), (4, 4), (5, 5), (3, 7)])
def test_the_smallest_p_is_two_orderings_of_all_the_exact_tests_count(n, m):
    # samples wholly apart: 2 of the C(n + m, n) equally likely orderings are as extreme
    assert smallest_p(n, m) == pytest.approx(min(1.0, 2 / comb(n + m, n, exact=True)))
    with pytest.raises(ValueError, match="at least one"):
        smallest_p(0, 2)


def test_seeds_per_arm_for_a_level_are_the_fewest_whose_smallest_p_is_below_it():
    assert seeds_for(0.05) == 4  # 3 per arm: 2/20 = 0.1; 4: 2/70 = 0.029
    assert seeds_for(0.01) == 5  # 2/252 = 0.0079
    assert seeds_for(0.5) == 2  # 2/6
    with pytest.raises(ValueError, match="alpha"):
        seeds_for(0.0)


def test_two_seeds_per_arm_say_they_cannot_tell_the_arms_apart():
    rows = [row("standard", [23.0, 24.6]), row("gesp_simple", [17.0, 19.2]),
            row("problem_specific", [12.0, 14.0])]
    assert seeds_note(rows, "standard") == [
        "", "2 seeds per arm cannot tell these arms apart: the smallest p they allow is 0.33 "
        "(exact two-sided Mann-Whitney), so a p here says nothing either way. Run 4 seeds per "
        "arm for p < 0.05 (5 for `*`, p < 0.01)."]


def test_four_seeds_say_they_cannot_give_the_tables_star_and_five_say_nothing():
    four = [row("standard", [1.0, 2.0, 3.0, 4.0]), row("gesp", [5.0, 6.0, 7.0, 8.0])]
    assert seeds_note(four, "standard") == [
        "", "4 seeds per arm cannot give `*` (p < 0.01): the smallest p they allow is 0.029 "
        "(exact two-sided Mann-Whitney). Run 5 seeds per arm for it."]
    five = [row("standard", [1.0] * 5), row("gesp", [2.0] * 5)]
    assert seeds_note(five, "standard") == []


def test_unequal_seed_counts_name_the_arms():
    rows = [row("standard", [1.0, 2.0]), row("gesp", [3.0, 4.0, 5.0]), row("ps", [3.0, 4.0])]
    assert seeds_note(rows, "standard") == [
        "", "3 seeds of `gesp` against 2 of `standard` cannot tell them apart: the smallest p "
        "they allow is 0.2 (exact two-sided Mann-Whitney), so a p here says nothing either way. "
        "Run 4 seeds per arm for p < 0.05 (5 for `*`, p < 0.01).",
        "", "2 seeds per arm cannot tell these arms apart: the smallest p they allow is 0.33 "
        "(exact two-sided Mann-Whitney), so a p here says nothing either way. Run 4 seeds per "
        "arm for p < 0.05 (5 for `*`, p < 0.01)."]


def test_never_says_what_it_means_at_this_budget():
    rows = [row("standard", [23.0, 24.6], reach=1.0), row("gesp_simple", [19.2, 17.0]),
            row("ps", [30.0, 31.0], reach=0.4)]
    assert never_note(rows, "standard", 400_000.0) == [
        "", "`gesp_simple` never: the median best eligible f of its 2 runs does not reach 23.8, "
        "`standard`'s final median, within all 400,000 steps of this budget (its runs end at "
        "17 and 19.2)."]
    many = [row("standard", [1.0] * 6, reach=1.0), row("gesp", [0.5] * 6)]
    assert never_note(many, "standard", 1000.0) == [
        "", "`gesp` never: the median best eligible f of its 6 runs does not reach 1, "
        "`standard`'s final median, within all 1,000 steps of this budget."]


def test_the_table_carries_both_sentences_under_it():
    rows = [row("standard", [23.0, 24.6], reach=1.0), row("gesp_simple", [17.0, 19.2])]
    md = markdown_table("lsystem", 400_000.0, rows, "standard")
    assert md.endswith("\n\n2 seeds per arm cannot tell these arms apart: the smallest p they "
                       "allow is 0.33 (exact two-sided Mann-Whitney), so a p here says nothing "
                       "either way. Run 4 seeds per arm for p < 0.05 (5 for `*`, p < 0.01).\n\n"
                       "`gesp_simple` never: the median best eligible f of its 2 runs does not "
                       "reach 23.8, `standard`'s final median, within all 400,000 steps of this "
                       "budget (its runs end at 17 and 19.2).\n")
