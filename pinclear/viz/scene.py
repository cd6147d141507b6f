"""The meshcat scene: robot, workspace cloud coloured by a value, poses, pages.

A :class:`ViewerScene` draws a Pinocchio model either with its visual meshes (a
``pin.GeometryModel``, e.g. example-robot-data's UR5) or, when the model has none (the
paper's generated URDFs), with cylinders between consecutive joint origins and to the
end-effector frame and spheres at the joints, all computed from the kinematics. It
records every command, so the same scene can be shown live in a meshcat server and
written as a standalone HTML page.
"""

from __future__ import annotations

import math
import sys
from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np
import pinocchio as pin

from ..errors import BadConfigurationError, UnknownFrameError, VisualizationError
from .colors import BadValuesError, ColorScale, color_scale
from .server import LiveWindow, MeshcatServer, RecordingWindow
from .static import legend_html, static_page, write_text_atomic

__all__ = [
    "ViewerScene",
    "cloud_values",
    "dexterity_values",
    "resolve_frame",
    "sample_configurations",
    "workspace_points",
    "write_cloud_html",
]

ROOT = "pinclear"
_LINK_COLOR = 0x8C96A0
_JOINT_COLOR = 0x3C4650
_EE_COLOR = 0xD04040


def resolve_frame(model: pin.Model, frame: str | int | None) -> int:
    """Frame id of ``frame`` (a name or an id); None means the model's last frame.

    Raises:
        UnknownFrameError: no such frame name or id.
    """
    names = [f.name for f in model.frames]
    if frame is None:
        return model.nframes - 1
    if isinstance(frame, (int, np.integer)) and not isinstance(frame, bool):
        if 0 <= int(frame) < model.nframes:
            return int(frame)
        raise UnknownFrameError(f"id {int(frame)} (valid ids 0..{model.nframes - 1})", names)
    if isinstance(frame, str) and model.existFrame(frame):
        return model.getFrameId(frame)
    raise UnknownFrameError(str(frame), names)


def _check_q(model: pin.Model, q) -> np.ndarray:
    q = np.asarray(q, dtype=float).reshape(-1)
    if q.shape != (model.nq,):
        raise BadConfigurationError(f"configuration has {q.size} entries; the model needs nq={model.nq}")
    if not np.isfinite(q).all():
        raise BadConfigurationError(f"configuration has non-finite entries: {q.tolist()}")
    return q


def _check_qs(model: pin.Model, qs) -> np.ndarray:
    qs = np.asarray(qs, dtype=float)
    if qs.ndim == 1:
        qs = qs.reshape(1, -1)
    if qs.ndim != 2 or qs.shape[1] != model.nq:
        raise BadConfigurationError(f"configurations have shape {qs.shape}; expected (P, nq={model.nq})")
    if not np.isfinite(qs).all():
        raise BadConfigurationError("configurations contain non-finite entries")
    return qs


