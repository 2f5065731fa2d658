# VQE set (thesis 3.2, chapter 5): n x n lattice sites, optionally rotated / jittered / random.
name: vqe
n: 10
arrangement: lattice
angle: 0.0
noise: 0.0
