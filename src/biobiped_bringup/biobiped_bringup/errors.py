"""The one base class of the study's and the command line's errors: every error this package raises is a :class:`BringupError`
(and, where callers expect one, a ValueError, RuntimeError or LookupError as well)."""

from __future__ import annotations


class BringupError(Exception):
    """Base of the errors of ``biobiped_bringup``."""