def sample_configurations(model: pin.Model, n: int, *, seed: int | np.random.Generator = 0) -> np.ndarray:
    """Configurations drawn uniformly within the joint limits.

    Joints without finite limits (or wider than a turn) are drawn in ``[-pi, pi]`` rad;
    continuous joints stored as (cos, sin) get a uniform angle.

    Args:
        model: The kinematic model.
        n: Number of configurations (>= 1).
        seed: Seed or ``numpy.random.Generator``.

    Returns:
        Array ``(n, nq)``.

    Raises:
        VisualizationError: ``n < 1`` or a joint type that cannot be sampled here.
    """
    if not isinstance(n, (int, np.integer)) or n < 1:
        raise VisualizationError(f"number of points n={n!r} must be an integer >= 1")
    rng = seed if isinstance(seed, np.random.Generator) else np.random.default_rng(seed)
    lo = np.array(model.lowerPositionLimit, dtype=float)
    hi = np.array(model.upperPositionLimit, dtype=float)
    qs = np.empty((int(n), model.nq))
    for j in range(1, model.njoints):
        jm = model.joints[j]
        iq, nq, nv = jm.idx_q, jm.nq, jm.nv
        if nq == nv:
            a, b = lo[iq : iq + nq].copy(), hi[iq : iq + nq].copy()
            wide = ~np.isfinite(a) | ~np.isfinite(b) | (b - a > 2 * math.pi) | (b <= a)
            revolute = "R" in jm.shortname() and "P" not in jm.shortname()
            if wide.any() and not revolute:
                raise VisualizationError(
                    f'joint "{model.names[j]}" ({jm.shortname()}) has no finite limits; '
                    "give it limits in the URDF to sample its workspace"
                )
            a[wide], b[wide] = -math.pi, math.pi
            qs[:, iq : iq + nq] = rng.uniform(a, b, size=(int(n), nq))
        elif nq == 2 and nv == 1:
            th = rng.uniform(-math.pi, math.pi, size=int(n))
            qs[:, iq] = np.cos(th)
            qs[:, iq + 1] = np.sin(th)
        else:
            raise VisualizationError(
                f'joint "{model.names[j]}" of type {jm.shortname()} cannot be sampled for a '
                "workspace cloud; supported: revolute, prismatic, continuous"
            )
    return qs


def workspace_points(model: pin.Model, frame: str | int, qs, data: pin.Data | None = None) -> np.ndarray:
    """Origins of ``frame`` in the world at each configuration, ``(P, 3)`` in [m]."""
    fid = resolve_frame(model, frame)
    qs = _check_qs(model, qs)
    data = model.createData() if data is None else data
    out = np.empty((qs.shape[0], 3))
    for i, q in enumerate(qs):
        pin.framesForwardKinematics(model, data, q)
        out[i] = data.oMf[fid].translation
    return out


def dexterity_values(model: pin.Model, frame: str | int, qs, data: pin.Data | None = None) -> np.ndarray:
    """Local dexterity ``1 / cond(J_t)`` of the translational frame Jacobian, ``(P,)``:
    :func:`pinclear.workspace.indices.local_dexterities` (the GCI's definition)."""
    from ..mechanisms.serial.propagation import frame_position_jacobian
    from ..workspace.indices import local_dexterities

    fid = resolve_frame(model, frame)
    qs = _check_qs(model, qs)
    data = model.createData() if data is None else data
    return local_dexterities([frame_position_jacobian(model, data, q, fid) for q in qs])


