"""Gymnasium's classic-control tasks as compiled worlds, each an exact twin of Gymnasium's.

``WORLDS`` maps the short name (``env=mountaincar|cartpole|acrobot|pendulum``) to the world's
module. Every world module has the same shape, the interface the turn loop is generic over:

- ``Params``: a ``typing.NamedTuple`` of the world's constants (float and int fields,
  Gymnasium's values as defaults; numba takes it by value), and ``params(**overrides)``, which
  checks every field (a one-line ``ValueError`` naming ``<world>.<field>``).
- ``GYM_ID``, ``MAX_STEPS`` (Gymnasium's time limit), ``N_STATE`` (length of the float64 state
  vector), ``N_OBS``, ``N_RESET_DRAWS`` (uniform [0, 1) doubles a reset consumes),
  ``n_actions(p)``, ``space_bounds(p)`` (Gymnasium's float32 observation space, possibly
  unbounded) and ``obs_bounds(p)`` (a finite float64 box for a store to partition).
- Compiled, in place on float64 arrays, allocating nothing: ``reset(p, state, u)``,
  ``step(p, state, action) -> (reward, terminated)`` and ``observe(p, state, obs)`` (float32
  values stored in float64). Each is also plain Python (``step.py_func``) with the same result.

The stream that draws ``u`` and the time limit are the caller's: ``vqe.worlds.classic.envs``
passes ``np_random.random(N_RESET_DRAWS)``, as Gymnasium's reset draws. docs/model.md §12.
"""

from __future__ import annotations

from vqe.worlds.classic import acrobot, cartpole, mountaincar, pendulum

WORLDS = {"mountaincar": mountaincar, "cartpole": cartpole, "acrobot": acrobot,
          "pendulum": pendulum}
