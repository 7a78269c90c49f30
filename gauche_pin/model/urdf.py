"""URDF and loop-closure sidecar generator for a six-leg platform.

The URDF describes the *opened* tree (URDF cannot express closed chains):

* ``base`` -- the fixed base link (the URDF root);
* ``platform`` -- the moving platform on a ``floating`` joint named
  ``platform``, whose origin is the base frame, so the free-flyer
  configuration is directly the pose of the platform centre C;
* per leg i (1..6), from the base joint A_i:

  - ``leg{i}_u1`` (revolute about x) and ``leg{i}_u2`` (revolute about y):
    the universal joint at A_i, with a massless ``leg{i}_cardan`` link in
    between. The joint frame at A_i is rotated so that its z axis points
    along the leg at the nominal pose;
  - ``leg{i}_jack`` (prismatic along z): the actuated SKF jack; its
    configuration is the jack length [m], from A_i to the damper; its limits
    are the leg stroke less the damper travel at each end, so that the leg
    length ρ_i = jack_i + damper_i always stays within ``Geometry.stroke``;
  - ``leg{i}_damper`` (prismatic along z): the elastic damper in series,
    its configuration is the damper deflection [m], positive in extension;
  - ``leg{i}_tip``: the link at the end of the leg, whose frame is a
    closure frame (at B_i when the loop is closed);

* ``platform_B{i}`` -- a fixed frame on the platform at the joint centre B_i,
  the other closure frame.

The leg length is ρ_i = jack_i + damper_i. The six spherical joints at B_i
close the loops; they are listed in a sidecar TOML file (``*.loops.toml``),
one 3-D point loop per leg, together with the data URDF cannot hold (damper
stiffness, nominal pose, geometry family).

Masses are plausible values, documented in ``urdf/README.md``; the report
does not give them (§2.4.2 only estimates the moving mass in calibration).
"""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import numpy as np
import pinocchio as pin

from .._config import bounds_of
from .._outputs import output_file
from ..geometry import Geometry
from ..spec import LegSpec

__all__ = ["MassProperties", "leg_frame_rotations", "loops_text", "urdf_text", "write_model_files"]


@dataclasses.dataclass(frozen=True)
class MassProperties:
    """Masses [kg], centres of mass [m] and principal inertias [kg·m²].

    Each link's inertia is given by a solid shape of the stated size; the
    values are assumptions (see ``urdf/README.md``).

    Attributes:
        platform_mass: moving platform plate and its fittings.
        platform_com: centre of mass in the platform frame (x, y unknown in
            the report, §2.4.2; chosen slightly off-centre).
        platform_radius, platform_thickness: a disc.
        cylinder_mass: jack body (motor, gearbox, cylinder), attached after
            the universal joint at A_i.
        cylinder_com: distance of its centre of mass from A_i along the leg.
        cylinder_radius, cylinder_length: a solid cylinder.
        rod_mass: the jack's moving rod; its frame is at the rod end.
        rod_com: position of its centre of mass along the leg from the rod
            end (negative: back towards A_i).
        rod_radius, rod_length: a solid cylinder.
        tip_mass: damper and spherical joint at the leg tip.
    """

    platform_mass: float = 3.0
    platform_com: tuple[float, float, float] = (0.002, -0.0015, -0.015)
    platform_radius: float = 0.12
    platform_thickness: float = 0.02
    cylinder_mass: float = 1.2
    cylinder_com: float = 0.10
    cylinder_radius: float = 0.03
    cylinder_length: float = 0.25
    rod_mass: float = 0.35
    rod_com: float = -0.12
    rod_radius: float = 0.01
    rod_length: float = 0.25
    tip_mass: float = 0.08

    @classmethod
    def massless_legs(cls, platform_mass: float = 3.0) -> MassProperties:
        """Legs without mass (for statics checks); only the platform weighs."""
        return cls(platform_mass=platform_mass, cylinder_mass=0.0, rod_mass=0.0, tip_mass=0.0)


def _num(x: float) -> str:
    """Shortest text that reads back to exactly the same float."""
    v = float(x)
    if v == 0.0:
        return "0"
    return repr(v)


def _xml_comment(text: str) -> str:
    """Text safe inside an XML comment (no "--")."""
    return json.dumps(text).replace("--", "- -")


def _vec(v: np.ndarray | tuple[float, ...]) -> str:
    return " ".join(_num(x) for x in v)


def _cylinder_inertia(m: float, r: float, length: float) -> tuple[float, float, float]:
    ixx = m * (3.0 * r * r + length * length) / 12.0
    return ixx, ixx, 0.5 * m * r * r


