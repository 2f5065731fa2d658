# Acrobot-v1 (Sutton 1996), the compiled twin vqe/Acrobot-v1: 6-D observation, 3 actions, at most
# 500 steps (docs/gym.md).
name: acrobot
max_steps: 0  # 0: the task's time limit (500)
