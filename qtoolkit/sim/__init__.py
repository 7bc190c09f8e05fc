"""Closed-loop diagrams, simulation, the independent integration, run metrics and files."""
