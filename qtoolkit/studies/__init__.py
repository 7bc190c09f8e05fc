"""Studies built from the stages below: the paper's runs, the comparison, batch studies."""
