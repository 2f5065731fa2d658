"""The project's speed benchmarks (``make bench``, ``python -m benchmarks``): not part of the
``vqe`` package, nor of its wheel; run from a checkout.

- :mod:`benchmarks.turns`: turns per second of the compiled turn loop, and the twin ratio;
- :mod:`benchmarks.adaptive`: the adaptive stores against the fixed store of the same size;
- :mod:`benchmarks.sweep_overhead`: the sweep driver's wall time against its trials' CPU time;
- :mod:`benchmarks.run`: all of them into ``results/bench.json``, its notes and history kept.

The chapter 3 benchmark of nearest-site methods is an experiment of the thesis, not a speed
benchmark of this code: it is ``vqe.nn.bench`` (``+experiment=ch3_nn``).
"""
