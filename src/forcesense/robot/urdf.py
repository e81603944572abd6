"""Reading URDF files: validation, package paths and the normalizations both backends need.

The same URDF text feeds Pinocchio (:mod:`.model`) and the MuJoCo twin (:mod:`forcesense.sim`),
so both see one robot. :func:`read_urdf` checks the file, resolves ``package://`` mesh paths
against the package directories, reports meshes that cannot be found, and rewrites
``continuous`` joints as ``revolute`` with wide limits (±4π) so every joint is one angle in both
backends.
"""

from __future__ import annotations

import os
import re
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from xml.etree.ElementTree import Element, ParseError

from defusedxml import DefusedXmlException
from defusedxml.ElementTree import fromstring

from forcesense.errors import InputError

__all__ = ["CONTINUOUS_LIMIT", "UrdfError", "UrdfText", "read_urdf"]

_PACKAGE = re.compile(r"package://([^/\"']+)/([^\"']*)")
CONTINUOUS_LIMIT = 4 * 3.141592653589793
"""Limit given to continuous joints [rad]."""


class UrdfError(InputError):
    """A URDF file is missing, malformed, or refers to meshes that cannot be found."""


@dataclass(frozen=True)
class UrdfText:
    """A URDF file read and normalized.

    Attributes:
        path: the file.
        text: the normalized XML (absolute mesh paths, continuous joints as revolute).
        package_dirs: the directories ``package://`` paths were resolved against.
        robot_name: the ``robot`` element's name.
        joint_names: names of the movable joints, in file order.
        joint_types: their types after normalization.
        mesh_paths: absolute paths of every mesh the file refers to.
    """

    path: Path
    text: str
    package_dirs: tuple[Path, ...]
    robot_name: str
    joint_names: tuple[str, ...]
    joint_types: tuple[str, ...]
    mesh_paths: tuple[Path, ...]


def _resolve(uri: str, base: Path, package_dirs: Sequence[Path]) -> Path | None:
    m = _PACKAGE.fullmatch(uri)
    if m:
        pkg, rel = m.groups()
        for d in package_dirs:
            for cand in (d / pkg / rel, d / rel):
                if cand.is_file():
                    return cand
        return None
    if uri.startswith("file://"):
        uri = uri[len("file://") :]
    p = Path(uri)
    p = p if p.is_absolute() else base / p
    return p if p.is_file() else None


def read_urdf(
    path: str | os.PathLike[str],
    package_dirs: Sequence[str | os.PathLike[str]] = (),
    *,
    require_meshes: bool = True,
) -> UrdfText:
    """Read, check and normalize a URDF.

    Args:
        path: the URDF file.
        package_dirs: directories that hold the packages named in ``package://`` URIs (each
            directory contains the package folders).
        require_meshes: raise when a referenced mesh cannot be found.

    Raises:
        UrdfError: missing or unreadable file, malformed XML, no ``robot`` element, a mesh that
            cannot be resolved (the message lists the first few and the directories searched).
    """
    p = Path(path)
    if not p.is_file():
        raise UrdfError(f"URDF file {p} does not exist; check the path", field="urdf")
    try:
        raw = p.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise UrdfError(f"cannot read URDF {p}: {exc}", field="urdf") from None
    try:
        root: Element = fromstring(raw)
    except (ParseError, DefusedXmlException) as exc:
        raise UrdfError(f"URDF {p} is not well-formed XML: {exc}", field="urdf") from None
    if root.tag != "robot":
        raise UrdfError(f"URDF {p} has root <{root.tag}>, expected <robot>", field="urdf")
    dirs = tuple(Path(d) for d in package_dirs)
    missing: list[str] = []
    meshes: list[Path] = []
    for mesh in root.iter("mesh"):
        uri = mesh.get("filename", "")
        found = _resolve(uri, p.parent, dirs)
        if found is None:
            missing.append(uri)
        else:
            mesh.set("filename", str(found))
            meshes.append(found)
    if missing and require_meshes:
        raise UrdfError(
            f"URDF {p}: {len(missing)} mesh file(s) cannot be found, e.g. {missing[:3]}; "
            f"searched package directories {[str(d) for d in dirs] or 'none'}: pass the "
            "directory that contains the packages as package_dirs",
            field="package_dirs",
        )
    names, types = [], []
    for joint in root.iter("joint"):
        jtype = joint.get("type", "")
        if jtype == "continuous":
            joint.set("type", "revolute")
            limit = joint.find("limit")
            if limit is None:
                limit = Element("limit")
                joint.append(limit)
                limit.set("effort", "0")
                limit.set("velocity", "0")
            limit.set("lower", f"{-CONTINUOUS_LIMIT:.17g}")
            limit.set("upper", f"{CONTINUOUS_LIMIT:.17g}")
            jtype = "revolute"
        if jtype not in ("fixed", "floating", "planar"):
            names.append(joint.get("name", ""))
            types.append(jtype)
    from xml.etree.ElementTree import tostring

    text = tostring(root, encoding="unicode")
    return UrdfText(
        p, text, dirs, root.get("name", p.stem), tuple(names), tuple(types), tuple(meshes)
    )
