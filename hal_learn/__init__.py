"""Learners for hierarchical apprenticeship learning (Kolter, Abbeel & Ng, NIPS 2007)."""
