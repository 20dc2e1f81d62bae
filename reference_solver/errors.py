"""The one error type for bad input, shared by both packages.

It sits at the bottom of the import graph so that any module, in either package, can
raise it without importing the command line; the CLI turns it into one line on stderr
and exit code 2.
"""
from __future__ import annotations


class InputError(ValueError):
    """Bad input: an unknown name, a value out of range, an unreadable file, a path
    that cannot be written, an option combination that makes no sense."""


class ParameterError(InputError):
    """A physical parameter is unknown, malformed or outside its physical range."""
