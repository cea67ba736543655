"""The vdbslab module for the test files, or a skip of the importing test file.

The `python_interop` test runs pytest on this whole folder without the module on the path: there
the binding tests are skipped, whereas with VDBSLAB_REQUIRE_BINDINGS=1 (the `python_bindings`
test) a module that does not import is an error, never a silent skip. pytest.skip raised during
this import skips the test file that imports it.
"""
import os

import pytest

try:
    import vdbslab  # noqa: F401 - re-exported
except ImportError as e:  # pragma: no cover - depends on how pytest is run
    if os.environ.get("VDBSLAB_REQUIRE_BINDINGS") == "1":
        raise
    pytest.skip(f"vdbslab module not importable ({e}); see python_bindings/README.md",
                allow_module_level=True)
