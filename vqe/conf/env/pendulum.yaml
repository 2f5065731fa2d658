# Pendulum-v1, the compiled twin vqe/Pendulum-v1 with env.n_actions evenly spaced torques: 3-D
# observation, at most 200 steps, never terminates (docs/gym.md).
name: pendulum
n_actions: 5
max_steps: 0  # 0: the task's time limit (200)