def _inertial(mass: float, com: np.ndarray | tuple[float, ...],
              diag: tuple[float, float, float], indent: str) -> str:
    if mass <= 0.0:
        return ""
    return (
        f"{indent}<inertial>\n"
        f'{indent}  <origin xyz="{_vec(com)}" rpy="0 0 0"/>\n'
        f'{indent}  <mass value="{_num(mass)}"/>\n'
        f'{indent}  <inertia ixx="{_num(diag[0])}" ixy="0" ixz="0" iyy="{_num(diag[1])}" '
        f'iyz="0" izz="{_num(diag[2])}"/>\n'
        f"{indent}</inertial>\n"
    )


def leg_frame_rotations(geometry: Geometry) -> np.ndarray:
    """Rotations (6, 3, 3) of the leg frames at A_i: the smallest rotation
    taking z onto the leg direction at the nominal pose."""
    nominal = geometry.nominal_pose
    d = geometry.platform_points @ nominal.rotation.T + nominal.translation - geometry.base_points
    n = d / np.linalg.norm(d, axis=1, keepdims=True)
    z = np.array([0.0, 0.0, 1.0])
    out = np.empty((6, 3, 3))
    for i, ni in enumerate(n):
        axis = np.cross(z, ni)
        s = np.linalg.norm(axis)
        angle = np.arctan2(s, float(ni @ z))
        out[i] = pin.exp3(axis / s * angle) if s > 1e-15 else np.eye(3)
    return out


def urdf_text(geometry: Geometry, masses: MassProperties | None = None,
              robot_name: str = "main_gauche") -> str:
    """The URDF of ``geometry``'s opened tree (see the module docstring)."""
    m = MassProperties() if masses is None else masses
    lo, hi = geometry.stroke
    legs = geometry.legs
    dmax = geometry.max_damper_deflection
    rotations = leg_frame_rotations(geometry)
    out = [
        '<?xml version="1.0"?>',
        f"<!-- Generated by gauche_pin.model.urdf from the geometry "
        f"{_xml_comment(geometry.name)}.",
        "     Do not edit: run `python urdf/generate.py` instead.",
        "     Units: m, kg, kg m^2, rad. Loop closures: see the .loops.toml sidecar. -->",
        f'<robot name="{robot_name}">',
        '  <link name="base"/>',
        '  <link name="platform">',
    ]
    r, t = m.platform_radius, m.platform_thickness
    plat_diag = (
        m.platform_mass * (3.0 * r * r + t * t) / 12.0,
        m.platform_mass * (3.0 * r * r + t * t) / 12.0,
        0.5 * m.platform_mass * r * r,
    )
    out.append(_inertial(m.platform_mass, m.platform_com, plat_diag, "    ").rstrip("\n"))
    out += [
        "  </link>",
        '  <joint name="platform" type="floating">',
        '    <parent link="base"/>',
        '    <child link="platform"/>',
        '    <origin xyz="0 0 0" rpy="0 0 0"/>',
        "  </joint>",
    ]
    for i in range(6):
        k = i + 1
        rpy = pin.rpy.matrixToRpy(rotations[i])
        cyl = _cylinder_inertia(m.cylinder_mass, m.cylinder_radius, m.cylinder_length)
        rod = _cylinder_inertia(m.rod_mass, m.rod_radius, m.rod_length)
        tip = (1e-6 * m.tip_mass / 0.08,) * 3
        out += [
            f"  <!-- leg {k}: A{k} = ({_vec(geometry.base_points[i])}) m -->",
            f'  <link name="leg{k}_cardan"/>',
            f'  <joint name="leg{k}_u1" type="revolute">',
            '    <parent link="base"/>',
            f'    <child link="leg{k}_cardan"/>',
            f'    <origin xyz="{_vec(geometry.base_points[i])}" rpy="{_vec(rpy)}"/>',
            '    <axis xyz="1 0 0"/>',
            '    <limit lower="-1.5707963267948966" upper="1.5707963267948966" '
            'effort="0" velocity="10"/>',
            "  </joint>",
            f'  <link name="leg{k}_cylinder">',
            _inertial(m.cylinder_mass, (0.0, 0.0, m.cylinder_com), cyl, "    ").rstrip("\n"),
            "  </link>",
            f'  <joint name="leg{k}_u2" type="revolute">',
            f'    <parent link="leg{k}_cardan"/>',
            f'    <child link="leg{k}_cylinder"/>',
            '    <origin xyz="0 0 0" rpy="0 0 0"/>',
            '    <axis xyz="0 1 0"/>',
            '    <limit lower="-1.5707963267948966" upper="1.5707963267948966" '
            'effort="0" velocity="10"/>',
            "  </joint>",
            f'  <link name="leg{k}_rod">',
            _inertial(m.rod_mass, (0.0, 0.0, m.rod_com), rod, "    ").rstrip("\n"),
            "  </link>",
            f'  <joint name="leg{k}_jack" type="prismatic">',
            f'    <parent link="leg{k}_cylinder"/>',
            f'    <child link="leg{k}_rod"/>',
            '    <origin xyz="0 0 0" rpy="0 0 0"/>',
            '    <axis xyz="0 0 1"/>',
            f'    <limit lower="{_num(lo + dmax)}" upper="{_num(hi - dmax)}" '
            f'effort="{_num(legs.max_force)}" velocity="{_num(legs.max_speed)}"/>',
            "  </joint>",
            f'  <link name="leg{k}_tip">',
            _inertial(m.tip_mass, (0.0, 0.0, 0.0), tip, "    ").rstrip("\n"),
            "  </link>",
            f'  <joint name="leg{k}_damper" type="prismatic">',
            f'    <parent link="leg{k}_rod"/>',
            f'    <child link="leg{k}_tip"/>',
            '    <origin xyz="0 0 0" rpy="0 0 0"/>',
            '    <axis xyz="0 0 1"/>',
            f'    <limit lower="{_num(-dmax)}" upper="{_num(dmax)}" '
            f'effort="{_num(legs.max_force)}" velocity="1"/>',
            "  </joint>",
            f'  <link name="platform_B{k}"/>',
            f'  <joint name="platform_to_B{k}" type="fixed">',
            '    <parent link="platform"/>',
            f'    <child link="platform_B{k}"/>',
            f'    <origin xyz="{_vec(geometry.platform_points[i])}" rpy="0 0 0"/>',
            "  </joint>",
        ]
    out.append("</robot>")
    return "\n".join(line for line in out if line != "") + "\n"


