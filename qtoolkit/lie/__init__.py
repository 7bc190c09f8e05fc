"""Lie brackets, distributions Δ_k and involutivity, by two engines."""
