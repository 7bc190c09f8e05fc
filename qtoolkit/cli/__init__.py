"""The ``qtoolkit`` command line: thin layers over the library."""
