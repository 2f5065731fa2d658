# Tile coding (Sutton & Barto 2018, 10.1; after Sutton's tiles3): store.tilings offset tilings of
# store.n tiles per dimension, hashed into store.table_size rows; episodic tasks only
# (vqe.stores.tiles, docs/gym.md).
name: tiles
n: 8
tilings: 8
table_size: 4096