def cloud_values(
    model: pin.Model,
    frame: str | int,
    qs,
    *,
    color_by: str | Callable[..., np.ndarray] = "pf",
    data: pin.Data | None = None,
    clearance=None,
    e_max: float = 1e-3,
    cov: float | None = None,
    n_samples: int = 20000,
    seed: int = 0,
    chunk: int = 16,
    progress: bool = False,
) -> np.ndarray:
    """The value that colours each point of a workspace cloud.

    Args:
        model: The kinematic model.
        frame: End-effector frame name or id.
        qs: Configurations ``(P, nq)``.
        color_by: ``"pf"`` (failure probability from
            ``pinclear.reliability.mc.pf_batch``), ``"dexterity"`` (``1/cond(J_t)``),
            or a callable ``f(model, data, qs, frame_id) -> (P,)``.
        data: Optional ``pin.Data`` to reuse.
        clearance: Clearance specification passed to ``pf_batch`` (None: paper
            defaults).
        e_max: Error threshold in [m] for ``"pf"``.
        cov: Coefficient of variation of the clearance parameters; passed to
            ``pf_batch`` if it accepts ``cov`` (None: its default, 1/3).
        n_samples: Monte Carlo samples per pose for ``"pf"``.
        seed: Base seed; chunk ``k`` of the poses uses an independent seed drawn from
            ``default_rng(seed)``.
        chunk: Poses per ``pf_batch`` call (progress granularity).
        progress: Show a tqdm progress bar on stderr.

    Returns:
        Values ``(P,)``.

    Raises:
        VisualizationError: unknown ``color_by``, p_f code not available, or ``cov``
            given but not accepted by ``pf_batch``.
        BadValuesError: a callable returned the wrong shape.
    """
    fid = resolve_frame(model, frame)
    qs = _check_qs(model, qs)
    data = model.createData() if data is None else data
    if callable(color_by):
        values = np.asarray(color_by(model, data, qs, fid), dtype=float)
        if values.shape != (qs.shape[0],):
            raise BadValuesError(
                f"color_by function returned shape {values.shape}; expected ({qs.shape[0]},)"
            )
        return values
    if color_by == "dexterity":
        return dexterity_values(model, fid, qs, data)
    if color_by != "pf":
        raise VisualizationError(
            f"color_by={color_by!r} is not a colouring; valid: 'pf', 'dexterity' or a callable"
        )
    if not (e_max > 0 and math.isfinite(e_max)):
        raise VisualizationError(f"e_max={e_max!r} must be a finite number > 0 [m]")
    try:
        from ..api import pf_batch
    except ImportError as exc:
        raise VisualizationError(
            "colouring by p_f needs pinclear.reliability.mc.pf_batch, which this install "
            f"does not provide ({exc}); use color_by='dexterity'"
        ) from exc
    import inspect

    kwargs = {"clearance": clearance, "e_max": float(e_max), "n_samples": int(n_samples)}
    if cov is not None:
        if "cov" not in inspect.signature(pf_batch).parameters:
            raise VisualizationError(
                f"cov={cov!r} was given but pf_batch{inspect.signature(pf_batch)} takes no "
                "cov; pass a clearance specification that carries it instead"
            )
        kwargs["cov"] = float(cov)
    chunk = max(1, int(chunk))
    starts = list(range(0, qs.shape[0], chunk))
    seeds = np.random.default_rng(seed).integers(0, 2**31 - 1, size=len(starts))
    out = np.empty(qs.shape[0])
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=qs.shape[0], desc="p_f", unit="pose", file=sys.stderr)
    try:
        for s0, sd in zip(starts, seeds, strict=True):
            block = qs[s0 : s0 + chunk]
            out[s0 : s0 + block.shape[0]] = np.asarray(
                pf_batch(model, data, block, fid, seed=int(sd), **kwargs), dtype=float
            ).reshape(-1)
            if bar is not None:
                bar.update(block.shape[0])
    finally:
        if bar is not None:
            bar.close()
    return out


def _segment_matrix(a: np.ndarray, b: np.ndarray, radius_scale: float = 1.0) -> np.ndarray:
    """4x4 matrix mapping a unit-height meshcat cylinder (axis y, centred) onto a-b."""
    d = b - a
    length = float(np.linalg.norm(d))
    T = np.eye(4)
    T[:3, 3] = 0.5 * (a + b)
    if length < 1e-12:
        T[:3, :3] = np.diag([radius_scale, 1e-9, radius_scale])
        return T
    y = d / length
    ref = np.array([1.0, 0.0, 0.0]) if abs(y[0]) < 0.9 else np.array([0.0, 0.0, 1.0])
    x = np.cross(y, ref)
    x /= np.linalg.norm(x)
    z = np.cross(x, y)
    T[:3, 0] = x * radius_scale
    T[:3, 1] = y * length
    T[:3, 2] = z * radius_scale
    return T


