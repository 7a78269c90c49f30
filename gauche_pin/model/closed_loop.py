"""The platform as a Pinocchio closed-loop multibody.

:func:`build_model` generates the URDF of a geometry (see
:mod:`gauche_pin.model.urdf`) and loads it; :func:`load_model` loads the
committed ``urdf/main_gauche.urdf`` and its loop sidecar. Both return a
:class:`ClosedLoopModel`, which holds the ``pin.Model`` of the opened tree,
the six 3-D point loops, and the indices a simulator or a test needs.

Configuration layout (nq = 31, nv = 30 with dampers): per leg the universal
joint (2 revolutes), the jack (prismatic, its length [m]) and the damper
(prismatic, its deflection [m]), then the platform free-flyer. Never
hard-code indices; use the ``*_idx_q`` / ``*_idx_v`` attributes.

Free-flyer convention: q holds (p, quaternion xyzw) of the platform centre C
in the base frame; v holds the twist in the *platform* frame (Pinocchio's
LOCAL convention) -- :meth:`ClosedLoopModel.platform_twist_world` converts.
"""

from __future__ import annotations

import dataclasses
import functools
import tomllib
from collections.abc import Sequence
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin

from .._checks import as_array, split_pose
from .._config import build
from ..errors import (
    ConfigurationError,
    GauchePinError,
    GeometryError,
    MissingFileError,
    StrokeLimitError,
)
from ..geometry import Geometry
from ..spec import LegSpec
from .urdf import MassProperties, loops_text, urdf_text

__all__ = ["ClosedLoopModel", "LoopClosure", "build_model", "load_model", "model_file"]


@dataclasses.dataclass(frozen=True)
class LoopClosure:
    """A loop closure of the sidecar file.

    Attributes:
        name: loop name.
        type: ``"point"``, a 3-D point constraint (spherical joint).
        frame1: frame on the leg side (its origin must meet frame2's).
        frame2: frame on the platform side.
    """

    name: str
    type: str
    frame1: str
    frame2: str


_ROBOT_KEYS = {"urdf", "name", "family", "nominal_position", "nominal_rotation"}


def model_file(name: str) -> Path:
    """Path of a file shipped in the package's model directory (``urdf/``).

    Works from an installed package as well as from a source checkout.

    Raises:
        MissingFileError: no such file.
    """
    try:
        candidate = Path(str(resources.files("gauche_pin.urdf").joinpath(name)))
    except (ModuleNotFoundError, TypeError):  # pragma: no cover - broken install
        candidate = Path(__file__).resolve().parents[2] / "urdf" / name
    if not candidate.is_file():
        raise MissingFileError(str(candidate), "model file")
    return candidate


def _parse_loops(text: str, source: str, urdf_name: str | None = None
                 ) -> tuple[dict[str, Any], tuple[LoopClosure, ...]]:
    """Parse and check a loop sidecar: loop k must hold ``leg{k}_tip`` on
    ``platform_B{k}``, each leg exactly once."""
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigurationError(f"invalid TOML: {exc}", source) from exc
    unknown = set(data) - {"robot", "legs", "loop"}
    if unknown:
        raise ConfigurationError("unknown table", source, sorted(unknown)[0])
    robot = data.get("robot")
    if not isinstance(robot, dict):
        raise ConfigurationError("missing [robot] table", source, "robot")
    unknown = set(robot) - _ROBOT_KEYS
    if unknown:
        raise ConfigurationError("unknown key", source, "robot." + sorted(unknown)[0])
    if urdf_name is not None and "urdf" in robot and robot["urdf"] != urdf_name:
        raise ConfigurationError(f"the sidecar is for {robot['urdf']!r}, not {urdf_name!r}",
                                 source, "robot.urdf")
    loops_raw = data.get("loop")
    if not isinstance(loops_raw, list) or len(loops_raw) != 6:
        n = len(loops_raw) if isinstance(loops_raw, list) else 0
        raise ConfigurationError(f"expected 6 [[loop]] tables, got {n}", source, "loop")
    keys = {"name", "type", "frame1", "frame2"}
    loops = []
    for k, entry in enumerate(loops_raw):
        where = f"loop[{k}]"
        if not isinstance(entry, dict):
            raise ConfigurationError(f"each loop must be a table, got {entry!r}", source, where)
        if set(entry) != keys:
            extra = sorted(set(entry) ^ keys)[0]
            raise ConfigurationError("each [[loop]] needs exactly name, type, frame1, frame2",
                                     source, f"{where}.{extra}")
        for key in sorted(keys):
            if not isinstance(entry[key], str):
                raise ConfigurationError(f"must be a string, got {entry[key]!r}", source,
                                         f"{where}.{key}")
        if entry["type"] != "point":
            raise ConfigurationError(f"only 'point' loops are supported, got {entry['type']!r}",
                                     source, f"{where}.type")
        for key, expected in (("frame1", f"leg{k + 1}_tip"), ("frame2", f"platform_B{k + 1}")):
            if entry[key] != expected:
                raise ConfigurationError(
                    f"loop {k + 1} must join leg{k + 1}_tip to platform_B{k + 1}, got "
                    f"{entry[key]!r}", source, f"{where}.{key}")
        loops.append(LoopClosure(**{key: entry[key] for key in keys}))
    names = [lp.name for lp in loops]
    if len(set(names)) != len(names):
        raise ConfigurationError(f"duplicate loop names in {names}", source, "loop")
    legs = data.get("legs")
    if not isinstance(legs, dict):
        raise ConfigurationError("missing [legs] table (the legs' hardware, a LegSpec)", source,
                                 "legs")
    robot = {**robot, "legs": build(LegSpec, legs, source, "legs.")}
    return robot, tuple(loops)


