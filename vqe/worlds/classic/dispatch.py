"""One compiled name per world operation, resolved by the type of the world's ``Params``.

``world_reset(p, state, u)``, ``world_step(p, state, action)``, ``world_observe(p, state,
obs)``, ``world_reset_draws(p)`` and ``world_shape(p)`` are, in compiled code, the ``reset``,
``step``, ``observe``, ``N_RESET_DRAWS`` and shape of the classic world whose ``Params`` record
``p`` is (``vqe.worlds.classic.WORLDS``): numba picks the world when it types
the call, so a loop written once against these names (``vqe.kernels.episodic``) is compiled
once per world, each specialisation a signature of the same cached function, with the world's
step inlined into it and no branch on the world at run time. In plain Python they call the
world's functions through the same lookup (:func:`world_of`). docs/model.md §12.
"""

from __future__ import annotations

from numba.extending import overload

from vqe.worlds.classic import WORLDS

# Params class -> the world's module
_BY_PARAMS = {module.Params: module for module in WORLDS.values()}


def world_of(p):
    """The module of the classic world whose ``Params`` record ``p`` is (KeyError: none)."""
    return _BY_PARAMS[type(p)]


def world_reset(p, state, u):
    """The world's ``reset(p, state, u)``: the initial state from the uniform doubles ``u``."""
    world_of(p).reset(p, state, u)


def world_step(p, state, action):
    """The world's ``step(p, state, action)``: one step in place, (reward, terminated)."""
    return world_of(p).step(p, state, action)


def world_observe(p, state, obs):
    """The world's ``observe(p, state, obs)``: the float32 observation into ``obs``."""
    world_of(p).observe(p, state, obs)


def world_reset_draws(p):
    """The world's ``N_RESET_DRAWS``: uniform doubles its reset takes."""
    return world_of(p).N_RESET_DRAWS


def world_shape(p):
    """(observation dimensions, actions), the actions 0 where ``p`` sets them (Pendulum): in
    compiled code constants, so loops over dimensions and actions unroll."""
    module = world_of(p)
    return module.N_OBS, _fixed_actions(module)


def _fixed_actions(module) -> int:
    """The world's number of actions when its ``n_actions`` ignores the parameters, else 0."""
    return 0 if "n_actions" in module.Params._fields else module.n_actions(module.Params())


def _module_of_type(p_type):
    """The world module of a numba NamedTuple type of some ``Params``, or None."""
    return _BY_PARAMS.get(getattr(p_type, "instance_class", None))


@overload(world_reset, inline="always")
def _reset_impl(p, state, u):
    module = _module_of_type(p)
    if module is None:
        return None
    fn = module.reset

    def impl(p, state, u):
        fn(p, state, u)

    return impl


@overload(world_step, inline="always")
def _step_impl(p, state, action):
    module = _module_of_type(p)
    if module is None:
        return None
    fn = module.step

    def impl(p, state, action):
        return fn(p, state, action)

    return impl


@overload(world_observe, inline="always")
def _observe_impl(p, state, obs):
    module = _module_of_type(p)
    if module is None:
        return None
    fn = module.observe

    def impl(p, state, obs):
        fn(p, state, obs)

    return impl


@overload(world_reset_draws, inline="always")
def _reset_draws_impl(p):
    module = _module_of_type(p)
    if module is None:
        return None
    n = module.N_RESET_DRAWS

    def impl(p):
        return n

    return impl


@overload(world_shape, inline="always")
def _shape_impl(p):
    module = _module_of_type(p)
    if module is None:
        return None
    n_obs, n_actions = module.N_OBS, _fixed_actions(module)

    def impl(p):
        return n_obs, n_actions

    return impl
