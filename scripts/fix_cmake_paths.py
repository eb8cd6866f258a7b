"""Point the ROS wheels' exported CMake files at this venv.

The wheels were built on a machine whose Python lived under /opt/python/cp3XX-cp3XX; their
`share/*/cmake/*.cmake` files name its include directory and numpy's include directory. CMake then
stops with "Imported target ... includes non-existent path" (ROS_ON_PIP.md). This rewrites those
paths to the running venv's own ones. Fast DDS's targets also link the build machine's
/usr/lib64/libtinyxml2.so, which a C package linking rcl (src/biobiped_rt) then needs to exist:
it is pointed at the copy the wheels bundle (auditwheel's ``*.libs/libtinyxml2-*.so*``). It is
idempotent.

Usage: python fix_cmake_paths.py VENV
"""

from __future__ import annotations

import pathlib
import re
import sys
import sysconfig


def main(venv: str) -> int:
    prefix = pathlib.Path(venv)
    include_dir = sysconfig.get_paths()["include"]
    site_packages = sysconfig.get_paths()["purelib"]
    pattern = re.compile(r"/opt/python/cp3\d+-cp3\d+/(include/python3\.\d+|lib/python3\.\d+/site-packages)")

    def replace(match: re.Match[str]) -> str:
        return include_dir if match.group(1).startswith("include") else site_packages

    bundled = sorted(pathlib.Path(site_packages).glob("ros_fastrtps.libs/libtinyxml2*.so*"))
    changed = 0
    for path in sorted(prefix.glob("share/*/cmake/*.cmake")):
        text = path.read_text()
        new = pattern.sub(replace, text)
        if bundled:
            new = new.replace("/usr/lib64/libtinyxml2.so", str(bundled[0]))
        if new != text:
            path.write_text(new)
            changed += 1
    print(f"[bootstrap] CMake files repointed at {prefix}: {changed}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1]))
