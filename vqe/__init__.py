"""vqe: Q-learning in continuous state spaces with Voronoi Q-value Elements (VQEs).

Reproduces the VQE thesis (see README.md). Entry points: ``vqe.run_trial(cfg, trial)`` for one
trial, ``python -m vqe`` (Hydra) for runs and sweeps, and the Gymnasium environments
``vqe/BugPos-v0``, ``vqe/BaitView-v0``, ``vqe/BaitWorld-v0`` and the classic-control twins
``vqe/MountainCar-v0``, ``vqe/CartPole-v1``, ``vqe/Acrobot-v1``, ``vqe/Pendulum-v1`` (all
registered on ``import vqe``).
"""

from __future__ import annotations

import vqe.kernels  # noqa: F401 - numba's cache set up before any compiled function exists

__version__ = "0.1.0"


def __getattr__(name):
    # lazy, so that `import vqe` stays cheap for workers that only need a submodule
    if name == "run_trial":
        from vqe.trial import run_trial

        return run_trial
    raise AttributeError(name)


try:  # Gymnasium registration is optional: the simulation needs no Gymnasium
    import vqe.worlds.classic.envs  # noqa: F401 - vqe/MountainCar-v0, ... (compiled twins)
    import vqe.worlds.gym_envs  # noqa: F401
except ImportError:  # pragma: no cover
    pass
