"""The quotient method: ζ, the forward and backward sweeps, the compiled control law."""
