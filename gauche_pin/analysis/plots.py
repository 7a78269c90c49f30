"""Atlas figures like the report's (RR-1003 Figs 2.3-2.12, 4.1-4.7, 5.4-5.9).

The report draws its atlases as 3-D views of a surface over two pose
coordinates, and a few (Figs 2.3-2.5, 2.9-2.11) as maps of the x-y plane.
:func:`plot_atlas` draws either, in the report's units (cm, degrees, N/cm,
N·cm, ...), and marks the extrema; :data:`REPORT_FIGURES` lists the report's
atlas figures with their quantities, axes and ranges, and
:func:`report_figure` re-creates one.

Matplotlib is imported inside the functions and used through its object API
(:class:`matplotlib.figure.Figure`), never pyplot: headless everywhere.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np

from .._outputs import output_file
from ..errors import ConfigurationError
from ..geometry import Geometry
from .atlas import Atlas, atlas
from .quantities import REPORT_FORCE_COUNT

__all__ = ["REPORT_FIGURES", "ReportFigure", "plot_atlas", "report_figure"]

_LABEL = {"x": "x [cm]", "y": "y [cm]", "z": "z [cm]",
          "psi": "ψ [deg]", "theta": "θ [deg]", "phi": "φ [deg]"}
KINDS = ("surface", "heatmap")


@dataclasses.dataclass(frozen=True)
class ReportFigure:
    """One atlas figure of the report.

    Attributes:
        number: the figure number, e.g. ``"4.1"``.
        caption: the report's caption, in English.
        quantity: the :data:`~gauche_pin.analysis.atlas.QUANTITIES` key.
        axes: the two swept coordinates.
        ranges: ((start, stop), (start, stop)) [m or rad].
        n: points per axis.
        kind: ``"surface"`` (a 3-D view) or ``"heatmap"`` (a map).
    """

    number: str
    caption: str
    quantity: str
    axes: tuple[str, str]
    ranges: tuple[tuple[float, float], tuple[float, float]]
    n: int
    kind: str

    @property
    def filename(self) -> str:
        """``fig_4_1_K_xx.png`` and the like."""
        return f"fig_{self.number.replace('.', '_')}_{self.quantity}.png"

    def compute(self, geometry: Geometry) -> Atlas:
        """This figure's atlas about the geometry's nominal pose (force errors
        with the report's rounded 0.15 N count, as its figures)."""
        return atlas(geometry, self.quantity, self.axes, self.ranges, n=self.n,
                     count=REPORT_FORCE_COUNT)


_CM = 1e-2
_DEG = np.pi / 180.0
_XY8 = ((-8 * _CM, 8 * _CM), (-8 * _CM, 8 * _CM))
_XY10 = ((-10 * _CM, 10 * _CM), (-10 * _CM, 10 * _CM))

_ERRORS = tuple(
    ReportFigure(f"2.{3 + k + 3 * view}", f"Largest error of F_{a}"
                 + (" (motion in the x-y plane)" if view == 0 else ""), f"dF_{a}", ("x", "y"),
                 _XY8, 20, ("heatmap", "surface")[view])
    for view in (0, 1) for k, a in enumerate("xyz"))
_LOADS = tuple(ReportFigure(f"2.{9 + k}", f"Largest load: F_{a}", f"F_{a}", ("x", "y"), _XY8,
                            20, "heatmap") for k, a in enumerate("xyz"))

REPORT_FIGURES: tuple[ReportFigure, ...] = (
    *_ERRORS,
    *_LOADS,
    ReportFigure("2.12", "3-D view of the largest load F_z", "F_z", ("x", "y"), _XY8, 20,
                 "surface"),
    ReportFigure("4.1", "Stiffness term k_xx for x, y = ±10 cm", "K_xx", ("x", "y"), _XY10,
                 21, "surface"),
    ReportFigure("4.2", "Stiffness term k_zz for x, y = ±10 cm", "K_zz", ("x", "y"), _XY10,
                 21, "surface"),
    ReportFigure("4.3", "Stiffness term k_rx for x, y = ±10 cm, N·cm", "K_rx", ("x", "y"),
                 _XY10, 21, "surface"),
    ReportFigure("4.4", "Stiffness term k_rz for x, y = ±10 cm, N·cm", "K_rz", ("x", "y"),
                 _XY10, 21, "surface"),
    ReportFigure("4.5", "Largest Cartesian velocity V_x (x, y = ±8 cm)", "v_x", ("x", "y"),
                 _XY8, 20, "surface"),
    ReportFigure("4.6", "Largest Cartesian velocity V_y (x, y = ±8 cm)", "v_y", ("x", "y"),
                 _XY8, 20, "surface"),
    ReportFigure("4.7", "Largest angular velocity ω_x (x, y = ±8 cm)", "omega_x", ("x", "y"),
                 _XY8, 20, "surface"),
    ReportFigure("5.4", "Manipulability for x, y = ±30 cm", "manipulability", ("x", "y"),
                 ((-30 * _CM, 30 * _CM), (-30 * _CM, 30 * _CM)), 41, "surface"),
    ReportFigure("5.5", "Manipulability for x = ±8 cm, ψ = ±90°", "manipulability",
                 ("x", "psi"), ((-8 * _CM, 8 * _CM), (-90 * _DEG, 90 * _DEG)), 41, "surface"),
    ReportFigure("5.6", "Manipulability for x = ±10 cm, θ = ±45°", "manipulability",
                 ("x", "theta"), ((-10 * _CM, 10 * _CM), (-45 * _DEG, 45 * _DEG)), 41,
                 "surface"),
    ReportFigure("5.7", "Manipulability for y = ±10 cm, θ = ±45°", "manipulability",
                 ("y", "theta"), ((-10 * _CM, 10 * _CM), (-45 * _DEG, 45 * _DEG)), 41,
                 "surface"),
    ReportFigure("5.8", "Manipulability for ψ = ±90°, θ = ±30°", "manipulability",
                 ("psi", "theta"), ((-90 * _DEG, 90 * _DEG), (-30 * _DEG, 30 * _DEG)), 41,
                 "surface"),
    ReportFigure("5.9", "Manipulability for z = 0-53 cm, x = ±10 cm", "manipulability",
                 ("x", "z"), ((-10 * _CM, 10 * _CM), (0.0, 53 * _CM)), 41, "surface"),
)
"""The report's atlas figures (about the nominal pose of the reconciled
geometry). The ±8 cm grids are the report's ``linspace(-8, 8, 20)``
(docs/conventions.md); the others' resolutions are not stated and are ours."""


def report_figure(number: str) -> ReportFigure:
    """The :class:`ReportFigure` numbered ``number`` (``"4.1"``)."""
    for f in REPORT_FIGURES:
        if f.number == number:
            return f
    known = ", ".join(f.number for f in REPORT_FIGURES)
    raise ConfigurationError(f"no atlas figure {number!r}; known: {known}", key="figure")


def plot_atlas(a: Atlas, path: str | Path, *, kind: str = "surface",
               title: str | None = None, dpi: int = 110, overwrite: bool = False) -> Path:
    """Draw an atlas into a PNG at ``path`` (folders created) and return it.

    Args:
        a: the atlas.
        path: the PNG file.
        kind: ``"surface"``, a 3-D view like most of the report's figures, or
            ``"heatmap"``, a map with contour lines.
        title: the title (default: the quantity's description).
        dpi: resolution.
        overwrite: replace a file already at ``path`` (an earlier figure);
            without it such a path is refused before anything is drawn.

    Both draw in the report's units, mark the minimum (▼) and maximum (▲),
    and grey out the poses beyond the leg strokes (:attr:`Atlas.reachable`).

    The PNG is the same on every machine for the same matplotlib: the values
    drawn, the extrema and the title are those of :meth:`Atlas.rounded` (8
    significant digits, noise about zero drawn as 0), not the last bits of
    the computation, and the file has no metadata (no software version).

    Raises:
        ConfigurationError: an unknown ``kind``.
        OutputPathError: ``path`` cannot be written, or exists and
            ``overwrite`` is false.
    """
    if kind not in KINDS:
        raise ConfigurationError(f"unknown plot kind {kind!r}; known: {', '.join(KINDS)}",
                                 key="kind")
    out = output_file(path, overwrite=overwrite, what="figure")
    from matplotlib.figure import Figure

    a = a.rounded()
    g0, g1 = a.report_grid()
    V = a.report_values
    G0, G1 = np.meshgrid(g0, g1, indexing="ij")
    q = a.quantity
    zlabel = f"{q.name} [{q.report_unit}]"
    fig = Figure(figsize=(6.4, 5.2), layout="constrained")
    mn, mx = a.minimum(), a.maximum()
    marks = ((mn, "v", "tab:blue"), (mx, "^", "tab:red"))
    if kind == "surface":
        ax = fig.add_subplot(projection="3d")
        masked = np.where(a.reachable, V, np.nan)
        ax.plot_wireframe(G0, G1, V, color="0.75", lw=0.4, rstride=1, cstride=1)
        ax.plot_surface(G0, G1, masked, cmap="viridis", linewidth=0, antialiased=True,
                        alpha=0.85)
        for e, m, c in marks:
            i, j = e.index
            ax.scatter([g0[i]], [g1[j]], [V[i, j]], marker=m, color=c, s=40, depthshade=False)
        ax.set_zlabel(zlabel)
        ax.view_init(elev=28, azim=-58)
    else:
        ax = fig.add_subplot()
        im = ax.pcolormesh(G0, G1, V, cmap="viridis", shading="nearest")
        fig.colorbar(im, ax=ax, label=zlabel)
        if np.isfinite(V).sum() > 3 and np.nanmax(V) > np.nanmin(V):
            cs = ax.contour(G0, G1, V, levels=8, colors="white", linewidths=0.5)
            ax.clabel(cs, fontsize=6, fmt="%.4g")
        if not a.reachable.all():
            ax.contourf(G0, G1, (~a.reachable).astype(float), levels=[0.5, 1.5],
                        colors="none", hatches=["//"])
        for e, m, c in marks:
            i, j = e.index
            ax.plot([g0[i]], [g1[j]], marker=m, color=c, ms=8, mec="white", ls="none")
        ax.set_aspect("auto")
    ax.set_xlabel(_LABEL[a.axes[0]])
    ax.set_ylabel(_LABEL[a.axes[1]])
    s = q.report_scale
    head = title if title is not None else q.description
    ax.set_title(f"{head}\nmin {mn.value * s:.5g} ▼, max {mx.value * s:.5g} ▲ {q.report_unit}",
                 fontsize=9)
    fig.savefig(out, dpi=dpi, metadata={"Software": None})
    return out
