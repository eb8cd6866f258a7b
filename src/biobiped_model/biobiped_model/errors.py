"""The one base class of the robot model's errors: every error this package raises is a :class:`ModelError`
(and, where callers expect one, a ValueError, RuntimeError or LookupError as well)."""

from __future__ import annotations


class ModelError(Exception):
    """Base of the errors of ``biobiped_model``."""
