# Q-learning, epsilon-greedy (thesis 2.4, 2.5; Table 4.1).
alpha: 0.1
gamma: 0.9
epsilon: 0.3
policy: egreedy
