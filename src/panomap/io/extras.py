"""Optional dependencies: a missing one is one sentence naming the extra that installs it."""

from __future__ import annotations

import importlib.util

from panomap.errors import ConfigError


def require(module: str, extra: str, purpose: str) -> None:
    """Refuse to go on without ``module``, naming ``pip install 'panomap[extra]'``."""
    if importlib.util.find_spec(module) is None:
        raise ConfigError(f"{purpose} needs the optional package '{module}'; install it with "
                          f"pip install 'panomap[{extra}]' (or make setup).")
