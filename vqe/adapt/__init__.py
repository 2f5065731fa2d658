"""Adaptive VQEs: STVs, block counting, LBG, Delaunay integration and their controllers
(thesis chapters 6-7, docs/model.md §6). Readings: docs/interpretations.md (adaptive methods)."""
