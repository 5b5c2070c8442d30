"""Deterministic per-trial seeds.

Trial ``i`` of a campaign with base seed ``S`` gets ``trial_seed(S, i)``: the first 64-bit word
of ``np.random.SeedSequence(S, spawn_key=(i,))`` (exactly the i-th child of
``SeedSequence(S).spawn(n)`` for any n > i), masked to 63 bits so that it is a valid seed for
every consumer (numpy, the flight PRNG, SQLite). It depends on (S, i) only, never on the
number of trials, workers or the order in which trials finish, so a campaign can be resumed,
extended or spread over a cluster and still produce the same trials.

Inside a trial, :func:`sub_seeds` splits the trial seed into independent named streams
(truth dispersions, landmarks, measurements, estimator, ...), again through SeedSequence.
"""
from __future__ import annotations

import numpy as np

__all__ = ["trial_seed", "sub_seeds"]

_MASK63 = (1 << 63) - 1


def trial_seed(base_seed: int, index: int) -> int:
    """Seed of trial ``index`` of a campaign with base seed ``base_seed`` (both >= 0)."""
    if base_seed < 0 or index < 0:
        raise ValueError(f"base seed and trial index must be >= 0, got {base_seed}, {index}")
    ss = np.random.SeedSequence(int(base_seed), spawn_key=(int(index),))
    return int(ss.generate_state(1, np.uint64)[0]) & _MASK63


def sub_seeds(seed: int, names: tuple[str, ...]) -> dict[str, int]:
    """Independent 63-bit seeds, one per name (the order of ``names`` fixes the streams)."""
    children = np.random.SeedSequence(int(seed)).spawn(len(names))
    return {n: int(c.generate_state(1, np.uint64)[0]) & _MASK63 for n, c in zip(names, children)}
