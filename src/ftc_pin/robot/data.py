"""Where robot data lives: the URDFs and meshes that example-robot-data installs."""

from __future__ import annotations

import importlib.metadata
from pathlib import Path

from ..exceptions import UrdfError

__all__ = ["example_robot_data_dir"]


def example_robot_data_dir() -> Path:
    """The ``share`` folder that holds example-robot-data's ``robots/`` tree.

    example-robot-data 6 ships its URDFs and meshes as package data (through
    cmeel) and no Python module, so the folder is found from the installed
    distribution's metadata.
    """
    try:
        dist = importlib.metadata.distribution("example-robot-data")
    except importlib.metadata.PackageNotFoundError:  # pragma: no cover - a dependency
        raise UrdfError(
            "example-robot-data", "package is not installed; pip install example-robot-data"
        ) from None
    share = Path(str(dist.locate_file("cmeel.prefix/share")))
    if not (share / "example-robot-data" / "robots").is_dir():  # pragma: no cover
        raise UrdfError(share, "example-robot-data's robots/ folder was not found here")
    return share
