"""The one base class of the simulator's errors: every error this package raises is a :class:`SimError`
(and, where callers expect one, a ValueError, RuntimeError or LookupError as well)."""

from __future__ import annotations


class SimError(Exception):
    """Base of the errors of ``biobiped_sim``."""
