"""What a move of a thesis world ended in, and what it earns (docs/model.md §2.3, §2.4): the
event codes the turn loop, the twin and the Gymnasium wrappers share (also recorded in traces,
int8), and the reward and termination rules both thesis worlds' modules use."""

from numba import njit

EVENT_NONE = 0  # the move ended in the open
EVENT_REWARD = 1  # the move ended inside a reward area
EVENT_WALL = -1  # the move would have left the arena: cancelled


@njit(cache=True, inline="always")
def reward(p, event):
    """The reward of a move's event: ``p.wall_reward``, ``p.goal_reward`` or 0."""
    if event == EVENT_WALL:
        return p.wall_reward
    if event == EVENT_REWARD:
        return p.goal_reward
    return 0.0


@njit(cache=True, inline="always")
def terminated(p, event):
    """Entering a reward area ends the task (no bootstrap) with ``p.terminal``."""
    return p.terminal and event == EVENT_REWARD
