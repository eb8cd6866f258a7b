"""Finding a package's executable as ``ros2 run`` does (ros2cli has no wheels)."""

from __future__ import annotations

import os
import pathlib

from biobiped_ros.errors import RosError


class ExecutableNotFound(RosError, LookupError):
    """No such package in the ament index, or no such executable in it; the message lists what there is."""


def resolve_executable(package: str, executable: str) -> pathlib.Path:
    """``<prefix of package>/lib/<package>/<executable>``, found as ``ros2 run`` finds it.

    Raises:
        ExecutableNotFound: the package or its executable is not installed.
    """
    from ament_index_python.packages import PackageNotFoundError, get_package_prefix  # noqa: PLC0415

    try:
        prefix = pathlib.Path(get_package_prefix(package))
    except PackageNotFoundError:
        raise ExecutableNotFound(f"package {package!r} not found in the ament index") from None
    path = prefix / "lib" / package / executable
    if not (path.is_file() and os.access(path, os.X_OK)):
        found = sorted(p.name for p in (prefix / "lib" / package).glob("*")) if (prefix / "lib" / package).is_dir() else []
        raise ExecutableNotFound(f"no executable {executable!r} in package {package!r}; "
                                 f"found: {', '.join(found) or 'none'}")
    return path
