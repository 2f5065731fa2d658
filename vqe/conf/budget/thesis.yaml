# The thesis budget of the selected experiment (its `budgets.thesis` row).
name: thesis
episodes: ${budgets.thesis.episodes}
turns: ${budgets.thesis.turns}
