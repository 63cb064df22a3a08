"""Finding the mesh files a URDF names, the way the ROS ecosystem does.

A mesh is written as ``package://<pkg>/<rest>``, ``file://<path>`` or a plain
path (relative to the URDF's folder). A ``package://`` URI is looked up, in
this order, in:

1. the ``package_dirs`` given to :func:`~ftc_pin.robot.loading.load_robot`
   (``<dir>/<pkg>/<rest>``, or ``<dir>/<rest>`` when the folder is the
   package itself);
2. every entry of ``ROS_PACKAGE_PATH`` (the entry itself may be the package,
   or hold it up to a few folders down, as ``rospack`` finds it), and
   ``<entry>/share`` of every ``AMENT_PREFIX_PATH`` entry;
3. the folders above the URDF: an ancestor folder named ``<pkg>``, or a
   folder ``<pkg>`` inside an ancestor (a URDF inside its own package, or
   inside example-robot-data's ``robots/`` tree);
4. the installed example-robot-data (its ``share`` folder and its ``robots/``
   folder).

Meshes matter only to a viewer: the dynamics load without them.
"""

from __future__ import annotations

import os
import warnings
from collections.abc import Iterable
from pathlib import Path

from .urdf_links import UrdfWarning, caller_stacklevel

__all__ = ["MeshResolver", "warn_missing_meshes"]

#: How many folders below a ``ROS_PACKAGE_PATH`` entry a package is looked for.
_ROS_CRAWL_DEPTH = 3


def _split_env(var: str) -> list[Path]:
    return [Path(p) for p in os.environ.get(var, "").split(os.pathsep) if p]


def _erd_share() -> list[Path]:
    try:
        from .data import example_robot_data_dir

        share = example_robot_data_dir()
    except Exception:  # pragma: no cover - example-robot-data is a dependency
        return []
    return [share, share / "example-robot-data" / "robots"]


def _crawl(entry: Path, pkg: str, depth: int) -> Path | None:
    """A folder named ``pkg`` at most ``depth`` levels below ``entry`` (breadth first)."""
    level = [entry]
    for _ in range(depth):
        nxt: list[Path] = []
        for d in level:
            try:
                subs = sorted(p for p in d.iterdir() if p.is_dir() and not p.name.startswith("."))
            except OSError:
                continue
            for s in subs:
                if s.name == pkg:
                    return s
                if not (s / "package.xml").exists():  # a package holds no packages
                    nxt.append(s)
        level = nxt
    return None


class MeshResolver:
    """Maps the mesh file names of one URDF to files on disk.

    Args:
        urdf_path: the URDF file (relative paths and the folders above it are
            taken from here).
        package_dirs: folders given by the caller, searched first.
    """

    def __init__(self, urdf_path: str | Path, package_dirs: Iterable[str | Path] = ()) -> None:
        self.urdf_dir = Path(urdf_path).resolve().parent
        self.user_dirs = [Path(p).resolve() for p in package_dirs]
        self._pkg_cache: dict[str, list[Path]] = {}
        #: folders ``D`` such that ``D/<pkg>/<rest>`` found a mesh (what Pinocchio expects)
        self.used_dirs: list[Path] = []

    def _package_roots(self, pkg: str) -> list[Path]:
        """Candidate folders ``D`` for ``D/<pkg>/<rest>``, in search order."""
        if pkg in self._pkg_cache:
            return self._pkg_cache[pkg]
        roots: list[Path] = []
        for d in self.user_dirs:
            roots.append(d)
            if d.name == pkg:
                roots.append(d.parent)
        for entry in _split_env("ROS_PACKAGE_PATH"):
            if entry.name == pkg:
                roots.append(entry.parent)
            elif (entry / pkg).is_dir():
                roots.append(entry)
            elif entry.is_dir():
                found = _crawl(entry, pkg, _ROS_CRAWL_DEPTH)
                if found is not None:
                    roots.append(found.parent)
        for entry in _split_env("AMENT_PREFIX_PATH"):
            if (entry / "share" / pkg).is_dir():
                roots.append(entry / "share")
        for anc in (self.urdf_dir, *self.urdf_dir.parents):
            if anc.name == pkg:
                roots.append(anc.parent)
            if (anc / pkg).is_dir():
                roots.append(anc)
        roots.extend(_erd_share())
        self._pkg_cache[pkg] = list(dict.fromkeys(roots))
        return self._pkg_cache[pkg]

    def resolve(self, fname: str) -> Path | None:
        """The file a ``<mesh filename>`` names, or ``None`` when it cannot be found."""
        if fname.startswith("package://"):
            rel = fname[len("package://") :]
            pkg, _, rest = rel.partition("/")
            if not pkg or not rest:
                return None
            for root in self._package_roots(pkg):
                cand = root / pkg / rest
                if cand.is_file():
                    if root not in self.used_dirs:
                        self.used_dirs.append(root)
                    return cand
            # a caller's folder may be the package itself under another name
            for d in self.user_dirs:
                if (d / rest).is_file():
                    return d / rest
            return None
        if fname.startswith("file://"):
            fname = fname[len("file://") :]
        if not fname:
            return None
        p = Path(fname)
        p = p if p.is_absolute() else self.urdf_dir / p
        return p if p.is_file() else None

    def resolve_all(self, fnames: Iterable[str]) -> dict[str, Path | None]:
        """``{filename: file or None}`` for every distinct name."""
        return {f: self.resolve(f) for f in dict.fromkeys(fnames)}

    def package_dirs(self) -> list[str]:
        """The caller's folders, then every folder that resolved a ``package://`` mesh."""
        return [str(p) for p in dict.fromkeys([*self.user_dirs, *self.used_dirs])]


def warn_missing_meshes(path: Path, resolved: dict[str, Path | None]) -> list[str]:
    """Warn once, naming the count and the first files, about meshes not found; return them."""
    missing = [f for f, p in resolved.items() if p is None]
    if missing:
        shown = ", ".join(missing[:3]) + (" ..." if len(missing) > 3 else "")
        warnings.warn(
            f"{path}: {len(missing)} mesh file(s) not found ({shown}); "
            "dynamics are unaffected, but a viewer will not show those links "
            "(searched: package_dirs=, ROS_PACKAGE_PATH, the folders above the URDF, "
            "example-robot-data)",
            UrdfWarning,
            stacklevel=caller_stacklevel(),
        )
    return missing
