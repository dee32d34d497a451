"""The one base class of every error that is the user's to fix.

A ``CosimError`` reaches the user as one line on stderr and exit code 2
(cosim.cli); anything else is an internal error. This module imports nothing,
so any layer may raise these without loading the layers above it.
"""


class CosimError(Exception):
    """Bad input or an unusable file: the message says what and where."""


class UsageError(CosimError, ValueError):
    """Bad command-line value."""
