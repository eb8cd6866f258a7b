"""The one base class of the ROS helpers' errors: every error this package raises is a :class:`RosError`
(and, where callers expect one, a ValueError, RuntimeError or LookupError as well)."""

from __future__ import annotations


class RosError(Exception):
    """Base of the errors of ``biobiped_ros``."""