class ViewerScene:
    """A robot and workspace clouds in meshcat, live or recorded for a static page.

    Args:
        model: The kinematic model (a serial arm, or the tree of a closed-chain
            mechanism).
        visual_model: Its visual geometry (meshes), or None to draw links as cylinders
            between joint origins computed from the kinematics.
        frame: End-effector frame name or id (None: the last frame); drawn as a red
            sphere and, without visual geometry, joined to its parent joint.
        robot_name: Name used in titles.
        closures: Pairs of frames (names or ids) joined by an extra link, e.g. the
            loop closures of a parallel mechanism.
        zmq_url: Connect to the meshcat server at this zmq url.
        start_server: Start (and own) a meshcat server; ignored when ``zmq_url`` is set.
        timeout: Longest wait for a server, in [s].
        link_radius: Cylinder radius in [m] (default: 3% of the arm's size).

    Without ``zmq_url`` and ``start_server`` the scene is offline: it only records,
    for :meth:`static_html` / :meth:`write_html`.

    Raises:
        UnknownFrameError: an unknown ``frame``.
        ViewerTimeoutError: no meshcat server answered within ``timeout``.
        ServerStartError: the meshcat server process did not start.
    """

    def __init__(
        self,
        model: pin.Model,
        visual_model: pin.GeometryModel | None = None,
        *,
        frame: str | int | None = None,
        robot_name: str = "robot",
        closures: Sequence[tuple[str | int, str | int]] = (),
        zmq_url: str | None = None,
        start_server: bool = False,
        timeout: float = 5.0,
        link_radius: float | None = None,
    ):
        import meshcat

        self.model = model
        self.data = model.createData()
        self.frame_id = resolve_frame(model, frame)
        self.robot_name = str(robot_name)
        self._closures = [(resolve_frame(model, a), resolve_frame(model, b)) for a, b in closures]
        self.recorder = RecordingWindow()
        self.server: MeshcatServer | None = None
        self._live: LiveWindow | None = None
        try:
            if zmq_url is not None:
                self._live = LiveWindow(zmq_url, timeout=timeout, recorder=self.recorder)
            elif start_server:
                self.server = MeshcatServer(timeout=max(float(timeout), 10.0))
                self._live = LiveWindow(self.server.zmq_url, timeout=timeout, recorder=self.recorder)
            self.vis = meshcat.Visualizer(window=self._live or self.recorder)
            self.scale: ColorScale | None = None
            self.set_background()
            self.q = pin.neutral(model)
            self._visual_model = visual_model if (visual_model is not None and visual_model.ngeoms) else None
            if self._visual_model is not None:
                self._load_meshes()
            else:
                self._load_links(link_radius)
            self.vis[f"{ROOT}/robot/ee"].set_object(
                meshcat.geometry.Sphere(self._radius * 1.2),
                meshcat.geometry.MeshLambertMaterial(color=_EE_COLOR),
            )
            self.show_pose(self.q)
        except BaseException:
            self.close()
            raise

    # ------------------------------------------------------------------ geometry
    def _load_meshes(self) -> None:
        from pinocchio.visualize import MeshcatVisualizer

        gm = self._visual_model
        bad = [o.name for o in gm.geometryObjects if o.parentJoint >= self.model.njoints]
        if bad:
            raise VisualizationError(
                f"visual geometry {bad[:5]} hangs on joints the model does not have "
                f"(model has {self.model.njoints} joints); build the GeometryModel from this model"
            )
        self._viz = MeshcatVisualizer(self.model, None, gm)
        self._viz.initViewer(viewer=self.vis)
        import warnings

        with warnings.catch_warnings():
            warnings.simplefilter("ignore", UserWarning)
            self._viz.loadViewerModel(rootNodeName=f"{ROOT}/robot")
        self._geom_data = gm.createData()
        pin.framesForwardKinematics(self.model, self.data, pin.neutral(self.model))
        self._radius = 0.012 * max(self._arm_size(), 0.05)

    def _arm_size(self) -> float:
        """Distance base -> end-effector frame plus joint offsets at neutral, in [m]."""
        pin.framesForwardKinematics(self.model, self.data, pin.neutral(self.model))
        total = 0.0
        for j in range(1, self.model.njoints):
            p = self.model.parents[j]
            total += float(np.linalg.norm(self.data.oMi[j].translation - self.data.oMi[p].translation))
        fj = self.model.frames[self.frame_id].parentJoint
        total += float(
            np.linalg.norm(self.data.oMf[self.frame_id].translation - self.data.oMi[fj].translation)
        )
        return total

    def _load_links(self, link_radius: float | None) -> None:
        import meshcat.geometry as mg

        size = self._arm_size()
        r = float(link_radius) if link_radius is not None else 0.03 * max(size, 1e-3)
        if not (r > 0 and math.isfinite(r)):
            raise VisualizationError(f"link_radius={link_radius!r} must be a finite number > 0 [m]")
        self._radius = r
        self._segments: list[tuple[str, Callable[[], tuple[np.ndarray, np.ndarray]]]] = []
        oMi, oMf = self.data.oMi, self.data.oMf
        for j in range(1, self.model.njoints):
            p = self.model.parents[j]
            self._segments.append(
                (
                    f"{ROOT}/robot/links/{self.model.names[j]}",
                    lambda j=j, p=p: (oMi[p].translation, oMi[j].translation),
                )
            )
        fj = self.model.frames[self.frame_id].parentJoint
        self._segments.append(
            (
                f"{ROOT}/robot/links/to_{self.model.frames[self.frame_id].name}",
                lambda: (oMi[fj].translation, oMf[self.frame_id].translation),
            )
        )
        for k, (a, b) in enumerate(self._closures):
            self._segments.append(
                (
                    f"{ROOT}/robot/closures/{k}",
                    lambda a=a, b=b: (oMf[a].translation, oMf[b].translation),
                )
            )
        link_mat = mg.MeshLambertMaterial(color=_LINK_COLOR)
        for path, _ in self._segments:
            self.vis[path].set_object(mg.Cylinder(1.0, 1.0), link_mat)
        joint_mat = mg.MeshLambertMaterial(color=_JOINT_COLOR)
        for j in range(1, self.model.njoints):
            self.vis[f"{ROOT}/robot/joints/{self.model.names[j]}"].set_object(mg.Sphere(1.5 * r), joint_mat)

    def _transforms(self, q: np.ndarray) -> dict[str, np.ndarray]:
        """World matrices of every robot node at configuration ``q``."""
        pin.framesForwardKinematics(self.model, self.data, q)
        out: dict[str, np.ndarray] = {}
        if self._visual_model is not None:
            gm, gd = self._visual_model, self._geom_data
            pin.updateGeometryPlacements(self.model, self.data, gm, gd)
            for i, obj in enumerate(gm.geometryObjects):
                T = gd.oMg[i].homogeneous.copy()
                T[:3, :3] = T[:3, :3] @ np.diag(obj.meshScale)
                out[self._viz.getViewerNodeName(obj, pin.GeometryType.VISUAL)] = T
        else:
            for path, ends in self._segments:
                a, b = ends()
                out[path] = _segment_matrix(np.array(a), np.array(b), self._radius)
            for j in range(1, self.model.njoints):
                out[f"{ROOT}/robot/joints/{self.model.names[j]}"] = self.data.oMi[j].homogeneous.copy()
        out[f"{ROOT}/robot/ee"] = self.data.oMf[self.frame_id].homogeneous.copy()
        return out

    # ------------------------------------------------------------------ public
    def show_pose(self, q) -> None:
        """Place the robot at configuration ``q`` (``(nq,)``, [rad] / [m]).

        Raises:
            BadConfigurationError: wrong length or non-finite entries.
        """
        q = _check_q(self.model, q)
        for path, T in self._transforms(q).items():
            self.vis[path].set_transform(T)
        self.q = q

    def animate(self, qs, *, fps: float = 2.0, loop: bool = True) -> None:
        """Add a meshcat animation stepping through the configurations ``qs``.

        Args:
            qs: Configurations ``(K, nq)``.
            fps: Configurations per second [1/s].
            loop: Repeat forever (else play once).
        """
        from meshcat.animation import Animation

        qs = _check_qs(self.model, qs)
        if not (fps > 0 and math.isfinite(fps)):
            raise VisualizationError(f"fps={fps!r} must be a finite number > 0 [1/s]")
        anim = Animation(default_framerate=fps)
        for k, q in enumerate(qs):
            with anim.at_frame(self.vis, k) as frame:
                for path, T in self._transforms(q).items():
                    node = frame[path]
                    node.set_transform(T)
                    node.set_property("scale", "vector3", np.linalg.norm(T[:3, :3], axis=0).tolist())
        self.vis.set_animation(anim, play=True, repetitions=10**6 if loop else 1)

    def add_cloud(
        self,
        points,
        values,
        *,
        scale: ColorScale | None = None,
        log_scale: bool = True,
        label: str = "p_f",
        floor: float | None = None,
        point_size: float | None = None,
        name: str = "cloud",
    ) -> ColorScale:
        """Add a point cloud coloured by ``values`` with viridis.

        Args:
            points: Positions ``(P, 3)`` in [m], world frame.
            values: One value per point ``(P,)``.
            scale: A ready colour scale (overrides ``log_scale``/``label``/``floor``).
            log_scale: Logarithmic colours (for p_f); zeros are drawn at the floor.
            label: Quantity name for the legend.
            floor: Log scale floor (see :func:`color_scale`).
            point_size: Point size in [m] (default 1.2% of the cloud's extent).
            name: Node name, to show several clouds.

        Returns:
            The colour scale used (also kept for the legend).

        Raises:
            BadValuesError: mismatched lengths, bad shapes, NaN or infinite entries.
        """
        import meshcat.geometry as mg

        pts = np.asarray(points, dtype=float)
        if pts.ndim != 2 or pts.shape[1] != 3:
            raise BadValuesError(f"points must have shape (P, 3); got {pts.shape}")
        vals = np.asarray(values, dtype=float)
        if vals.ndim != 1 or vals.shape[0] != pts.shape[0]:
            raise BadValuesError(
                f"values must have shape (P,) = ({pts.shape[0]},) to match points; got {vals.shape}"
            )
        if not np.isfinite(pts).all():
            raise BadValuesError("points contain non-finite coordinates")
        if scale is None:
            scale = color_scale(vals, log=log_scale, floor=floor, label=label)
        rgb = scale.rgb(vals)
        if point_size is None:
            extent = float(np.linalg.norm(pts.max(axis=0) - pts.min(axis=0))) if len(pts) else 0.0
            point_size = 0.012 * extent if extent > 0 else 0.01
        if not (point_size > 0 and math.isfinite(point_size)):
            raise VisualizationError(f"point_size={point_size!r} must be a finite number > 0 [m]")
        self.vis[f"{ROOT}/clouds/{name}"].set_object(
            mg.PointCloud(pts.T.astype(np.float32), rgb.T.astype(np.float32), size=float(point_size))
        )
        self.scale = scale
        self._cloud_points = pts
        return scale

    def set_background(self, top=(1.0, 1.0, 1.0), bottom=(0.86, 0.87, 0.9)) -> None:
        """Background gradient colours, RGB in [0, 1] (light by default, so both ends of
        viridis stand out)."""
        self.vis["/Background"].set_property("top_color", [float(c) for c in top])
        self.vis["/Background"].set_property("bottom_color", [float(c) for c in bottom])

    def set_camera(self, target, position) -> None:
        """Point the default camera from ``position`` at ``target`` (world, [m])."""
        import meshcat.transformations as tf

        target = np.asarray(target, dtype=float)
        rel = np.asarray(position, dtype=float) - target
        self.vis["/Cameras/default"].set_transform(tf.translation_matrix(target))
        # the camera node is y-up: world (x, y, z) is (x, z, -y) there
        self.vis["/Cameras/default/rotated/<object>"].set_property(
            "position", [float(rel[0]), float(rel[2]), float(-rel[1])]
        )

    def frame_all(self, direction=(1.0, -1.4, 0.9), margin: float = 1.6) -> None:
        """Aim the camera at the robot and clouds from ``direction`` (world axes)."""
        pts = [T[:3, 3] for T in self._transforms(self.q).values()]
        pts.append(np.zeros(3))
        cloud = getattr(self, "_cloud_points", None)
        if cloud is not None and len(cloud):
            pts.extend([cloud.min(axis=0), cloud.max(axis=0)])
        pts = np.array(pts)
        lo, hi = pts.min(axis=0), pts.max(axis=0)
        center = 0.5 * (lo + hi)
        radius = max(0.5 * float(np.linalg.norm(hi - lo)), 0.05)
        d = np.asarray(direction, dtype=float)
        d /= np.linalg.norm(d)
        # fov of meshcat's camera is 75 deg vertically: distance for the sphere to fit
        dist = margin * radius / math.tan(math.radians(75.0 / 2))
        self.set_camera(center, center + dist * d)

    def legend_lines(self, *, e_max=None, cov=None, method=None, extra: str = "") -> list[str]:
        """Title lines stating robot, e_max, cov and method (those given)."""
        head = f"pinclear: {self.robot_name}"
        if extra:
            head += f" - {extra}"
        lines = [head]
        facts = []
        if e_max is not None:
            facts.append(f"e_max = {e_max:g} m")
        if cov is not None:
            facts.append(f"cov = {cov:.4g}")
        if method:
            facts.append(f"method: {method}")
        if facts:
            lines.append(", ".join(facts))
        return lines

    def static_html(self, *, title: str | None = None, lines: Sequence[str] | None = None) -> str:
        """The scene as a standalone HTML page (no server needed), with a legend."""
        lines = list(lines) if lines is not None else self.legend_lines()
        title = title if title is not None else " | ".join(lines)
        return static_page(self.recorder.commands(), title=title, overlay=legend_html(self.scale, lines))

    def write_html(
        self, path: str | Path, *, title: str | None = None, lines: Sequence[str] | None = None
    ) -> Path:
        """Write :meth:`static_html` atomically to ``path``; returns the path."""
        return write_text_atomic(path, self.static_html(title=title, lines=lines))

    @property
    def web_url(self) -> str | None:
        """The browser url of the live server, None offline."""
        return self._live.web_url if self._live is not None else None

    def close(self) -> None:
        """Close the connection and stop the server this scene started (idempotent)."""
        live, self._live = getattr(self, "_live", None), None
        if live is not None:
            live.close()
        server, self.server = getattr(self, "server", None), None
        if server is not None:
            server.close()

    def __enter__(self) -> ViewerScene:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def write_cloud_html(
    path: str | Path,
    model: pin.Model,
    points,
    values,
    *,
    robot_name: str,
    q=None,
    visual_model: pin.GeometryModel | None = None,
    log_scale: bool = True,
    label: str = "p_f",
    title_extra: str = "",
    frame: str | int | None = None,
    floor: float | None = None,
    poses=None,
    e_max: float | None = None,
    cov: float | None = None,
    method: str | None = None,
) -> Path:
    """Write a standalone page: the robot at ``q`` and a cloud coloured by ``values``.

    Args:
        path: Output ``.html`` file (written atomically).
        model: The kinematic model.
        points: Cloud positions ``(P, 3)`` in [m].
        values: Colour values ``(P,)`` (p_f: log scale, zeros clipped to a floor).
        robot_name: Name in the title and legend.
        q: Pose to draw (default neutral).
        visual_model: Visual meshes, or None for cylinders between joints.
        log_scale: Logarithmic colours.
        label: Quantity name in the legend.
        title_extra: Appended to the title line.
        frame: End-effector frame (default: the last frame).
        floor: Log-scale floor (see :func:`color_scale`).
        poses: Optional configurations ``(K, nq)`` to animate through.
        e_max: Threshold [m] stated in the legend.
        cov: Coefficient of variation stated in the legend.
        method: Reliability method stated in the legend.

    Returns:
        The written path.
    """
    with ViewerScene(model, visual_model, frame=frame, robot_name=robot_name) as scene:
        if q is not None:
            scene.show_pose(q)
        scene.add_cloud(points, values, log_scale=log_scale, label=label, floor=floor)
        if poses is not None:
            scene.animate(poses)
        scene.frame_all()
        lines = scene.legend_lines(e_max=e_max, cov=cov, method=method, extra=title_extra)
        return scene.write_html(path, lines=lines)
