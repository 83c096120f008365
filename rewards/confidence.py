"""95% intervals as MET-Bench defines them: Wilson for rates, normal clustered by example for square ratios."""

import math
from statistics import NormalDist

Z_95 = NormalDist().inv_cdf(0.975)


def _clip(value: float) -> float:
    return min(1.0, max(0.0, value))


def wilson_interval(successes: float, total: int, z: float = Z_95) -> tuple[float, float]:
    """Wilson score interval of a rate; (0, 1) when there is nothing to count."""
    if total <= 0:
        return 0.0, 1.0
    p = successes / total
    denominator = 1 + z * z / total
    centre = (p + z * z / (2 * total)) / denominator
    half = z * math.sqrt(p * (1 - p) / total + z * z / (4 * total * total)) / denominator
    return _clip(centre - half), _clip(centre + half)


def clustered_ratio(numerators: list[float], denominators: list[float], z: float = Z_95
                    ) -> tuple[float, float, float]:
    """Ratio of sums over clusters (examples), with a cluster-robust normal interval.

    Only clusters with a positive denominator take part. The standard error is the usual
    ratio-estimator one, sqrt(n / (n - 1) * sum((y_i - r * x_i)^2)) / sum(x_i); with equal
    denominators it is the standard error of the mean of the per-example scores. Fewer than two
    clusters give no spread estimate, so the interval is then (0, 1). Returns (ratio, lower, upper).
    """
    pairs = [(y, x) for y, x in zip(numerators, denominators) if x > 0]
    n = len(pairs)
    if n == 0:
        return 0.0, 0.0, 1.0
    total_x = sum(x for _, x in pairs)
    ratio = sum(y for y, _ in pairs) / total_x
    if n < 2:
        return _clip(ratio), 0.0, 1.0
    residuals = sum((y - ratio * x) ** 2 for y, x in pairs)
    se = math.sqrt(n / (n - 1) * residuals) / total_x
    return _clip(ratio), _clip(ratio - z * se), _clip(ratio + z * se)
