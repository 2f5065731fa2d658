"""Adaptive VQEs: STVs, block counting, LBG, Delaunay integration and their controllers
(thesis chapters 6-7, SPEC section 5). Readings: docs/interpretations.md (adaptive methods)."""
