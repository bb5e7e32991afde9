"""Test suite (a package, so tests/shared is tests.shared and never shadows the shared library)."""
