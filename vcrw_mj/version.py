"""The package version, defined here once (pyproject.toml reads it; ``vcrw --version``
prints it; logs record it)."""
__version__ = "0.3.0"
