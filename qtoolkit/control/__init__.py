"""Controllers as Drake systems: the quotient law, Spong's swing-up."""
