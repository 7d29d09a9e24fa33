"""Size limits that keep a mistyped input from running away (docs/limits.md).

A lattice or a run whose estimated memory, log volume or simulated time exceeds a limit is
refused before anything is allocated, with the estimate, the limit and how to raise it.
The defaults suit this machine class (24 GiB, 2 cores); raise them through the environment
variables below (read when the check runs).
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass

from testbed.common.errors import InputError

MAX_SEED = 2**63 - 1  # noise seeds: numpy's generators take 0..2⁶³−1 here
MAX_CAMPAIGN_SEED = 2**31 - 1  # a campaign's (and a benchmark suite's) seeds: 0..2³¹−1

ENV = {
    "max_memory_gb": "TESTBED_MAX_MEMORY_GB",
    "max_log_mb": "TESTBED_MAX_LOG_MB",
    "max_duration_s": "TESTBED_MAX_DURATION_S",
    "max_estimator_s_per_s": "TESTBED_MAX_ESTIMATOR_S_PER_S",
}


@dataclass(frozen=True)
class Limits:
    """max_memory_gb: the solver's matrices for one lattice (GiB); max_log_mb: a run's
    tables, in memory and on disk (MiB); max_duration_s: simulated time of one run (s);
    max_estimator_s_per_s: the wall time one estimator may take per simulated second
    (s/s; beyond it the run stops stepping it, docs/estimator-interface.md)."""

    max_memory_gb: float = 4.0
    max_log_mb: float = 100.0
    max_duration_s: float = 600.0
    max_estimator_s_per_s: float = 20.0

    @classmethod
    def from_env(cls) -> Limits:
        """The defaults, each overridden by its environment variable (:data:`ENV`)."""
        values = {}
        for field, var in ENV.items():
            text = os.environ.get(var)
            if text is None:
                continue
            try:
                v = float(text)
            except ValueError:
                v = math.nan
            if not (math.isfinite(v) and v > 0):
                raise InputError(f"environment variable {var}={text!r}: expected a positive "
                                 "number")  # fmt: skip
            values[field] = v
        return cls(**values)


def check(
    value: float, limit: float, what: str, field: str, unit: str, source: str | None = None
) -> None:
    """InputError if ``value`` exceeds ``limit`` (the message says how to raise it)."""
    if not value <= limit:  # NaN included
        raise InputError(f"{what}; the limit is {limit:g} {unit} (set {ENV[field]} to raise "
                         "it)", source)  # fmt: skip
