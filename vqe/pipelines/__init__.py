"""Chapter pipelines: records -> tidy frame -> figures and the claims report (docs/pipelines.md).

Modules: ``load`` (records -> tidy frame, snapshots, MLflow runs), ``stats`` (per-trial values,
bootstrap, tests), ``claims`` (checks and verdict rules), ``figures`` (drawing helpers),
``derive`` (derived columns), ``ch2`` ... ``ch7`` (one per chapter: ``score`` and ``plot``),
``partition`` (Voronoi pictures), ``report`` (claims report). ``python -m pipelines
<chapter|all>`` draws and reports. Records with known answers, for the tests and for a preview:
tests/synthetic.py.
"""
