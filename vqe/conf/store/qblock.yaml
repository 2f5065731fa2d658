# Q-Block: lattice cells created on first visit, in a hash table (thesis 2.8.1).
name: qblock
n: 10
