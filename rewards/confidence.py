"""95% intervals as MET-Bench defines them: Wilson for rates, normal clustered by example for square ratios.

Degenerate cases follow the evaluator: a rate over no examples has the Wilson interval (0, 0); a clustered
ratio with fewer than two clusters has no interval, and one with no cluster at all (e.g. no changed square
in any example) has no value either. "No value" and "no interval" are None (null in JSON).
"""

import math
from statistics import NormalDist

Z_95 = NormalDist().inv_cdf(0.975)


def wilson_half_width(successes: float, total: int, z: float = Z_95) -> tuple[float, float]:
    """(centre, half-width) of the Wilson score interval; (0, 0) when there is nothing to count."""
    if total <= 0:
        return 0.0, 0.0
    p = successes / total
    denominator = 1 + z * z / total
    centre = (p + z * z / (2 * total)) / denominator
    half = z * math.sqrt(max(0.0, p * (1 - p) / total + z * z / (4 * total * total))) / denominator
    return centre, half


def wilson_interval(successes: float, total: int, z: float = Z_95) -> tuple[float, float]:
    """Wilson score interval of a rate; (0, 0) when there is nothing to count."""
    centre, half = wilson_half_width(successes, total, z)
    return max(0.0, centre - half), min(1.0, centre + half)


def clustered_ratio(numerators: list[float], denominators: list[float], z: float = Z_95
                    ) -> tuple[float | None, float | None]:
    """Ratio of sums over clusters (examples) and the half-width of its cluster-robust normal interval.

    Only clusters with a positive denominator take part. The standard error is the usual ratio-estimator one,
    sqrt(n / (n - 1) * sum((y_i - r * x_i)^2)) / sum(x_i); with equal denominators it is the standard error of
    the mean of the per-example scores, so the interval is the mean board score plus or minus 1.96 standard
    errors. Returns (None, None) with no cluster and (ratio, None) with one.
    """
    pairs = [(y, x) for y, x in zip(numerators, denominators) if x > 0]
    n = len(pairs)
    if n == 0:
        return None, None
    total_x = sum(x for _, x in pairs)
    ratio = sum(y for y, _ in pairs) / total_x
    if n < 2:
        return ratio, None
    residuals = sum((y - ratio * x) ** 2 for y, x in pairs)
    return ratio, z * math.sqrt(n / (n - 1) * residuals) / total_x


def rate_metric(name: str, successes: int, total: int) -> dict:
    """`name`, its Wilson interval (`_ci_lower`, `_ci_upper`), half-width (`_pm`) and counts (`_successes`,
    `_total`). The half-width is the Wilson one (the interval is centred on the Wilson centre, not the rate)."""
    centre, half = wilson_half_width(successes, total)
    lower, upper = wilson_interval(successes, total)
    return {name: successes / total if total else 0.0, f"{name}_ci_lower": lower, f"{name}_ci_upper": upper,
            f"{name}_pm": half, f"{name}_successes": successes, f"{name}_total": total}


def clustered_metric(name: str, numerators: list[float], denominators: list[float]) -> dict:
    """`name` as a clustered ratio with its interval (value plus or minus the half-width `_pm`) and sums.

    The interval is not clipped to [0, 1] (the evaluator reports mean plus or minus 1.96 standard errors);
    None stands for "no value" and "no interval" (see the module docstring).
    """
    value, half = clustered_ratio(numerators, denominators)
    lower = upper = None
    if value is not None and half is not None:
        lower, upper = value - half, value + half
    successes = sum(y for y, x in zip(numerators, denominators) if x > 0)
    total = sum(x for x in denominators if x > 0)
    return {name: value, f"{name}_ci_lower": lower, f"{name}_ci_upper": upper, f"{name}_pm": half,
            f"{name}_successes": successes, f"{name}_total": total}
