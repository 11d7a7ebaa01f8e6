"""The errors panomap raises for bad input.

Every message is one plain sentence that names the file (or key) and the problem, because the CLI
prints it as it is, without a traceback, and exits with status 2.
"""

from __future__ import annotations


class PanomapError(Exception):
    """Base class: the user gave something panomap cannot use."""


class DataError(PanomapError):
    """A data file or folder is missing, truncated or inconsistent."""


class ConfigError(PanomapError):
    """A config file or option is unknown, misspelt or impossible."""


class NotImplementedFeatureError(PanomapError):
    """A requested feature exists in the interface but is not implemented yet."""


class Interrupted(Exception):  # noqa: N818 - it is no error: the user asked the run to stop
    """Training stopped on Ctrl-C after writing a checkpoint; the message says how to go on.
    Not a PanomapError (the input was fine): the CLI prints it and exits with 130."""
