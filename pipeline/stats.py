"""Paired comparisons of two evaluations of the same examples: McNemar's exact test (shell, right or wrong), and
for chess's per-example scores in [0, 1] the Wilcoxon signed-rank test and a sign-flip permutation test of the
mean difference, and for chess how each board moved between rejected and accepted."""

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


WILCOXON = "Wilcoxon signed-rank (two-sided, zero differences dropped, normal approximation with tie correction)"


def paired_wilcoxon(before: list[float], after: list[float]) -> dict:
    """Two-sided Wilcoxon signed-rank test of paired per-example scores (chess per-square or changed-square).

    Examples whose two scores are equal carry no information about the direction and are dropped (Wilcoxon's own
    treatment); ranks of tied differences are averaged and the normal approximation corrects for ties, which
    are common here (many boards differ by exactly one square). With no non-zero difference p is 1.
    """
    from scipy.stats import rankdata, wilcoxon

    if len(before) != len(after):
        raise ValueError(f"paired scores differ in length: {len(before)} vs {len(after)}")
    differences = [a - b for b, a in zip(before, after)]
    improved = sum(1 for d in differences if d > 0)
    worsened = sum(1 for d in differences if d < 0)
    mean = sum(differences) / len(differences) if differences else 0.0
    if improved + worsened == 0:
        p_value = 1.0
    else:
        p_value = float(wilcoxon(differences, zero_method="wilcox", correction=False, method="approx").pvalue)
    # the direction the test measures: the mean can rise while the ranks lean the other way
    nonzero = [d for d in differences if d != 0]
    ranks = rankdata([abs(d) for d in nonzero]) if nonzero else []
    positive = float(sum(rank for rank, d in zip(ranks, nonzero) if d > 0))
    negative = float(sum(rank for rank, d in zip(ranks, nonzero) if d < 0))
    return {"improved": improved, "worsened": worsened, "count": len(differences), "mean_difference": mean,
            "positive_rank_sum": positive, "negative_rank_sum": negative, "p_value": min(1.0, p_value),
            "test": WILCOXON}


def rank_lean(test: dict) -> str | None:
    """Which way a paired_wilcoxon record's signed ranks lean (`after`, `before` or `neither`): the direction its
    two-sided p is for. None for a record without the rank sums (written before they were)."""
    if "positive_rank_sum" not in test:
        return None
    positive, negative = test["positive_rank_sum"], test["negative_rank_sum"]
    return "after" if positive > negative else "before" if negative > positive else "neither"


SIGN_FLIP = "paired sign-flip permutation test of the mean difference (two-sided, {resamples:,} resamples, seed {seed})"


def paired_mean_test(before: list[float], after: list[float], resamples: int = 9999, seed: int = 0) -> dict:
    """Two-sided permutation test of the mean paired difference: under the null hypothesis each example's two
    scores are exchangeable, so each difference keeps its size and takes either sign.

    The benchmark's accuracy is a mean over examples, and this tests that mean. Wilcoxon's signed-rank test asks
    instead whether differences lean one way by rank: a change that turns a few invalid boards (0 on every square)
    into good ones and costs many others a square moves the mean a lot and the ranks little, so the two can
    disagree. Random resamples with a fixed seed, so a rerun gives the same p; two-sided, p is at least
    2 / (resamples + 1) (exact enumeration where the sign patterns are fewer than the resamples).
    """
    import numpy as np
    from scipy.stats import permutation_test

    if len(before) != len(after):
        raise ValueError(f"paired scores differ in length: {len(before)} vs {len(after)}")
    before, after = np.asarray(before, dtype=float), np.asarray(after, dtype=float)
    differences = after - before
    mean = float(differences.mean()) if differences.size else 0.0
    if not differences.any():
        p_value = 1.0
    else:
        result = permutation_test((before, after), lambda x, y, axis: np.mean(y - x, axis=axis),
                                  permutation_type="samples", vectorized=True, n_resamples=resamples,
                                  alternative="two-sided",
                                  random_state=np.random.default_rng(seed))
        p_value = float(result.pvalue)
    return {"count": int(differences.size), "mean_difference": mean, "p_value": min(1.0, p_value),
            "test": SIGN_FLIP.format(resamples=resamples, seed=seed)}


def paired_scores(before: dict[str, float | None], after: dict[str, float | None]) -> tuple[list[float], list[float]]:
    """Scores keyed by example id, in the order of `before`; examples scored None in either run are left out
    (a board with no changed square has no changed-square score). Both runs must hold the same examples."""
    if set(before) != set(after):
        missing = sorted(set(before) ^ set(after))
        raise ValueError(f"the two runs hold different examples (e.g. {missing[0]!r})")
    keys = [k for k in before if before[k] is not None and after[k] is not None]
    return [float(before[k]) for k in keys], [float(after[k]) for k in keys]


def board_transitions(before: dict[str, tuple[bool, float]], after: dict[str, tuple[bool, float]],
                      reads: dict[str, tuple[int, int]] | None = None) -> dict:
    """How paired chess answers moved between two runs, given (accepted by the evaluator, per-square score) per
    example id: `made_valid` (rejected before, accepted after), `made_invalid` (the reverse), `both_invalid`, and
    of the boards accepted in both runs the `better`, `worse` and `same` per-square scores.

    A rejected board scores 0 on every square, so a gain from mending rejected boards and one on boards that were
    already valid move the mean alike; these counts tell them apart. Given `reads` (per example id, how many
    actions the answer restates right before and after), `reading` splits the better and the worse boards by
    whether the answer after restates `more`, `fewer` or the `same` number of them right: reading the actions
    apart from writing the board. Both runs must hold the same examples."""
    pairs_before, pairs_after = paired_outcomes(before, after)
    counts = dict.fromkeys(("made_valid", "made_invalid", "both_invalid", "better", "worse", "same"), 0)
    reading = {moved: dict.fromkeys(("more", "fewer", "same"), 0) for moved in ("better", "worse")}
    for key, (was_valid, was), (is_valid, now) in zip(before, pairs_before, pairs_after):
        if was_valid != is_valid:
            counts["made_valid" if is_valid else "made_invalid"] += 1
        elif not is_valid:
            counts["both_invalid"] += 1
        else:
            moved = "better" if now > was else "worse" if now < was else "same"
            counts[moved] += 1
            if reads is not None and moved != "same":
                read_before, read_after = reads[key]
                reading[moved]["more" if read_after > read_before else "fewer" if read_after < read_before
                               else "same"] += 1
    return {**counts, "count": len(pairs_before), **({"reading": reading} if reads is not None else {})}
