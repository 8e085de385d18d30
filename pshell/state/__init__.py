"""Particle store, bond table and box (rank-local state)."""
