"""The one base class of the design studies' errors: every error this package raises is a :class:`DesignError`
(and, where callers expect one, a ValueError, RuntimeError or LookupError as well)."""

from __future__ import annotations


class DesignError(Exception):
    """Base of the errors of ``biobiped_design``."""
