# VQE with radius (thesis 4.3): a new site wherever the nearest is farther than `radius`.
name: radius
radius: 0.045