def _robot_geometry(robot: dict[str, Any], source: str, A: np.ndarray, B: np.ndarray,
                    default_name: str) -> Geometry:
    """The :class:`Geometry` of a sidecar's ``[robot]`` table (with its parsed
    ``legs``), typed errors only."""
    for key in ("nominal_position", "nominal_rotation"):
        if key not in robot:
            raise ConfigurationError("missing key", source, f"robot.{key}")
    name = robot.get("name", default_name)
    family = robot.get("family", "general")
    for key, value in (("name", name), ("family", family)):
        if not isinstance(value, str):
            raise ConfigurationError(f"must be a string, got {value!r}", source, f"robot.{key}")
    try:
        p = as_array(robot["nominal_position"], "nominal_position", (3,))
        R = as_array(robot["nominal_rotation"], "nominal_rotation", (3, 3))
        H = np.eye(4)
        H[:3, :3] = R
        H[:3, 3] = p
        return Geometry(A, B, H, legs=robot["legs"], name=name, family=family)
    except GauchePinError as exc:
        field = getattr(exc, "name", None)
        raise ConfigurationError(str(exc), source,
                                 f"robot.{field}" if isinstance(field, str) else "robot") from exc


def _frame_id(model: pin.Model, name: str, source: str) -> int:
    if not model.existFrame(name):
        raise ConfigurationError(f"frame {name!r} is not in the URDF", source, "loop")
    return int(model.getFrameId(name))


def _joint_id(model: pin.Model, name: str) -> int:
    if not model.existJointName(name):
        raise GeometryError(f"the URDF has no joint named {name!r}")
    return int(model.getJointId(name))


