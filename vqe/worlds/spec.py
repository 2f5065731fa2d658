"""A thesis world resolved for one trial: its module, its parameters and its geometry.

``make_world(env_cfg, rng)`` turns an EnvConfig (and, for the bait world, the trial's setup
generator, which places the baits) into a :class:`WorldSpec`: the world's module
(``vqe.worlds.model2`` for Model II, ``vqe.worlds.baitview`` for Model I and the bait world),
its ``Params`` record and its geometry array. That module is the one place a world is defined:
the compiled loops (``vqe.kernels.turns``) inline its functions, the plain-Python twin
(``vqe.worlds.dynamics``) and the Gymnasium environments (``vqe.worlds.gym_envs``) read the
same ``Params``. Observation boxes: Model II [-arena, arena]^2 (arena units); Model I and the
bait world [0, 1]^(2k) (normalised distance and angle per bait, docs/model.md §3.2).
"""

from __future__ import annotations

from dataclasses import dataclass
from types import ModuleType
from typing import NamedTuple

import numpy as np

from vqe.config import EnvConfig
from vqe.worlds import baitview, model2
from vqe.worlds.baitview import place_baits  # noqa: F401 - the bait world's setup draw
from vqe.worlds.model2 import action_directions  # noqa: F401 - Model II's geometry

BUGPOS = model2.WORLD  # Model II
BAITVIEW = baitview.WORLD  # Model I and the bait world
# world code -> the world's module (the loops are compiled per module)
WORLD_MODULES: dict[int, ModuleType] = {BUGPOS: model2, BAITVIEW: baitview}
# a world's Params class -> the world's module
PARAMS_MODULES: dict[type, ModuleType] = {m.Params: m for m in WORLD_MODULES.values()}
# env.name -> the world's module
MODULES: dict[str, ModuleType] = {"model2": model2, "model1": baitview, "baitworld": baitview}


@dataclass(frozen=True)
class WorldSpec:
    """kind: BUGPOS | BAITVIEW (the module's ``WORLD``); params: the module's ``Params``;
    geo: (k, 2) Model II's action directions or the bait centres."""

    kind: int
    params: NamedTuple
    geo: np.ndarray
    n_actions: int
    obs_low: np.ndarray
    obs_high: np.ndarray

    @property
    def module(self) -> ModuleType:
        """The world's module (``vqe.worlds.model2`` or ``vqe.worlds.baitview``)."""
        return WORLD_MODULES[self.kind]

    @property
    def dim(self) -> int:
        return int(self.obs_low.shape[0])


def obs_dim(env: EnvConfig) -> int:
    """Dimensions of the world's observation space, from its configuration alone: 2 for
    Model I and Model II, 2 k for the bait world with k = ``n_baits`` baits (= make_world's)."""
    return 2 * env.n_baits if env.name == "baitworld" else 2


def make_world(env: EnvConfig, rng: np.random.Generator) -> WorldSpec:
    """Resolve an EnvConfig; the bait world draws its bait positions from rng."""
    module = MODULES[env.name]
    if module is model2:
        params = model2.world_parameters(env)
    else:  # the bait world's baits never move
        params = baitview.world_parameters(env, env.name == "model1" and env.moving)
    geo = module.geometry(env, rng)
    low, high = module.obs_bounds(params, geo)
    return WorldSpec(module.WORLD, params, geo, module.n_actions(env), low, high)
