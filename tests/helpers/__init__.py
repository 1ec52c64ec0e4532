"""Helpers shared by the test packages (test doubles, recording readers, process handling); no tests here.

Test modules import from here or from a conftest, never from another test module (tests/test_import_claims.py).
"""
