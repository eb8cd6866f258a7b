"""The one base class of the data layer's errors: every error this package raises is a :class:`DataError`
(and, where callers expect one, a ValueError, RuntimeError or LookupError as well)."""

from __future__ import annotations


class DataError(Exception):
    """Base of the errors of ``biobiped_data``."""
