# The full budget of an experiment beyond the thesis (its `budgets.full` row: beyond_*.yaml).
name: full
episodes: ${budgets.full.episodes}
turns: ${budgets.full.turns}