@dataclasses.dataclass(frozen=True, eq=False)
class ClosedLoopModel:
    """A six-leg platform as a Pinocchio model of its opened tree plus loops.

    Build it with :func:`build_model` or :func:`load_model`.

    Attributes:
        model: the ``pin.Model`` of the opened tree (treat it as read-only).
        geometry: the platform geometry it was generated from.
        loops: the six loop closures (leg tip on B_i).
        platform_joint: joint id of the platform free-flyer.
        universal_joints: per leg, the two revolute joint ids at A_i.
        jack_joints: per leg, the actuated prismatic joint id.
        damper_joints: per leg, the damper prismatic joint id.
        tip_frames: per leg, the frame id of the leg tip (frame1 of the loop).
        platform_frames: per leg, the frame id of B_i on the platform.
        constraint_models: the loops as Pinocchio constraint models (cached).
    """

    model: pin.Model
    geometry: Geometry
    loops: tuple[LoopClosure, ...]
    platform_joint: int
    universal_joints: tuple[tuple[int, int], ...]
    jack_joints: tuple[int, ...]
    damper_joints: tuple[int, ...]
    tip_frames: tuple[int, ...]
    platform_frames: tuple[int, ...]

    # -- index helpers ------------------------------------------------------

    def _iq(self, joints: Sequence[int]) -> np.ndarray:
        return np.array([self.model.joints[j].idx_q for j in joints])

    def _iv(self, joints: Sequence[int]) -> np.ndarray:
        return np.array([self.model.joints[j].idx_v for j in joints])

    @property
    def jack_idx_q(self) -> np.ndarray:
        """Indices in q of the six jack lengths."""
        return self._iq(self.jack_joints)

    @property
    def jack_idx_v(self) -> np.ndarray:
        """Indices in v of the six jack speeds."""
        return self._iv(self.jack_joints)

    @property
    def damper_idx_q(self) -> np.ndarray:
        """Indices in q of the six damper deflections."""
        return self._iq(self.damper_joints)

    @property
    def damper_idx_v(self) -> np.ndarray:
        """Indices in v of the six damper deflection rates."""
        return self._iv(self.damper_joints)

    @property
    def universal_idx_v(self) -> np.ndarray:
        """Indices in v of the twelve universal-joint rates, leg by leg."""
        return self._iv([j for pair in self.universal_joints for j in pair])

    @property
    def platform_idx_q(self) -> slice:
        """Slice of q holding the platform (position, quaternion xyzw)."""
        i = self.model.joints[self.platform_joint].idx_q
        return slice(i, i + 7)

    @property
    def platform_idx_v(self) -> slice:
        """Slice of v holding the platform twist (LOCAL frame)."""
        i = self.model.joints[self.platform_joint].idx_v
        return slice(i, i + 6)

    @property
    def leg_frame_placements(self) -> tuple[pin.SE3, ...]:
        """Placements (at A_i, base frame) of the universal joints' frames."""
        return tuple(pin.SE3(self.model.jointPlacements[u1]) for u1, _ in self.universal_joints)

    # -- configurations -----------------------------------------------------

    def closed_configuration(self, pose: Any, damper_deflections: Any = None,
                             check_limits: bool = True) -> np.ndarray:
        """Configuration q (nq,) in which every loop is closed.

        Args:
            pose: pose of the platform centre C.
            damper_deflections: (6,) damper deflections δ_i [m] (default 0);
                the jack lengths are then ρ_i − δ_i.
            check_limits: raise when a jack or a damper leaves its range.

        Raises:
            GeometryError: a leg would need a universal-joint angle beyond
                ±90° (the pose is not reachable with this joint layout), or a
                damper deflection beyond its range.
            StrokeLimitError: a jack length beyond the jack's range.
        """
        p, R = split_pose(pose)
        delta = np.zeros(6) if damper_deflections is None else as_array(
            damper_deflections, "damper_deflections", (6,))
        q = pin.neutral(self.model)
        q[self.platform_idx_q] = pin.SE3ToXYZQUAT(pin.SE3(R, p))
        B = self.geometry.platform_points @ R.T + p
        for i, (u1, u2) in enumerate(self.universal_joints):
            M = self.model.jointPlacements[u1]
            d = M.rotation.T @ (B[i] - M.translation)  # leg vector, leg frame
            rho = float(np.linalg.norm(d))
            n = d / rho
            # Rx(α)·Ry(β)·z = (sin β, −sin α cos β, cos α cos β)
            if n[2] <= 0.0:
                raise GeometryError(f"leg {i + 1} points {np.degrees(np.arccos(n[2])):.1f}° "
                                    "away from its universal joint's axis (limit 90°)")
            q[self.model.joints[u1].idx_q] = np.arctan2(-n[1], n[2])
            q[self.model.joints[u2].idx_q] = np.arcsin(np.clip(n[0], -1.0, 1.0))
            q[self.model.joints[self.jack_joints[i]].idx_q] = rho - delta[i]
            q[self.model.joints[self.damper_joints[i]].idx_q] = delta[i]
        if check_limits:
            self._check_limits(q)
        return q

    def _check_limits(self, q: np.ndarray) -> None:
        lo, hi = self.model.lowerPositionLimit, self.model.upperPositionLimit
        for i, (jack, damper) in enumerate(zip(self.jack_idx_q, self.damper_idx_q, strict=True)):
            if not lo[jack] <= q[jack] <= hi[jack]:
                raise StrokeLimitError(i + 1, float(q[jack]), (float(lo[jack]), float(hi[jack])))
            if not lo[damper] <= q[damper] <= hi[damper]:
                raise GeometryError(
                    f"leg {i + 1} damper deflection {q[damper]:.6g} m is outside its range "
                    f"[{lo[damper]:.6g}, {hi[damper]:.6g}] m")

    def platform_pose(self, q: Any) -> pin.SE3:
        """Pose of the platform centre C in configuration q."""
        qq = as_array(q, "q", (self.model.nq,))
        return pin.XYZQUATToSE3(qq[self.platform_idx_q])

    def leg_lengths(self, q: Any) -> np.ndarray:
        """Measured leg lengths ρ_i = jack_i + damper_i (6,) [m] in q."""
        qq = as_array(q, "q", (self.model.nq,))
        return qq[self.jack_idx_q] + qq[self.damper_idx_q]

    def loop_residual(self, q: Any, data: pin.Data | None = None) -> np.ndarray:
        """Loop-closure error (18,) [m]: leg tip minus B_i, world axes, leg by leg."""
        qq = as_array(q, "q", (self.model.nq,))
        data = self.model.createData() if data is None else data
        pin.framesForwardKinematics(self.model, data, qq)
        return np.concatenate([
            data.oMf[t].translation - data.oMf[b].translation
            for t, b in zip(self.tip_frames, self.platform_frames, strict=True)
        ])

    def loop_jacobian(self, q: Any, data: pin.Data | None = None) -> np.ndarray:
        """Jacobian (18, nv) of :meth:`loop_residual` (world-aligned point
        velocities of the tip minus those of B_i), from frame Jacobians."""
        qq = as_array(q, "q", (self.model.nq,))
        data = self.model.createData() if data is None else data
        pin.computeJointJacobians(self.model, data, qq)
        pin.updateFramePlacements(self.model, data)
        rf = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
        rows = []
        for t, b in zip(self.tip_frames, self.platform_frames, strict=True):
            Jt = pin.getFrameJacobian(self.model, data, t, rf)[:3]
            Jb = pin.getFrameJacobian(self.model, data, b, rf)[:3]
            rows.append(Jt - Jb)
        return np.vstack(rows)

    @functools.cached_property
    def constraint_models(self) -> Any:
        """The six loops as legacy ``pin.RigidConstraintModel`` (built once);
        see :meth:`rigid_constraint_models` for a fresh, mutable copy."""
        return self.rigid_constraint_models()

    def rigid_constraint_models(self) -> Any:
        """The loops as legacy ``pin.RigidConstraintModel`` (CONTACT_3D, LOCAL),
        in a ``pin.StdVec_RigidConstraintModel`` as ``constraintDynamics``
        expects. Each holds the leg tip (joint 1) on B_i (joint 2)."""
        vec = pin.StdVec_RigidConstraintModel()
        for loop, t, b in zip(self.loops, self.tip_frames, self.platform_frames, strict=True):
            ft, fb = self.model.frames[t], self.model.frames[b]
            cm = pin.RigidConstraintModel(
                pin.ContactType.CONTACT_3D, self.model,
                ft.parentJoint, ft.placement, fb.parentJoint, fb.placement,
                pin.ReferenceFrame.LOCAL,
            )
            cm.name = loop.name
            vec.append(cm)
        return vec

    def point_anchor_constraint_models(self) -> list[Any]:
        """The loops as Pinocchio 4.x ``pin.ConstraintModel`` wrapping
        ``pin.PointAnchorConstraintModel`` (for residuals, Jacobians and the
        Cholesky/ADMM path)."""
        out = []
        for loop, t, b in zip(self.loops, self.tip_frames, self.platform_frames, strict=True):
            ft, fb = self.model.frames[t], self.model.frames[b]
            pa = pin.PointAnchorConstraintModel(self.model, ft.parentJoint, ft.placement,
                                                fb.parentJoint, fb.placement)
            pa.name = loop.name
            out.append(pin.ConstraintModel(pa))
        return out

    def platform_twist_world(self, q: Any, v: Any) -> np.ndarray:
        """Twist (v_C, ω) of the platform at C in world axes from (q, v)."""
        R = self.platform_pose(q).rotation
        vv = as_array(v, "v", (self.model.nv,))[self.platform_idx_v]
        return np.concatenate([R @ vv[:3], R @ vv[3:]])


