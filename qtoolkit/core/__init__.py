"""The bottom of the pipeline: parameters, angle conventions, errors, atomic files."""
