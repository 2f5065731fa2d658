"""What a move of a thesis world ended in (docs/model.md §2.3): the event codes the turn loop,
the twin and the Gymnasium wrappers share, also recorded in traces (int8)."""

EVENT_NONE = 0  # the move ended in the open
EVENT_REWARD = 1  # the move ended inside a reward area
EVENT_WALL = -1  # the move would have left the arena: cancelled
