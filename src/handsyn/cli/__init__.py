"""The ``handsyn`` command line. Each command group lives in its own module with a ``register`` function."""
from handsyn.cli.main import main

__all__ = ["main"]