def _legs_lines(legs: LegSpec) -> list[str]:
    """``key = value  # [unit]`` lines of every :class:`LegSpec` field."""
    out = []
    for f in dataclasses.fields(legs):
        value = getattr(legs, f.name)
        text = ("[" + ", ".join(_num(x) for x in value) + "]" if isinstance(value, tuple)
                else str(value) if isinstance(value, int) else _num(value))
        unit = bounds_of(LegSpec, f.name).unit
        out.append(f"{f.name} = {text}" + (f"  # [{unit}]" if unit else ""))
    return out


def loops_text(geometry: Geometry, urdf_name: str = "main_gauche.urdf") -> str:
    """The loop-closure sidecar (TOML) of :func:`urdf_text`."""
    p = geometry.nominal_pose
    lines = [
        "# Loop closures of the opened tree in " + urdf_name + ".",
        "# Generated by gauche_pin.model.urdf; do not edit: run `python urdf/generate.py`.",
        "# Each [[loop]] is a spherical joint: a 3-D point constraint holding the",
        "# origin of frame1 on the origin of frame2. Units: SI.",
        "",
        "[robot]",
        f'urdf = "{urdf_name}"',
        f"name = {json.dumps(geometry.name)}",
        f"family = {json.dumps(geometry.family)}",
        f"nominal_position = [{', '.join(_num(x) for x in p.translation)}]  # [m]",
        "nominal_rotation = [" + ", ".join(
            "[" + ", ".join(_num(x) for x in row) + "]" for row in p.rotation) + "]",
        "",
        "[legs]  # the legs' hardware: gauche_pin.spec.LegSpec",
        *_legs_lines(geometry.legs),
        "",
    ]
    for k in range(1, 7):
        lines += [
            "[[loop]]",
            f'name = "leg{k}_closure"',
            'type = "point"',
            f'frame1 = "leg{k}_tip"',
            f'frame2 = "platform_B{k}"',
            "",
        ]
    return "\n".join(lines)


def write_model_files(geometry: Geometry, directory: str | Path,
                      stem: str = "main_gauche", masses: MassProperties | None = None,
                      *, overwrite: bool = False) -> tuple[Path, Path]:
    """Write ``<stem>.urdf`` and ``<stem>.loops.toml`` into ``directory``
    (created if missing).

    Args:
        geometry: the platform.
        directory: the folder.
        stem: the files' name.
        masses: the bodies' masses and inertias (default :class:`MassProperties`).
        overwrite: replace files of that name already there (regenerating
            the committed ``urdf/``); without it they are refused before
            anything is written.

    Returns:
        The two paths written.

    Raises:
        OutputPathError: the folder cannot be written, or either file exists
            and ``overwrite`` is false.
    """
    d = Path(directory)
    urdf_path = output_file(d / f"{stem}.urdf", overwrite=overwrite, what="URDF file")
    loops_path = output_file(d / f"{stem}.loops.toml", overwrite=overwrite,
                             what="loop-closure file")
    urdf_path.write_text(urdf_text(geometry, masses, robot_name=stem), encoding="utf-8")
    loops_path.write_text(loops_text(geometry, urdf_path.name), encoding="utf-8")
    return urdf_path, loops_path
