"""The one base class of the visualisation's errors: every error this package raises is a :class:`VizError`
(and, where callers expect one, a ValueError, RuntimeError or LookupError as well)."""

from __future__ import annotations


class VizError(Exception):
    """Base of the errors of ``biobiped_viz``."""
