"""Hypothesis profiles of the fuzz suite.

``ci`` (default) keeps every target to a few dozen examples so the suite stays fast;
``soak`` runs 10 000 per target (``pytest tests/fuzz --hypothesis-profile=soak``, or
``python benchmarks/fuzz.py``, which adds a per-case time and memory guard).
"""

from __future__ import annotations

import os

from hypothesis import HealthCheck, settings

settings.register_profile(
    "ci",
    max_examples=int(os.environ.get("UGVNET_FUZZ_EXAMPLES", "40")),
    deadline=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture],
    derandomize=True,
)
settings.register_profile(
    "soak",
    max_examples=int(os.environ.get("UGVNET_FUZZ_EXAMPLES", "10000")),
    deadline=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture],
)
settings.load_profile(os.environ.get("UGVNET_FUZZ_PROFILE", "ci"))
