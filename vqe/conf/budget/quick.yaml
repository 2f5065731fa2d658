# A reduced budget: the same code path in seconds to minutes (the experiment's `budgets.quick`).
name: quick
episodes: ${budgets.quick.episodes}
turns: ${budgets.quick.turns}
