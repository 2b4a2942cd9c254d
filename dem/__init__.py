"""A 2D bonded-particle discrete-element engine (PFC2D style) written with Numba."""
