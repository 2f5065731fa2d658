# Any registered Gymnasium env with a 1-D Box observation space and Discrete actions:
# env=gym env.id=<id> (env.obs_low / env.obs_high where the space is unbounded; docs/gym.md).
name: gym
id: ""
max_steps: 0  # 0: the env's own time limit (its spec's max_episode_steps)
