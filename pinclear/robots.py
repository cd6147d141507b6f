"""Loading manipulators from URDF files or example-robot-data short names.

Everything here returns plain Pinocchio objects wrapped in a small frozen
:class:`Robot` record; the rest of pinclear only needs ``robot.model`` and a frame
name, so users with their own ``pin.Model`` never need this module.
"""

from __future__ import annotations

import importlib.metadata
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path

import pinocchio as pin

from .errors import NotSerialError, UnknownJointError, UnknownRobotError, UrdfError

__all__ = [
    "Robot",
    "example_robot_data_share",
    "known_robot_names",
    "load_robot",
    "resolve_urdf",
]

#: Short aliases for the robots users ask for most; any other URDF stem in
#: example-robot-data (``ur5_gripper``, ``z1``, ...) works too.
ALIASES: dict[str, str] = {
    "ur5": "ur5_robot",
    "ur3": "ur3_robot",
    "ur10": "ur10_robot",
    "panda": "panda",
}

#: Joints locked (at their neutral value) when a robot is loaded by short name.
LOCKED_BY_DEFAULT: dict[str, tuple[str, ...]] = {
    "panda": ("panda_finger_joint1", "panda_finger_joint2"),
}

#: Default end-effector frame per short name, used when the CLI gets no --frame.
DEFAULT_FRAMES: dict[str, str] = {
    "ur5": "tool0",
    "ur3": "tool0",
    "ur10": "tool0",
    "panda": "panda_hand_tcp",
}



#: File next to a URDF that marks it as a closed chain (closures, actuators, end effector).
SIDECAR_SUFFIX = ".mechanism.toml"


@dataclass(frozen=True)
class Robot:
    """A loaded manipulator: Pinocchio model plus where it came from.

    Attributes:
        name: Short name or URDF stem.
        model: The kinematic model (reduced if joints were locked).
        urdf_path: The URDF file the model was built from (None for generated models).
        urdf_xml: The URDF text, for generated models without a file.
        package_dirs: Directories that resolve ``package://`` mesh paths.
        locked_joints: Names of the joints locked at their neutral value.
        default_frame: A sensible end-effector frame name, or None.
    """

    name: str
    model: pin.Model = field(repr=False)
    urdf_path: Path | None
    urdf_xml: str | None = field(default=None, repr=False)
    package_dirs: tuple[str, ...] = ()
    locked_joints: tuple[str, ...] = ()
    default_frame: str | None = None

    def data(self) -> pin.Data:
        """A fresh ``pin.Data`` for :attr:`model`."""
        return self.model.createData()

    def visual_model(self) -> pin.GeometryModel | None:
        """The visual geometry (meshes resolved), or None when the URDF has none."""
        if self.urdf_path is None:
            return None
        try:
            full = pin.buildModelFromUrdf(str(self.urdf_path))
            geom = pin.buildGeomFromUrdf(
                full, str(self.urdf_path), pin.GeometryType.VISUAL, package_dirs=list(self.package_dirs)
            )
        except (RuntimeError, ValueError):
            return None
        if geom.ngeoms == 0:
            return None
        if self.locked_joints:
            ids = [full.getJointId(n) for n in self.locked_joints]
            _, geom = pin.buildReducedModel(full, geom, ids, pin.neutral(full))
        return geom


@lru_cache(maxsize=1)
def example_robot_data_share() -> Path | None:
    """The ``share`` directory above example-robot-data's ``package.xml``, or None."""
    try:
        files = importlib.metadata.files("example-robot-data") or []
    except importlib.metadata.PackageNotFoundError:
        return None
    for f in files:
        if f.name == "package.xml" and "example-robot-data" in str(f):
            return Path(f.locate()).resolve().parent.parent
    return None


@lru_cache(maxsize=1)
def _erd_urdfs() -> dict[str, Path]:
    share = example_robot_data_share()
    if share is None:
        return {}
    robots = share / "example-robot-data" / "robots"
    return {p.stem: p for p in sorted(robots.glob("*/urdf/*.urdf"))}


def _paper_models() -> dict[str, object]:
    from . import models

    return dict(models.PAPER_SERIAL_MODELS)


def _closed_names() -> tuple[str, ...]:
    from .closed import PAPER_MECHANISMS

    return tuple(PAPER_MECHANISMS)


