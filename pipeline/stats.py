"""Paired comparison of two evaluations of the same examples (McNemar's exact test)."""

from __future__ import annotations

from scipy.stats import binomtest


def mcnemar_exact(before: list[bool], after: list[bool]) -> dict:
    """Two-sided exact McNemar test on paired per-example outcomes.

    Only the discordant pairs count: `gained` (wrong before, right after) and `lost` (right before, wrong after);
    under the null hypothesis each discordant pair is a fair coin, so p is the binomial test of gained out of
    gained + lost at 1/2. With no discordant pair the two runs agree everywhere and p is 1.
    """
    if len(before) != len(after):
        raise ValueError(f"paired outcomes differ in length: {len(before)} vs {len(after)}")
    gained = sum(1 for b, a in zip(before, after) if a and not b)
    lost = sum(1 for b, a in zip(before, after) if b and not a)
    discordant = gained + lost
    p_value = binomtest(gained, discordant, 0.5, alternative="two-sided").pvalue if discordant else 1.0
    return {"gained": gained, "lost": lost, "count": len(before), "p_value": float(min(1.0, p_value))}


def paired_outcomes(before: dict[str, bool], after: dict[str, bool]) -> tuple[list[bool], list[bool]]:
    """Outcomes keyed by example id, in the order of `before`; both runs must hold the same examples."""
    if set(before) != set(after):
        missing = sorted(set(before) ^ set(after))
        raise ValueError(f"the two runs hold different examples (e.g. {missing[0]!r})")
    keys = list(before)
    return [before[k] for k in keys], [after[k] for k in keys]
