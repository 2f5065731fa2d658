# Q-Table: dense n^D lattice allocated up front (thesis 2.6).
name: lattice
n: 10
