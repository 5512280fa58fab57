"""Seed derivation for campaigns: one independent stream per run coordinate and purpose.

A leaf module (NumPy only), so that the expansion (:mod:`ugvnet.experiments.expand`) and
paper mode's tracking source (:mod:`ugvnet.experiments.paper_mode`) share it without
importing each other.
"""

from __future__ import annotations

import numpy as np

#: Stream tags of the spawn keys (first element), one per independent random stream.
STREAM_MOBILITY = 0  # node placement and motion: one per (N, distribution)
STREAM_PAIR = 1  # choice of (s, d) and, in paper mode, of the fixed destination position
STREAM_SIMULATION = 2  # channel fading, jitter, everything inside the simulator
STREAM_TRACKING = 3  # the single Gauss-Markov trajectory + EKF of paper mode


def derive_seed(campaign_seed: int, *key: int) -> int:
    """A 63-bit seed from the campaign seed and integer coordinates ``key``.

    ``SeedSequence(campaign_seed, spawn_key=key)`` gives statistically independent streams
    for distinct keys; the first 64 bits of its state, masked to 63, make a plain int seed.
    """
    seq = np.random.SeedSequence(entropy=campaign_seed, spawn_key=tuple(int(k) for k in key))
    return int(seq.generate_state(1, dtype=np.uint64)[0] & np.uint64(2**63 - 1))
