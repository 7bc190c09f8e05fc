"""Controllers as Drake systems: the quotient law, Spong's swing-up, and the registry that names them."""

__all__: list[str] = []
