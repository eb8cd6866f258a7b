"""The ``biobiped`` command line: the study, bag tools, and model information.

    biobiped run PACKAGE EXECUTABLE [ARGS ...]   what `ros2 run` does (ros2cli has no wheels)
    biobiped model [--config FILE] [--set KEY=VALUE ...] [--mjcf OUT.xml]
    biobiped hop ...            (the paper's study: not yet available, issue 6)
"""

from __future__ import annotations

import argparse
import os
import pathlib
import sys


def resolve_executable(package: str, executable: str) -> pathlib.Path:
    """``<prefix of package>/lib/<package>/<executable>``, found as ``ros2 run`` finds it."""
    from ament_index_python.packages import PackageNotFoundError, get_package_prefix  # noqa: PLC0415

    try:
        prefix = pathlib.Path(get_package_prefix(package))
    except PackageNotFoundError:
        raise SystemExit(f"biobiped run: package {package!r} not found in the ament index") from None
    path = prefix / "lib" / package / executable
    if not (path.is_file() and os.access(path, os.X_OK)):
        found = sorted(p.name for p in (prefix / "lib" / package).glob("*")) if (prefix / "lib" / package).is_dir() else []
        raise SystemExit(f"biobiped run: no executable {executable!r} in package {package!r}; "
                         f"found: {', '.join(found) or 'none'}")
    return path


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    parser = argparse.ArgumentParser(prog="biobiped", description="BioBiped stack command line")
    sub = parser.add_subparsers(dest="command", required=True)
    sub.add_parser("run", help="run a package's executable, as ros2 run does", add_help=False)
    sub.add_parser("model", help="print the plant model and its standing equilibria", add_help=False)
    sub.add_parser("hop", help="the paper's hopping study (not yet available)", add_help=False)
    args, rest = parser.parse_known_args(argv)
    if args.command == "run":
        if len(rest) < 2:
            parser.error("usage: biobiped run PACKAGE EXECUTABLE [ARGS ...]")
        path = resolve_executable(rest[0], rest[1])
        os.execv(str(path), [str(path), *rest[2:]])
    if args.command == "model":
        from biobiped_sim.model_info import main as model_main  # noqa: PLC0415

        return model_main(rest)
    if args.command == "hop":
        print("biobiped hop: not yet available — the hopping study lands with issue 6.")
        return 0
    return 2


if __name__ == "__main__":
    sys.exit(main())
