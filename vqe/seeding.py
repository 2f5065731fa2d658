"""Seeds: every random number of a trial comes from (sweep seed, trial index) via SeedSequence.

Never from a counter that depends on scheduling, so any worker, any order, gives the same bytes.
"""

from __future__ import annotations

import numpy as np

# Spawn keys of the independent streams one trial uses.
STREAM_KERNEL = 0  # the turn loop's xoshiro256** stream (agent start, actions, Q init, relocation)
STREAM_SETUP = 1  # numpy Generator for setup: bait positions, site arrangements
STREAM_ENV = 2  # episodic tasks: the seed of each episode's env.reset (vqe.episodes)


def trial_seed(seed: int, trial: int) -> int:
    """The 64-bit seed of trial ``trial`` of a run seeded ``seed``."""
    ss = np.random.SeedSequence([int(seed), int(trial)])
    return int(ss.generate_state(1, np.uint64)[0])


def stream_seed(trial_seed_: int, stream: int) -> int:
    """64-bit seed of one named stream of a trial."""
    ss = np.random.SeedSequence([int(trial_seed_), int(stream)])
    return int(ss.generate_state(1, np.uint64)[0])


def setup_rng(trial_seed_: int) -> np.random.Generator:
    """The numpy Generator used for a trial's setup draws (bait positions, site jitter)."""
    return np.random.default_rng(stream_seed(trial_seed_, STREAM_SETUP))


def episode_seed(trial_seed_: int, episode: int) -> int:
    """The seed an episodic task's env is reset with at episode ``episode`` (0-based) of a
    trial: SeedSequence([trial seed, STREAM_ENV, episode]), 64 bits (vqe.episodes)."""
    ss = np.random.SeedSequence([int(trial_seed_), STREAM_ENV, int(episode)])
    return int(ss.generate_state(1, np.uint64)[0])
