# CartPole-v1 (Barto, Sutton & Anderson 1983), the compiled twin vqe/CartPole-v1: 4-D
# observation, 2 actions, at most 500 steps; the unbounded velocities are boxed at +-3.0 m/s and
# +-3.5 rad/s (vqe.worlds.classic.cartpole.VELOCITY_BOUNDS; docs/gym.md).
name: cartpole
max_steps: 0  # 0: the task's time limit (500)
