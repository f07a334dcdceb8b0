"""The exceptions drillmc raises for a user's mistake (as opposed to a bug).

The command line turns any :class:`DrillmcError` into one line on stderr and exit status 2;
any other exception is a bug and keeps its traceback.
"""

from __future__ import annotations


class DrillmcError(Exception):
    """A problem with what the user asked for: bad input, a missing or incomplete file."""


class ConfigError(DrillmcError):
    """A setting is wrong.

    Parameters
    ----------
    key
        The dotted key path of the setting, e.g. ``"parameters.T_cb1.support"``, or the
        command-line option that carried it.
    message
        What is wrong and what is allowed.
    """

    def __init__(self, key: str, message: str) -> None:
        self.key = key
        self.message = message
        super().__init__(f"{key}: {message}")


class StoreError(DrillmcError):
    """An output or result file cannot be written or read as asked."""
