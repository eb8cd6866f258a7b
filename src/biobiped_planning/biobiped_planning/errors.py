"""The one base class of the planner's errors: every error this package raises is a
:class:`PlanningError` (and a ValueError, as callers expect)."""

from __future__ import annotations


class PlanningError(ValueError):
    """A plan cannot be made as asked (violations with ``on_violation: fail``, bad input); the base
    of the errors of ``biobiped_planning``."""
