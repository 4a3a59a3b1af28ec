"""Where the package's shared files (urdf/, config/, data/) are, in the source tree, the devel
space and the install space alike.

In a source checkout (and catkin's devel space, which runs the library from src/) the files sit
beside ``src/``; in an install space the library is under ``lib/python3/dist-packages`` and the
files under ``share/dualgrasp``, which rospkg finds.
"""
from __future__ import annotations

from functools import lru_cache
from pathlib import Path

__all__ = ["package_root", "package_file"]

PACKAGE_NAME = "dualgrasp"


@lru_cache(maxsize=1)
def package_root() -> Path:
    """Folder holding package.xml, urdf/, config/ and data/.

    Raises:
        ValueError: neither the source layout nor rospkg finds the package.
    """
    source_root = Path(__file__).resolve().parents[2]
    if (source_root / "package.xml").is_file():
        return source_root
    try:
        import rospkg

        return Path(rospkg.RosPack().get_path(PACKAGE_NAME))
    except Exception as exc:  # rospkg missing or package not on ROS_PACKAGE_PATH
        raise ValueError(
            f"cannot find the {PACKAGE_NAME} package files (not a source tree and rospkg "
            f"says: {exc}); source the workspace's setup.bash"
        ) from None


def package_file(*parts: str) -> Path:
    """Path of a file shipped with the package, e.g. ``package_file('urdf', 'baxter.urdf')``."""
    return package_root().joinpath(*parts)
