"""Closed-loop dynamics of the platform with its legs (Pinocchio).

The multibody is the opened tree of :mod:`gauche_pin.model` (free-flyer
platform; per leg a universal joint, the jack and the damper) closed by six
3-D point loops, integrated with Pinocchio's constrained dynamics
(``pin.constraintDynamics`` on legacy ``RigidConstraintModel`` loops).

**Legs.** Each jack is a velocity-servoed prismatic joint: its speed is
imposed by the actuator (RR-1003 §2.3), so the jack is a *prescribed* motion
(a rheonomic coordinate). In series, the elastic damper is a spring-damper
along the leg, force ``k·δ + c·δ̇`` in tension with k = 800 N/cm (§4.2) and
a damping c that the report does not give (an assumption, default
100 N·s/m). The jacks are limited to 150 daN: when a leg force would
reach 97 % of the limit, the servo's current limit stalls the jack; should
the platform's motion still carry the force beyond the limit, the jack's
mechanical overload clutch slips, so that ``|k·δ + c·δ̇| ≤ F_max`` after
every step. A slip is a limit the hardware enforces, not a commanded speed:
it may move a jack faster than the servo's 2 cm/s, and is reported apart
(``force_limited`` and the real jack rates ``u``, beside the servo's
``drive_speeds``).

**Masses.** The platform (plate and an optional payload) is a rigid body;
the leg tips (damper and spherical joint) move with it at the B_i, as point
masses (the URDF's 1e-6 kg·m² tip inertia, 1.5e-5 of a leg's, is dropped).
The legs keep their rotational inertia about A_i (jack body and rod, the rod
at its nominal length) but carry no weight: as in the report's own
calibration model (§2.4.2, "F = Σ f_i n_i = (m + M) g"), the legs are
two-force members whose weight goes to the base. This is a documented
simplification; it makes the sensed leg forces exactly those of the
platform's load. ``tests/test_dynamics.py`` checks these inertias against
the committed URDF's, read independently of this module.

**The integrated model.** Since the jacks are prescribed and the damper
joint transmits only its own spring force along the leg, the jack's motion
does not reach the platform: the tree with the jacks locked (24 DOF: the
platform, then per leg the universal joint and the leg length ρ_i = jack +
damper) has exactly the platform dynamics of the 30-DOF URDF tree. The tests
check this against an exact KKT solve and against ``constraintDynamics`` on
the URDF tree.

**Integration: coordinate partitioning.** 24 velocities minus 18 loop rows
leave the platform's 6; the independent coordinates are the platform pose T
and body twist ν, and the jack lengths j. They are integrated with the
semi-implicit Euler scheme, step ``dt`` = 1 ms by default::

    ν ← ν + dt·a,   T ← T·exp(dt·ν),   j ← j + dt·u

with ``u`` the jacks' rates: the executed servo speeds, corrected after the
step for stroke ends and clutch slips (:meth:`PlatformDynamics._limits`).
The dependent coordinates (universal angles, leg lengths and their rates)
are solved in closed form from (T, ν, j), an exact projection onto the loop
manifold, so the loop residual stays at round-off (≈1e-16 m) however long
the run; there is no drift to correct.

**The acceleration.** The forces on the platform (leg springs, contacts,
gravity on the moving mass) are exact at every step, and so are the leg
lengths, rates and forces (:meth:`PlatformDynamics._legs`, closed form from
(T, ν, j, u)). The leg forces reach the platform through the body-frame
inverse Jacobian at the *current* pose, τ = J_b(T)ᵀ·(−f), so the geometric
stiffness of the loaded legs (their directions turning with the platform) is
exact too. Only the reduced inverse mass matrix M⁻¹ (the inertia of the
platform and of the swinging legs: ∂a/∂τ of ``pin.constraintDynamics``, from
the KKT factorisation it computes) and the velocity terms are held between
evaluations: they are evaluated after at most ``operator_refresh`` = 20 steps,
or as soon as a leg length has moved by ``refresh_distance`` = 10 µm, and
applied as ``a = M⁻¹·(τ_platform + J_b(T)ᵀ·τ_legs) + bias`` in between.
M⁻¹ varies only with the legs' swing and the velocity terms with ν², so the
held map predicts the acceleration within 1 % even after a violent kick
(5 cm/s, 2 rad/s), and a free undamped oscillation keeps its energy as with
an exact evaluation at every step (tests: a 2 mm/s kick, 5 s, with and
without a 20 kg payload). ``operator_refresh = 1`` evaluates everything
exactly at every step.

**Step size and stability.** Semi-implicit Euler on a mode of frequency ω
with the dampers' proportional damping (c/k)·ω² is stable iff
ω²·dt·(dt + 2c/k) < 4 (ω·dt < 2 without damping). The stiffest mode of the
main gauche (vertical and tilting, ≈ 370 rad/s) puts the limit at
dt ≈ 4.3 ms with c = 100 N·s/m; 1 ms is well inside it. The limit is
computed at construction and at every :meth:`PlatformDynamics.reset` pose
and a step beyond 90 % of it is refused (:class:`ConfigurationError`); a
state that still becomes non-finite raises
:class:`~gauche_pin.errors.SimulationDivergedError` at the step it happens.
Contacts add their own stiffness (see their classes).
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import numpy as np
import pinocchio as pin

from .._checks import as_array, as_scalar, split_pose
from .._config import Params, param
from ..errors import ConfigurationError, SimulationDivergedError, StrokeLimitError
from ..geometry import Geometry
from ..model.closed_loop import ClosedLoopModel, build_model
from ..model.urdf import MassProperties
from ..statics import leg_forces_from_wrench

__all__ = ["DynamicsParams", "PlatformDynamics"]

MAX_PAYLOAD_OFFSET = 1.0
"""Farthest payload centre of mass from C accepted [m] (the platform is 20 cm wide)."""

GRAVITY = np.array([0.0, 0.0, -9.81])  # [m/s²]


STABILITY_MARGIN = 0.9
"""The step ``dt`` must stay below this fraction of the semi-implicit Euler
stability limit at the reset pose (the stiffest mode changes by a few % over
the workspace, and contacts stiffen the platform further)."""


@dataclasses.dataclass(frozen=True)
class DynamicsParams(Params):
    """Parameters of the physics.

    Attributes:
        dt: integration step [s]; it must be below 90 % of the stability
            limit of semi-implicit Euler for the platform and its dampers
            (≈ 4.3 ms for the main gauche with c = 100 N·s/m, see
            :meth:`PlatformDynamics.stability_limit`), checked when the
            physics is built and at every reset.
        damper_damping: viscous damping c of each elastic damper [N·s/m]
            (not given by the report; 100 N·s/m gives the vertical mode of the
            main gauche a damping ratio of about 0.25).
        masses: link masses and inertias (see :class:`MassProperties`).
        operator_refresh: Pinocchio's constrained dynamics and their
            derivative with respect to the forces (the reduced inverse mass
            matrix) are evaluated at least every this many steps (1: every
            step); in between, the platform acceleration is that affine map
            applied to the exact forces, the legs' through the inverse
            Jacobian at the current pose.
        refresh_distance: ... and as soon as a leg length has moved by more
            than this since the last evaluation [m]; 0 evaluates every step.
    """

    dt: float = param(1e-3, unit="s", gt=0.0)
    damper_damping: float = param(100.0, unit="N·s/m", ge=0.0)
    masses: MassProperties = dataclasses.field(default_factory=MassProperties)
    operator_refresh: int = param(20, ge=1)
    refresh_distance: float = param(1e-5, unit="m", ge=0.0)


class PlatformDynamics:
    """The platform, its legs and their dampers, integrated in time.

    State: the platform pose ``T`` and body twist ``nu`` (Pinocchio's LOCAL
    convention), the jack lengths ``j`` [m] and their rates ``u`` over the
    last step [m/s]. Use :meth:`reset` to place the platform at rest at a
    pose (the jacks are set so that the dampers hold the load in static
    equilibrium), then :meth:`step` with the jack speeds and the external
    wrench.

    After each step:

    * ``drive_speeds``: (6,) the speeds the jacks' servos drove [m/s], the
      commanded speeds less any stalled or stopped jack (≤ 2 cm/s);
    * ``u``: (6,) the jacks' real rates dj/dt [m/s]: ``drive_speeds`` plus
      any overload-clutch slip (see :meth:`_limits`);
    * ``stalled``: (6,) jacks stalled by their servo's current limit (at 97 %
      of the force limit, pushing further into the load);
    * ``force_limited``: (6,) jacks whose clutch slipped at the force limit;
    * ``stroke_limited``: (6,) jacks stopped at a stroke end.
    """

    def __init__(self, geometry: Geometry, params: DynamicsParams | None = None) -> None:
        self.geometry = geometry
        self.params = DynamicsParams() if params is None else params
        self.closed_loop: ClosedLoopModel = build_model(geometry, self.params.masses)
        cl = self.closed_loop
        # The URDF tree with the dynamic inertias (weightless legs): the
        # reference the reduced model is checked against, and the layout of
        # the full configurations returned by :attr:`q` and :attr:`v`.
        self.tree_model = pin.Model(cl.model)
        placements = [pin.SE3(cl.model.jointPlacements[u1]) for u1, _ in cl.universal_joints]
        self._leg_inertia, self._platform_inertia, self._tips = self._inertias()
        self._apply_tree_inertias()
        # The integrated model: the same tree with the jacks locked, since the
        # jacks are prescribed and their motion does not reach the platform.
        self.model = self._reduced_model(placements)
        # Gravity is applied as an exact wrench on the platform at every step
        # (the moving mass, leg tips included), not by the model.
        self.model.gravity = pin.Motion.Zero()
        self.data = self.model.createData()
        self._cms = pin.StdVec_RigidConstraintModel()
        self._cds = pin.StdVec_RigidConstraintData()
        platform = self.model.getJointId("platform")
        for i, b in enumerate(geometry.platform_points):
            cm = pin.RigidConstraintModel(
                pin.ContactType.CONTACT_3D, self.model, self.model.getJointId(f"leg{i + 1}_length"),
                pin.SE3.Identity(), platform, pin.SE3(np.eye(3), b.copy()),
                pin.ReferenceFrame.LOCAL)
            self._cms.append(cm)
            self._cds.append(cm.createData())
        pin.initConstraintDynamics(self.model, self.data, self._cms, self._cds)
        self._prox = pin.ProximalSettings(1e-12, 1e-12, 0.0, 1)
        self._A = np.array([M.translation for M in placements]).T.copy()  # (3, 6)
        self._Bh = geometry._Bh
        RLT = np.array([M.rotation.T for M in placements])  # world → leg frames
        # t_i[k] = Σ_mn RLT_i[k, m]·H[m, n]·bh_i[n] − (RLT_i·A_i)[k], rows k·6 + i.
        self._to_legs = np.einsum("ikm,ni->kimn", RLT, geometry._Bh).reshape(18, 12).copy()
        self._legs_offset = -np.einsum("ikm,mi->ki", RLT, self._A).ravel()
        self._k = geometry.damper_stiffness
        self._c = self.params.damper_damping
        self._fmax = geometry.legs.max_force  # the jacks' force limit (§2.3)
        self._fstop = geometry.legs.stall_fraction * self._fmax
        self._dt = self.params.dt
        # The jack's own range: the leg stroke less the damper travel at each
        # end (as in the URDF), so that ρ = jack + δ stays within the stroke.
        travel = geometry.max_damper_deflection
        self._jack_range = (geometry.stroke[0] + travel, geometry.stroke[1] - travel)
        nv = self.model.nv  # 24: the platform (6), then (u1, u2, length) per leg
        self._tau = np.zeros(nv)
        self._q = pin.neutral(self.model)
        self._v = np.zeros(nv)
        self._q_legs = self._q[7:].reshape(6, 3)
        self._v_legs = self._v[6:].reshape(6, 3)
        self._tau_legs = self._tau[6:].reshape(6, 3)[:, 2]
        self._since_refresh = 0
        self._assembled = False
        self._Kp = np.zeros((6, 6))
        self._bias = np.zeros(6)
        self._dt_Kp = np.zeros((6, 6))
        self._dt_bias = np.zeros(6)
        self._rho_ref = np.zeros(6)
        # J_bᵀ·f = Q·vec(e), e_i = Rᵀ·n_i·f_i the leg forces in platform axes:
        # rows 0-2 sum the e_i, rows 3-5 sum b_i × e_i (moments about C).
        eps = np.zeros((3, 3, 3))
        eps[0, 1, 2] = eps[1, 2, 0] = eps[2, 0, 1] = 1.0
        eps[0, 2, 1] = eps[2, 1, 0] = eps[1, 0, 2] = -1.0
        Q = np.zeros((6, 3, 6))
        for k in range(3):
            Q[k, k, :] = 1.0
        Q[3:] = np.einsum("kmn,im->kni", eps, geometry.platform_points)
        self._Q = Q.reshape(6, 18).copy()
        # The platform-axes velocities of the b_i, v + ω × b_i = L·ν, rows k·6 + i.
        L = np.zeros((3, 6, 6))
        for k in range(3):
            L[k, :, k] = 1.0
        L[:, :, 3:] = np.einsum("kmn,in->kim", eps, geometry.platform_points)
        self._Lv = L.reshape(18, 6).copy()
        self._Bt = geometry._Bt
        self._Ah = np.vstack([self._A, np.ones(6)])
        self._gravity_map = np.zeros((6, 3))
        # Unit generalised forces on the platform, in the KKT ordering
        # (18 loop rows, then the 24 velocities, the platform's first).
        self._kkt_rhs = np.zeros((18 + 24, 6))
        self._kkt_rhs[18:24] = np.eye(6)
        self._leg_wrench = np.zeros(6)
        self._j_prev = np.zeros(6)
        self._refresh_distance = self.params.refresh_distance
        self.payload_mass = 0.0
        self.payload_com = np.zeros(3)
        self._update_moving_mass()
        self.time = 0.0
        self.force_limited = np.zeros(6, dtype=bool)
        self.stroke_limited = np.zeros(6, dtype=bool)
        self.stalled = np.zeros(6, dtype=bool)
        self._stalled_any = False
        self._any_limited = False
        self.reset(geometry.nominal_pose)

    # -- model set-up -------------------------------------------------------

    def _inertias(self) -> tuple[pin.Inertia, pin.Inertia, pin.Inertia]:
        """(leg about A_i, platform plate, the six tips at b_i).

        The legs are weightless but keep the rotational inertia about A_i of
        the jack body and of the rod at its nominal length. The leg tips
        (damper and spherical joint, at B_i) move with the platform: their
        weight is carried by the dampers, exactly like platform mass at B_i.
        """
        m = self.params.masses
        nominal = float(self.geometry.nominal_leg_lengths.mean())
        ic = _cylinder(m.cylinder_mass, m.cylinder_radius, m.cylinder_length)
        ir = _cylinder(m.rod_mass, m.rod_radius, m.rod_length)
        d_rod = nominal + m.rod_com  # rod centre of mass from A at the nominal length
        perp = (ic[0] + m.cylinder_mass * m.cylinder_com ** 2 + ir[0] + m.rod_mass * d_rod ** 2)
        axial = ic[2] + ir[2]
        leg = pin.Inertia(0.0, np.zeros(3), np.diag([perp, perp, axial]))
        r, t = m.platform_radius, m.platform_thickness
        ixx = m.platform_mass * (3.0 * r * r + t * t) / 12.0
        plate = pin.Inertia(m.platform_mass, np.array(m.platform_com),
                            np.diag([ixx, ixx, 0.5 * m.platform_mass * r * r]))
        tips = pin.Inertia.Zero()
        for b in self.geometry.platform_points:
            tips += pin.Inertia(m.tip_mass, b.copy(), np.zeros((3, 3)))
        return leg, plate, tips

    def _apply_tree_inertias(self) -> None:
        cl, model = self.closed_loop, self.tree_model
        tip = pin.Inertia(self.params.masses.tip_mass, np.zeros(3), np.zeros((3, 3)))
        for (u1, u2), jack, damper in zip(cl.universal_joints, cl.jack_joints,
                                          cl.damper_joints, strict=True):
            model.inertias[u1] = pin.Inertia.Zero()
            model.inertias[u2] = self._leg_inertia
            model.inertias[jack] = pin.Inertia.Zero()
            model.inertias[damper] = tip
        model.armature[:] = 0.0
        model.armature[cl.jack_idx_v] = 1.0  # keeps M regular; never reaches the platform
        model.inertias[cl.platform_joint] = self._platform_inertia

    def _reduced_model(self, placements: list[pin.SE3]) -> pin.Model:
        """Free-flyer platform, then per leg RX, RY and the leg length (PZ)."""
        model = pin.Model()
        platform = model.addJoint(0, pin.JointModelFreeFlyer(), pin.SE3.Identity(), "platform")
        model.appendBodyToJoint(platform, self._platform_inertia, pin.SE3.Identity())
        tip = pin.Inertia(self.params.masses.tip_mass, np.zeros(3), np.zeros((3, 3)))
        for i, M in enumerate(placements):
            u1 = model.addJoint(0, pin.JointModelRX(), M, f"leg{i + 1}_u1")
            u2 = model.addJoint(u1, pin.JointModelRY(), pin.SE3.Identity(), f"leg{i + 1}_u2")
            model.appendBodyToJoint(u2, self._leg_inertia, pin.SE3.Identity())
            length = model.addJoint(u2, pin.JointModelPZ(), pin.SE3.Identity(),
                                    f"leg{i + 1}_length")
            model.appendBodyToJoint(length, tip, pin.SE3.Identity())
        return model

    @property
    def max_payload_mass(self) -> float:
        """Heaviest payload accepted [kg]: the six jacks' total force limit
        over g, 6·max_force/g (917 kg on the main gauche)."""
        return 6.0 * self._fmax / float(-GRAVITY[2])

    def set_payload(self, mass: float, com: Any, inertia: Any = None) -> None:
        """Add a payload on the platform (replaces the previous one).

        Args:
            mass: [kg], ≥ 0.
            com: (3,) its centre of mass in the platform frame [m].
            inertia: (3, 3) rotational inertia about its centre of mass
                [kg·m²]; default a point mass.

        The platform is *not* moved: call :meth:`reset` to re-establish the
        static equilibrium, or let the dynamics respond to the new load.
        """
        m = as_scalar(mass, "mass")
        heaviest = self.max_payload_mass
        if not 0.0 <= m <= heaviest:
            raise ConfigurationError(
                f"payload mass must be in [0, {heaviest:.4g}] kg (the six jacks' total force "
                f"6 × {self._fmax:g} N over g), got {m!r}", key="mass")
        c = as_array(com, "com", (3,)).copy()
        if float(np.linalg.norm(c)) > MAX_PAYLOAD_OFFSET:
            raise ConfigurationError(
                f"payload centre of mass must lie within {MAX_PAYLOAD_OFFSET:g} m of C, got "
                f"{c.tolist()!r} ({float(np.linalg.norm(c)):.4g} m)", key="com")
        inertia_c = np.zeros((3, 3)) if inertia is None else as_array(inertia, "inertia", (3, 3))
        total = self._platform_inertia + pin.Inertia(m, c, inertia_c)
        self.model.inertias[self.model.getJointId("platform")] = total
        self.tree_model.inertias[self.closed_loop.platform_joint] = total
        self.payload_mass = m
        self.payload_com = c
        self._update_moving_mass()
        self._since_refresh = 0  # the operator must see the new inertia

    def _update_moving_mass(self) -> None:
        total = self.model.inertias[1] + self._tips
        self._mass = float(total.mass)
        self._com = np.array(total.lever)
        # Weight in platform axes, m·g·Rᵀe_z = m·g·R[2], and its moment c × (m·g·R[2]).
        mg = self._mass * GRAVITY[2]
        cx, cy, cz = self._com.tolist()
        self._gravity_map = mg * np.array(((1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0),
                                           (0.0, -cz, cy), (cz, 0.0, -cx), (-cy, cx, 0.0)))

    @property
    def moving_mass(self) -> float:
        """Mass carried by the dampers: platform, leg tips and payload [kg]."""
        return self._mass

    @property
    def moving_com(self) -> np.ndarray:
        """Centre of mass of :attr:`moving_mass`, platform frame [m] (a copy)."""
        return self._com.copy()

    # -- state --------------------------------------------------------------

    def static_leg_forces(self, pose: pin.SE3) -> np.ndarray:
        """Leg forces [N] (tension positive) holding the moving mass at rest at ``pose``."""
        weight = self.moving_mass * GRAVITY
        W = np.concatenate([weight, np.cross(pose.rotation @ self.moving_com, weight)])
        return leg_forces_from_wrench(self.geometry, pose, W)

    def reset(self, pose: Any = None) -> None:
        """Place the platform at rest at ``pose`` (default nominal), in static
        equilibrium: the jacks are set so that each damper holds its share of
        the load, δ_i = f_i / k."""
        pose = self.geometry.nominal_pose if pose is None else pose
        p, R = split_pose(pose)
        T = pin.SE3(R.copy(), p.copy())
        rho = self.geometry.leg_lengths(T)
        delta = self.static_leg_forces(T) / self._k
        jack = rho - delta
        lo, hi = self._jack_range
        bad = np.flatnonzero((jack < lo) | (jack > hi))
        if len(bad):
            i = int(bad[0])
            raise StrokeLimitError(i + 1, float(jack[i]), self._jack_range)
        self.T = T
        self.nu = np.zeros(6)
        self.j = jack
        self._j_prev = jack
        self.u = np.zeros(6)
        self.drive_speeds = self.u
        self.time = 0.0
        self.force_limited = np.zeros(6, dtype=bool)
        self.stroke_limited = np.zeros(6, dtype=bool)
        self.stalled = np.zeros(6, dtype=bool)
        self._stalled_any = False
        self._any_limited = False
        self._since_refresh = 0
        self._legs()
        self._check_step_size()

    def stability_limit(self) -> tuple[float, float]:
        """(ω_max [rad/s], dt_max [s]) of semi-implicit Euler at the current pose.

        ω_max² is the largest eigenvalue of M⁻¹·K, with M the reduced mass
        matrix of the platform (payload, leg tips and swinging legs) and
        K = k·J_bᵀ·J_b the dampers' stiffness; the dampers' damping is
        proportional, (c/k)·K, so each mode is stable iff
        ω²·dt·(dt + 2c/k) < 4, i.e. dt < dt_max = −c/k + √((c/k)² + 4/ω²).
        """
        self._refresh(self._platform_wrench(None), -self._f, derivatives=True)
        self._since_refresh = 0  # the map now holds this state
        nb = (self._Bt - self.T.inverse().homogeneous[:3] @ self._Ah) / self.rho
        Jb = np.hstack([nb.T, np.cross(self.geometry.platform_points, nb.T)])  # ρ̇ = J_b·ν
        K = self._k * (Jb.T @ Jb)
        w2 = float(np.linalg.eigvals(self._Kp @ K).real.max())
        omega = math.sqrt(max(w2, 0.0))
        ck = self._c / self._k
        dt_max = -ck + math.sqrt(ck * ck + 4.0 / w2) if w2 > 0.0 else math.inf
        return omega, dt_max

    def _check_step_size(self) -> None:
        omega, dt_max = self.stability_limit()
        limit = STABILITY_MARGIN * dt_max
        if self._dt >= limit:
            raise ConfigurationError(
                f"the physics step {self._dt!r} s is beyond the stability limit of the "
                f"semi-implicit scheme at this pose: dt must be < {limit:.4g} s "
                f"({STABILITY_MARGIN:g} × {dt_max:.4g} s, the limit of "
                f"ω²·dt·(dt + 2c/k) < 4 for the stiffest mode ω = {omega:.4g} rad/s with "
                f"c = {self._c:g} N·s/m, k = {self._k:g} N/m); lower dt or the damping",
                key="dt")

    def _legs(self) -> None:
        """Leg lengths, rates, deflections and forces from (T, ν, j, u), and
        the leg forces' generalised force on the platform J_bᵀ·f: the few
        numpy calls every step needs, in platform axes (d_b = Rᵀ·(B_i − A_i)
        = b_i − Rᵀ·(A_i − p), and the points' velocities v + ω × b_i = L·ν)."""
        db = self._Bt - self.T.inverse().homogeneous[:3] @ self._Ah
        rho = np.sqrt(np.add.reduce(db * db))
        rho_dot = np.add.reduce(db * (self._Lv @ self.nu).reshape(3, 6)) / rho
        self.rho = rho
        self.rho_dot = rho_dot
        self.delta = delta = rho - self.j
        self.delta_dot = delta_dot = rho_dot - self.u
        self._f = f = self._k * delta + self._c * delta_dot
        self._leg_wrench = self._Q @ (db * (f / rho)).ravel()
        fl = f.tolist()
        self._f_peak = max(max(fl), -min(fl))
        self._assembled = False
        if not math.isfinite(math.fsum(fl)):
            raise SimulationDivergedError(
                self.time, "leg forces", fl,
                f"is the step dt = {self._dt!r} s within the stability limit "
                f"(PlatformDynamics.stability_limit), and are the contacts' stiffnesses "
                f"sound?")

    def _ensure_assembled(self) -> None:
        if not self._assembled:
            self._assemble()

    def _assemble(self) -> None:
        """Dependent coordinates from (T, ν, j, u): q, v, leg lengths and rates.

        The tip of leg i in its leg frame is t = Rx(α)·Ry(β)·(0, 0, ρ), so
        α = atan2(−t_y, t_z), β = atan2(t_x, √(t_y² + t_z²)); the rates follow
        from ṫ, whose three components along ∂t/∂α, ∂t/∂β and t are
        orthogonal. The platform points move with Ḃ = H·Ξ·b, Ξ the 4×4
        matrix of the body twist ν = (v, ω): Ξ = [[ω]×, v; 0, 0].
        """
        H = self.T.homogeneous
        # Leg-frame tips t_i = R_Lᵀ (H·b_i − A_i) and their rates, both linear
        # in the top 3×4 of H (resp. of H·Ξ): one precomputed (18, 12) map.
        t3 = (self._to_legs @ H[:3].ravel() + self._legs_offset).reshape(3, 6)
        vx, vy, vz, wx, wy, wz = self.nu.tolist()
        xi = np.array(((0.0, -wz, wy, vx), (wz, 0.0, -wx, vy), (-wy, wx, 0.0, vz)))
        d3 = (self._to_legs @ (H[:3, :3] @ xi).ravel()).reshape(3, 6)  # (H·Ξ)[:3] = R·Ξ[:3]
        tx, ty, tz = t3
        dx, dy, dz = d3
        sq = ty * ty + tz * tz
        rho = np.sqrt(sq + tx * tx)
        rho_dot = np.add.reduce(t3 * d3) / rho
        cb = np.sqrt(sq)
        delta = rho - self.j
        delta_dot = rho_dot - self.u
        qL, vL = self._q_legs, self._v_legs
        np.arctan2(-ty, tz, out=qL[:, 0])
        np.arctan2(tx, cb, out=qL[:, 1])
        qL[:, 2] = rho
        self._q[:7] = pin.SE3ToXYZQUAT(self.T)
        np.divide(ty * dz - tz * dy, sq, out=vL[:, 0])
        np.divide(dx * rho - tx * rho_dot, rho * cb, out=vL[:, 1])
        vL[:, 2] = rho_dot
        self._v[:6] = self.nu
        self.rho = rho
        self.rho_dot = rho_dot
        self.delta = delta
        self.delta_dot = delta_dot
        self._f = f = self._k * delta + self._c * delta_dot
        fl = f.tolist()
        self._f_peak = max(max(fl), -min(fl))
        self._assembled = True

    @property
    def q(self) -> np.ndarray:
        """Configuration (nq = 31) of the URDF tree (:attr:`closed_loop`),
        every loop closed: the jacks at their lengths, the dampers deflected."""
        self._ensure_assembled()
        cl = self.closed_loop
        q = np.empty(cl.model.nq)
        q[cl.platform_idx_q] = self._q[:7]
        qL = self._q_legs
        q[cl._iq([u1 for u1, _ in cl.universal_joints])] = qL[:, 0]
        q[cl._iq([u2 for _, u2 in cl.universal_joints])] = qL[:, 1]
        q[cl.jack_idx_q] = self.j
        q[cl.damper_idx_q] = self.delta
        return q

    @property
    def v(self) -> np.ndarray:
        """Velocity (nv = 30) of the URDF tree, consistent with the loops."""
        self._ensure_assembled()
        cl = self.closed_loop
        v = np.empty(cl.model.nv)
        v[cl.platform_idx_v] = self._v[:6]
        vL = self._v_legs
        v[cl._iv([u1 for u1, _ in cl.universal_joints])] = vL[:, 0]
        v[cl._iv([u2 for _, u2 in cl.universal_joints])] = vL[:, 1]
        v[cl.jack_idx_v] = self.u
        v[cl.damper_idx_v] = self.delta_dot
        return v

    @property
    def limited(self) -> bool:
        """Whether any jack stalled, slipped or stood at a stroke end over the
        last step (then see :attr:`stalled`, :attr:`force_limited` and
        :attr:`stroke_limited`)."""
        return self._stalled_any or self._any_limited

    @property
    def leg_forces(self) -> np.ndarray:
        """Axial force in each leg [N], tension positive: k·δ + c·δ̇ (a copy)."""
        return self._f.copy()

    @property
    def twist_world(self) -> np.ndarray:
        """(v_C, ω) of the platform in world axes [m/s, rad/s]."""
        return (self.nu.reshape(2, 3) @ self.T.rotation.T).ravel()

    def energy(self) -> dict[str, float]:
        """Kinetic, gravity and spring energies [J] (gravity relative to z = 0)."""
        self._ensure_assembled()
        M = pin.crba(self.model, self.data, self._q)
        M = np.triu(M) + np.triu(M, 1).T
        kinetic = 0.5 * float(self._v @ M @ self._v)
        com = self.T.act(self.moving_com)
        gravity = -self.moving_mass * float(GRAVITY @ com)
        spring = 0.5 * self._k * float(self.delta @ self.delta)
        return {"kinetic": kinetic, "gravity": gravity, "spring": spring,
                "total": kinetic + gravity + spring}

    # -- time stepping ------------------------------------------------------

    def step(self, jack_speeds: np.ndarray, wrench: np.ndarray | None = None) -> None:
        """Advance one step ``dt``.

        Args:
            jack_speeds: (6,) executed jack speeds over the step [m/s] (already
                saturated and delayed by the actuator model).
            wrench: (6,) external wrench on the platform, (F [N], M about C
                [N·m]) in world axes; default none.
        """
        tau_p = self._platform_wrench(wrench)
        moved = (self.rho - self._rho_ref).tolist()
        if self._since_refresh == 0 or max(max(moved), -min(moved)) > self._refresh_distance:
            a = self._refresh(tau_p, -self._f, derivatives=self.params.operator_refresh > 1)
            self._since_refresh = 0
            self.nu = self.nu + self._dt * a
        else:
            # The held inverse mass matrix, applied to the exact forces: the
            # legs' through J_b at the current pose (geometric stiffness);
            # ν += dt·(M⁻¹·τ + bias), with dt·M⁻¹ and dt·bias held.
            self.nu = self.nu + self._dt_Kp @ (tau_p - self._leg_wrench) + self._dt_bias
        self._since_refresh = (self._since_refresh + 1) % self.params.operator_refresh
        dt = self._dt
        self.T = self.T * pin.exp6(dt * self.nu)
        f = self._f
        if self._f_peak >= self._fstop:
            # The servo's current limit: a jack at the limit stalls rather
            # than push further (extending a jack compresses its leg).
            blocked = ((f <= -self._fstop) & (jack_speeds > 0.0)) | (
                (f >= self._fstop) & (jack_speeds < 0.0))
            self.stalled = blocked
            self._stalled_any = bool(blocked.any())
            jack_speeds = np.where(blocked, 0.0, jack_speeds)
        elif self._stalled_any:
            self.stalled = np.zeros(6, dtype=bool)
            self._stalled_any = False
        self.u = self.drive_speeds = jack_speeds
        self._j_prev = self.j
        self.j = self.j + dt * jack_speeds
        self.time += dt
        self._legs()  # exact lengths, rates and forces at the new state
        self._limits()

    def _platform_wrench(self, wrench: np.ndarray | None) -> np.ndarray:
        """Gravity on the moving mass plus ``wrench`` (world axes at C), as the
        free-flyer's generalised force: the wrench at C in platform axes."""
        R = self.T.rotation
        tau = self._gravity_map @ R[2]
        if wrench is None:
            return tau
        # Rows (Rᵀ F)ᵀ and (Rᵀ M)ᵀ (the method, not np.reshape: a µs a step).
        w = wrench if type(wrench) is np.ndarray else np.asarray(wrench, dtype=float)
        return tau + (w.reshape(2, 3) @ R).ravel()

    def _refresh(self, tau_p: np.ndarray, tau_l: np.ndarray, derivatives: bool) -> np.ndarray:
        """Pinocchio's constrained dynamics at the current state and, with
        ``derivatives``, the held map a = M⁻¹·(τ_p − J_bᵀ·f) + bias."""
        self._assemble()
        tau = self._tau
        tau[:6] = tau_p
        self._tau_legs[:] = tau_l
        a = pin.constraintDynamics(self.model, self.data, self._q, self._v, tau, self._cms,
                                   self._cds, self._prox)
        a = a[:6].copy()
        self._rho_ref = self.rho.copy()
        if derivatives:
            # ∂a/∂τ_platform, the reduced inverse mass matrix: the platform
            # block of the inverse of the KKT matrix constraintDynamics has
            # just factorised (equal to computeConstraintDynamicsDerivatives'
            # ddq_dtau block, at a tenth of the cost). The legs' forces act
            # through J_bᵀ: ∂a/∂τ_legs = M⁻¹·J_bᵀ, to round-off.
            self._Kp = self.data.constraint_chol.solve(self._kkt_rhs)[18:24]
            self._bias = a - self._Kp @ (tau_p - self._leg_wrench)
            self._dt_Kp = self._dt * self._Kp
            self._dt_bias = self._dt * self._bias
        return a

    def platform_acceleration(self, wrench: np.ndarray | None = None) -> np.ndarray:
        """Exact platform acceleration (body frame, Pinocchio's constrained
        dynamics) at the current state, without stepping [m/s², rad/s²]."""
        tau_p = self._platform_wrench(wrench)
        self._assemble()
        tau = self._tau
        tau[:6] = tau_p
        self._tau_legs[:] = -self._f
        a = pin.constraintDynamics(self.model, self.data, self._q, self._v, tau, self._cms,
                                   self._cds, self._prox)
        self._since_refresh = 0  # the data now hold this state, not the map's
        return a[:6].copy()

    def _limits(self) -> None:
        """Jack stroke ends and the last-resort force limit, after the step.

        At a stroke end the jack stops (its end stop then holds whatever load
        the environment applies). The servo's current limit has already
        stalled any jack at 97 % of the force limit (:meth:`step`); if the
        platform's own motion still carries a leg force beyond the limit,
        the jack's mechanical overload clutch slips: over the step the jack
        moves at the slip rate s that brings the leg force exactly to the
        limit, k·(δ − dt·s) + c·(δ̇ − s) = ±F_max, i.e.
        s = (f − f_clipped)/(k·dt + c). A slip is a limit the hardware
        enforces, not a driven motion: :attr:`drive_speeds` (the servo,
        ≤ 2 cm/s) exclude it, :attr:`u` (the jacks' real rates) include it.
        """
        lo, hi = self._jack_range
        jv = self.j.tolist()
        if self._f_peak <= self._fmax and min(jv) >= lo and max(jv) <= hi:
            if self._any_limited:
                self.force_limited = np.zeros(6, dtype=bool)
                self.stroke_limited = np.zeros(6, dtype=bool)
                self._any_limited = False
            return
        self._any_limited = True
        self._since_refresh = 0
        dt = self._dt
        stroke = (self.j < lo) | (self.j > hi)
        if stroke.any():
            self.j = np.clip(self.j, lo, hi)
            self.u = (self.j - self._j_prev) / dt
            self.drive_speeds = np.where(stroke, 0.0, self.drive_speeds)
            self._legs()
        f = self._f
        slips = (np.abs(f) > self._fmax) & ~stroke  # an end stop holds any load
        if slips.any():
            excess = f - np.clip(f, -self._fmax, self._fmax)
            rate = np.where(slips, excess / (self._k * dt + self._c), 0.0)
            j = self.j + dt * rate
            onto = (j < lo) | (j > hi)  # a clutch that slipped onto an end stop
            self.j = np.clip(j, lo, hi)
            self.u = (self.j - self._j_prev) / dt
            stroke = stroke | onto
            self._legs()
        self.stroke_limited = stroke
        self.force_limited = slips

def _cylinder(m: float, r: float, length: float) -> tuple[float, float, float]:
    """Principal inertias (I⊥, I⊥, I_axis) of a solid cylinder [kg·m²]."""
    ixx = m * (3.0 * r * r + length * length) / 12.0
    return ixx, ixx, 0.5 * m * r * r
