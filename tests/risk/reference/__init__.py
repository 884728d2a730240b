"""The risk pipeline as it was before the speed work (verbatim copies of the modules), kept as
the slow reference that ``tests/risk/test_fast_path.py`` compares the optimised code with."""
