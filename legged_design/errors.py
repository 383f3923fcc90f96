"""One base for every input error: a file, a configuration value or a checkpoint the user has to fix.

Stage entry points catch :class:`InputError` alone and print it as one line (exit status 2); any other exception
is a programming error and keeps its traceback. Each concrete error also derives from the built-in exception
that describes it best (``ValueError``, ``FileNotFoundError``, ...), so callers may catch either.
"""

from __future__ import annotations


class InputError(Exception):
    """Bad input: the message names the file or key at fault and the fix, in one line."""


class ConfigError(InputError, ValueError):
    """A configuration key or value is invalid (unknown key, wrong type, value out of range)."""