def _assemble(model: pin.Model, geometry: Geometry, loops: tuple[LoopClosure, ...],
              source: str) -> ClosedLoopModel:
    if len(loops) != 6:
        raise ConfigurationError(f"expected 6 loops, got {len(loops)}", source, "loop")
    tips = tuple(_frame_id(model, lp.frame1, source) for lp in loops)
    plats = tuple(_frame_id(model, lp.frame2, source) for lp in loops)
    return ClosedLoopModel(
        model=model,
        geometry=geometry,
        loops=loops,
        platform_joint=_joint_id(model, "platform"),
        universal_joints=tuple((_joint_id(model, f"leg{k}_u1"), _joint_id(model, f"leg{k}_u2"))
                               for k in range(1, 7)),
        jack_joints=tuple(_joint_id(model, f"leg{k}_jack") for k in range(1, 7)),
        damper_joints=tuple(_joint_id(model, f"leg{k}_damper") for k in range(1, 7)),
        tip_frames=tips,
        platform_frames=plats,
    )


def build_model(geometry: Geometry, masses: MassProperties | None = None) -> ClosedLoopModel:
    """Generate the URDF of ``geometry`` in memory and load it with its loops.

    Args:
        geometry: any platform geometry.
        masses: link masses and inertias (default :class:`MassProperties`);
            :meth:`MassProperties.massless_legs` for statics checks.
    """
    model = pin.buildModelFromXML(urdf_text(geometry, masses))
    _, loops = _parse_loops(loops_text(geometry), "<generated>")
    return _assemble(model, geometry, loops, "<generated>")


