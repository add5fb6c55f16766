"""The version of rodopt (one place, read by the package, the CLI and result files)."""

__all__ = ["__version__"]

__version__ = "0.1.0"
