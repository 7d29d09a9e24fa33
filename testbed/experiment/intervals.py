"""Confidence intervals of the campaign reports (docs/campaigns.md)."""

from __future__ import annotations

import math

Z95 = 1.959963984540054  # the standard normal's 97.5 % point


def wilson(k: int, n: int, z: float = Z95) -> tuple[float, float]:
    """Wilson score interval (lo, hi) for k successes in n trials (Wilson 1927); (0, 1)
    without trials."""
    if n == 0:
        return (0.0, 1.0)
    p = k / n
    den = 1.0 + z * z / n
    centre = (p + z * z / (2 * n)) / den
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / den
    return (max(0.0, centre - half), min(1.0, centre + half))
