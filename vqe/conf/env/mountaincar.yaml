# MountainCar-v0 (Moore 1990; Sutton & Barto 2018, 10.1), the compiled twin vqe/MountainCar-v0:
# 2-D observation (position, velocity), 3 actions, episodes of at most 200 steps (docs/gym.md).
name: mountaincar
max_steps: 0  # 0: the task's time limit (200)