def _check_xml(path: Path) -> None:
    """Parse the file as XML first, so a malformed URDF gives one clear error (and not
    urdfdom's multi-line report on stderr)."""
    import xml.etree.ElementTree as ET

    try:
        root = ET.parse(path).getroot()
    except ET.ParseError as exc:
        raise UrdfError(f'URDF file "{path}" is not well-formed XML: {exc}') from None
    except OSError as exc:
        raise UrdfError(f'URDF file "{path}" cannot be read: {exc.strerror}') from None
    if root.tag != "robot":
        raise UrdfError(f'URDF file "{path}" has root element <{root.tag}>; a URDF needs <robot>')


def known_robot_names() -> list[str]:
    """Every short name :func:`load_robot` accepts besides file paths."""
    return sorted(set(ALIASES) | set(_erd_urdfs()) | set(_paper_models()))


def resolve_urdf(name_or_path: str | Path) -> tuple[str, Path]:
    """Map a URDF path or a short robot name to ``(short_name, urdf_path)``.

    Raises:
        UnknownRobotError: neither an existing file nor a known name.
        UrdfError: a ``.urdf`` path that is not a file.
    """
    path = Path(name_or_path).expanduser()
    if path.suffix.lower() == ".urdf" or path.exists():
        if not path.is_file():
            raise UrdfError(f'URDF file "{path}" does not exist (give an existing .urdf file '
                            f"or one of the robot names {known_robot_names()[:8]}...)")
        return path.stem, path
    name = str(name_or_path)
    stem = ALIASES.get(name, name)
    erd = _erd_urdfs()
    if stem in erd:
        return name, erd[stem]
    raise UnknownRobotError(name, known_robot_names())


def load_robot(
    name_or_path: str | Path,
    *,
    lock_joints: tuple[str, ...] | list[str] | None = None,
    package_dirs: tuple[str, ...] | list[str] = (),
) -> Robot:
    """Load a serial (tree) manipulator from a URDF path or a short name.

    Args:
        name_or_path: A ``.urdf`` path, or a short name such as ``"ur5"``, ``"panda"``
            or any URDF stem shipped by example-robot-data, or ``"paper_3r"``.
        lock_joints: Joints to lock at their neutral value. None means the default for
            the short name (the Panda's two finger joints), nothing for files.
        package_dirs: Extra directories resolving ``package://`` URIs.

    Returns:
        The loaded :class:`Robot`.

    Raises:
        UnknownRobotError, UrdfError, UnknownJointError, NotSerialError (a closed chain:
        a paper mechanism name or a URDF with a sidecar).
    """
    paper = _paper_models()
    if str(name_or_path) in paper:
        xml = paper[str(name_or_path)]()
        model = pin.buildModelFromXML(xml)
        return Robot(name=str(name_or_path), model=model, urdf_path=None, urdf_xml=xml,
                     default_frame="ee")
    if str(name_or_path) in _closed_names():
        raise NotSerialError(
            f'"{name_or_path}" is a closed-chain mechanism; load it with '
            "pinclear.closed.load_mechanism (the CLI's pf, gri and paper commands take it too)"
        )
    name, path = resolve_urdf(name_or_path)
    sidecar = path.with_name(path.stem + SIDECAR_SUFFIX)
    if sidecar.exists():
        raise NotSerialError(
            f'"{path}" is a closed-chain mechanism (it has the sidecar "{sidecar.name}"); '
            "load it with pinclear.closed.load_mechanism, or use the serial loader on a URDF "
            "without a sidecar"
        )
    _check_xml(path)
    try:
        model = pin.buildModelFromUrdf(str(path))
    except (RuntimeError, ValueError) as exc:
        first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise UrdfError(f'URDF file "{path}" does not parse into a Pinocchio model: {first}') from exc
    if lock_joints is None:
        lock_joints = LOCKED_BY_DEFAULT.get(name, ())
    lock_joints = tuple(lock_joints)
    if lock_joints:
        names = list(model.names)[1:]
        ids = []
        for j in lock_joints:
            if not model.existJointName(j):
                raise UnknownJointError(j, names, what=f'robot "{name}"')
            ids.append(model.getJointId(j))
        model = pin.buildReducedModel(model, ids, pin.neutral(model))
    dirs = list(package_dirs)
    share = example_robot_data_share()
    if share is not None:
        dirs.append(str(share))
    dirs.append(str(path.parent))
    frame = DEFAULT_FRAMES.get(name)
    if frame is None and model.existFrame("ee"):
        frame = "ee"
    return Robot(
        name=name,
        model=model,
        urdf_path=path.resolve(),
        package_dirs=tuple(dirs),
        locked_joints=lock_joints,
        default_frame=frame,
    )
