"""One module per report section; each exposes ``build(context) -> SectionOutput``."""