def load_model(urdf_path: str | Path | None = None,
               loops_path: str | Path | None = None) -> ClosedLoopModel:
    """Load a URDF and its loop sidecar (default: the committed main gauche).

    The geometry is read back from the files: A_i from the universal joints'
    placements, b_i from the ``platform_B{i}`` frames, the legs' hardware
    from the sidecar's ``[legs]`` table (checked against the URDF's jack and
    damper limits), and the nominal pose, name and family from its
    ``[robot]`` table.

    Args:
        urdf_path: a URDF file; default ``urdf/main_gauche.urdf`` (found in
            the installed package).
        loops_path: its sidecar; default ``<urdf stem>.loops.toml`` beside it.

    Raises:
        MissingFileError: a file does not exist.
        ConfigurationError: the sidecar is malformed or names unknown frames.
    """
    upath = model_file("main_gauche.urdf") if urdf_path is None else Path(urdf_path)
    if not upath.is_file():
        raise MissingFileError(str(upath), "URDF file")
    lpath = upath.with_name(upath.name.removesuffix(".urdf") + ".loops.toml") \
        if loops_path is None else Path(loops_path)
    if not lpath.is_file():
        raise MissingFileError(str(lpath), "loop-closure sidecar")
    source = str(lpath)
    robot, loops = _parse_loops(lpath.read_text(encoding="utf-8"), source, upath.name)
    model = pin.buildModelFromUrdf(str(upath))
    u1 = [_joint_id(model, f"leg{k}_u1") for k in range(1, 7)]
    jacks = [_joint_id(model, f"leg{k}_jack") for k in range(1, 7)]
    dampers = [_joint_id(model, f"leg{k}_damper") for k in range(1, 7)]
    plat = [model.frames[_frame_id(model, f"platform_B{k}", source)] for k in range(1, 7)]
    A = np.array([model.jointPlacements[j].translation for j in u1])
    B = np.array([f.placement.translation for f in plat])
    jq = [model.joints[j].idx_q for j in jacks]
    dq = [model.joints[j].idx_q for j in dampers]
    lo, hi = model.lowerPositionLimit[jq], model.upperPositionLimit[jq]
    dmax = model.upperPositionLimit[dq]
    if np.ptp(lo) > 0.0 or np.ptp(hi) > 0.0 or np.ptp(dmax) > 0.0:
        raise GeometryError("the six legs must share one stroke and one damper range")
    # The jack's range is the leg stroke less the damper's travel at each end.
    legs: LegSpec = robot["legs"]
    stroke = (float(lo[0] - dmax[0]), float(hi[0] + dmax[0]))
    if (abs(stroke[0] - legs.stroke[0]) > 1e-12 or abs(stroke[1] - legs.stroke[1]) > 1e-12
            or abs(float(dmax[0]) - legs.max_damper_deflection) > 1e-12):
        raise ConfigurationError(
            f"the URDF's jack and damper limits give the stroke {stroke} m and the damper "
            f"travel ±{float(dmax[0]):.6g} m, not the sidecar's {legs.stroke} m and "
            f"±{legs.max_damper_deflection:.6g} m", source, "legs.stroke")
    geometry = _robot_geometry(robot, source, A, B, upath.stem)
    return _assemble(model, geometry, loops, source)
