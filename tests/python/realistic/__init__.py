"""Realistic rig generator tests (a package so that test_generator.py does not clash with
tests/python/independent/test_generator.py under pytest's default import mode)."""
