"""Figures like the report's for contour and crank runs (RR-1003 Figs 2.16-2.35).

Each function draws one PNG into an output folder (created) and returns its
path. Matplotlib is imported inside the functions and used through its
object API (:class:`matplotlib.figure.Figure`, the Agg canvas), never
pyplot: no window, no global state, headless everywhere.

Axes are in millimetres, contours with an equal aspect. Force ticks and the
crank's forces show the force *on the robot* (the opposite of the log's
``fu, fv`` and ``fx, fy``, which the robot exerts on its environment), as
the report draws them (§2.8: "la force s'exerçant sur lui").
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from ..log import RunLog
from .circle import Circle
from .friction import EdgeFriction
from .polygon import Polygon
from .stats import (
    LENGTH_STEP,
    REPORT_BANDS,
    contact_mask,
    contour_stats,
    filtered_contour,
    robust_length_weights,
)

__all__ = [
    "plot_all_contour",
    "plot_contour_with_forces",
    "plot_crank",
    "plot_filtered_contour",
    "plot_force",
    "plot_force_band",
    "plot_friction",
    "plot_polygon",
]

MM = 1e3  # [mm/m]


def plot_contour_with_forces(log: RunLog, folder: str | Path, *, spacing: float = 1e-3,
                             scale: float | None = None, number: str | None = None,
                             name: str | None = None) -> Path:
    """The traced contour ``(u, v)`` with a tick along the force on the tool
    every ``spacing`` [m] of arc length, ``scale`` [m/N] long per newton
    (default: the set-point force draws 4 % of the contour's size): the
    report's Figs 2.16, 2.19, 2.23, 2.27, as ``number`` says (see
    :func:`plot_all_contour`)."""
    P = log.stack("u", "v")
    F = -log.stack("fu", "fv")
    idx = _regular(P, spacing)
    scale = _scale(P, log, scale)
    fig, (ax,) = _figure(1)
    ax.plot(*(P * MM).T, color="0.2", lw=0.8, label="traced contour")
    ax.add_collection(_ticks(P[idx], F[idx], scale, color="tab:red", lw=0.8))
    _contour_axes(ax, f"{_fig(number)}contour and force directions{_about(log)}")
    ax.legend(loc="best", fontsize=8)
    return _save(fig, folder, name or _name(number, "contour_forces"))


def plot_force(log: RunLog, folder: str | Path, *, band: tuple[float, float] = REPORT_BANDS[0],
               number: str | None = None, name: str | None = None) -> Path:
    """The force magnitude [N] against time [s], with the set-point and the
    band [N] shaded: the report's Figs 2.17, 2.20, 2.25, 2.28."""
    fig, (ax,) = _figure(1, size=(7.0, 3.5))
    ax.axhspan(*band, color="tab:green", alpha=0.15, label=f"{band[0]:g}-{band[1]:g} N")
    ax.plot(log["t"], log["force"], color="0.2", lw=0.7, label="|F|")
    if "force_setpoint" in log.metadata:
        ax.axhline(float(log.metadata["force_setpoint"]), color="tab:red", ls="--",
                   label="set-point")
    ax.set(xlabel="time [s]", ylabel="force [N]",
           title=f"{_fig(number)}resulting force{_about(log)}")
    ax.legend(loc="upper right", fontsize=8)
    return _save(fig, folder, name or _name(number, "force"))


def plot_filtered_contour(log: RunLog, folder: str | Path, *, window: float = 1e-3,
                          number: str | None = None, name: str | None = None) -> Path:
    """The contact points and the contour filtered over ``window`` [m] of
    arc length (:func:`~gauche_pin.tasks.post.stats.filtered_contour`): the
    report's Figs 2.18, 2.21, 2.24, 2.29."""
    raw = log.stack("u", "v")[contact_mask(log)]
    smooth = filtered_contour(log, window)
    fig, (ax,) = _figure(1)
    ax.plot(*(raw * MM).T, ".", color="0.7", ms=1.5, label="contact points")
    ax.plot(*(smooth * MM).T, color="tab:blue", lw=1.0,
            label=f"filtered over {window * MM:g} mm")
    _contour_axes(ax, f"{_fig(number)}filtered contour{_about(log)}")
    ax.legend(loc="best", fontsize=8)
    return _save(fig, folder, name or _name(number, "filtered_contour"))


def plot_force_band(log: RunLog, folder: str | Path, *,
                    band: tuple[float, float] = REPORT_BANDS[0], number: str | None = None,
                    name: str | None = None) -> Path:
    """The contour with the parts followed at a force within ``band`` [N]
    highlighted (the report's Figs 2.22, 2.26, 2.30) (each sample owns the half segments at its
    sides); the share in the title is :func:`~gauche_pin.tasks.post.stats.contour_stats`'s,
    measured through the trace's jitter."""
    P = log.stack("u", "v")
    force = log["force"]
    ok = (force >= band[0]) & (force <= band[1])
    w = robust_length_weights(P, LENGTH_STEP)
    share = 100.0 * float(w[ok].sum()) / max(float(w.sum()), 1e-300)
    # Midpoints and samples interleaved: half segments 2i and 2i+1 end at
    # sample i, so blanking the samples out of the band leaves exactly theirs.
    path = np.empty((2 * len(P) + 1, 2))
    path[0::2] = np.vstack((P[:1], 0.5 * (P[1:] + P[:-1]), P[-1:]))
    path[1::2] = np.where(ok[:, None], P, np.nan)
    fig, (ax,) = _figure(1)
    ax.plot(*(P * MM).T, color="0.75", lw=0.8, label="outside the band")
    ax.plot(*(path * MM).T, color="tab:green", lw=2.0,
            label=f"{band[0]:g} N ≤ |F| ≤ {band[1]:g} N")
    _contour_axes(ax, f"{_fig(number)}force within {band[0]:g}-{band[1]:g} N on "
                      f"{share:.1f} % of the length{_about(log)}")
    ax.legend(loc="best", fontsize=8)
    return _save(fig, folder, name or _name(number, "force_band"))


def plot_polygon(points: Any, polygon: Polygon, folder: str | Path, *,
                 name: str = "fig_2_31_polygon.png") -> Path:
    """Fig. 2.31: the contact points [m] and the fitted polygon."""
    P = np.asarray(points, dtype=float)
    fig, (ax,) = _figure(1)
    ax.plot(*(P * MM).T, ".", color="0.6", ms=1.5, label="contact points")
    ax.plot(*(_outline(polygon) * MM).T, "-o", color="tab:blue", lw=1.2, ms=3,
            label=f"polygon ({polygon.n_edges} edges)")
    _contour_axes(ax, "Fig. 2.31 — polygonal model from the trajectory")
    ax.legend(loc="best", fontsize=8)
    return _save(fig, folder, name)


def plot_friction(polygon: Polygon, friction: Sequence[EdgeFriction], folder: str | Path, *,
                  name: str = "fig_2_32_2_33_friction.png") -> Path:
    """Figs 2.32-2.33: μ per edge written on the polygon, with its point
    count in brackets (grey: too few points), and μ's min, mean and max per edge."""
    fig, (ax, bars) = _figure(2, size=(12.0, 5.0))
    ax.plot(*(_outline(polygon) * MM).T, "-", color="0.3", lw=1.0)
    ax.plot(*(polygon.vertices * MM).T, "o", color="k", ms=4)
    offset = 0.015 * float(np.ptp(polygon.vertices, axis=0).max())
    mids = 0.5 * (polygon.starts + polygon.ends) + offset * polygon.normals
    for e in friction:
        if e.n_points:  # the label on the outer side of its edge
            nx, ny = polygon.normals[e.edge]
            ax.text(*(mids[e.edge] * MM), f"{e.mu:.2f} ({e.n_points})", fontsize=7,
                    ha="left" if nx > 0.5 else "right" if nx < -0.5 else "center",
                    va="bottom" if ny > 0.5 else "top" if ny < -0.5 else "center",
                    rotation=90 if abs(nx) > 0.5 else 0, color="k" if e.enough else "0.6")
    ax.margins(0.12)
    _contour_axes(ax, "Fig. 2.32 — friction coefficient per edge (points)")
    used = [e for e in friction if e.n_points]
    k = np.array([e.edge for e in used])
    colors = ["tab:blue" if e.enough else "0.6" for e in used]
    bars.vlines(k, [e.mu_min for e in used], [e.mu_max for e in used], colors=colors, lw=5,
                label="min-max")
    bars.scatter(k, [e.mu for e in used], color="k", zorder=3, s=14, label="mean (eq. 2.1)")
    bars.set(xlabel="edge", ylabel="μ", title="Fig. 2.33 — error on the friction coefficient")
    bars.set_xticks(k)
    bars.legend(loc="best", fontsize=8)
    return _save(fig, folder, name)


def plot_crank(log: RunLog, folder: str | Path, circle: Circle | None = None, *,
               spacing: float = 2e-3, scale: float | None = None,
               name: str = "fig_2_34_2_35_crank.png") -> Path:
    """Figs 2.34-2.35: the platform's trajectory ``(x, y)`` with the force on
    it every ``spacing`` [m] (and the fitted circle), and F_x, F_y [N]
    on the platform against time [s]."""
    P = log.stack("x", "y")
    F = -log.stack("fx", "fy")
    idx = _regular(P, spacing)
    scale = _scale(P, log, scale)
    fig, (ax, forces) = _figure(2, size=(12.0, 5.0))
    ax.plot(*(P * MM).T, color="0.2", lw=0.8, label="trajectory of C")
    ax.add_collection(_ticks(P[idx], F[idx], scale, color="tab:red", lw=0.8))
    if circle is not None:
        a = np.linspace(0.0, 2.0 * np.pi, 361)
        ring = circle.center + circle.radius * np.column_stack((np.cos(a), np.sin(a)))
        ax.plot(*(ring * MM).T, ":", color="tab:blue",
                label=f"fit: r = {circle.radius * MM:.2f} mm")
        ax.plot(*(circle.center * MM), "+", color="tab:blue", ms=10)
    _contour_axes(ax, "Fig. 2.34 — trajectory and force on the platform")
    ax.set(xlabel="x [mm]", ylabel="y [mm]")
    ax.legend(loc="best", fontsize=8)
    forces.plot(log["t"], F[:, 0], label="F_x", lw=0.8)
    forces.plot(log["t"], F[:, 1], label="F_y", lw=0.8)
    forces.set(xlabel="time [s]", ylabel="force on the platform [N]",
               title="Fig. 2.35 — forces on the platform")
    forces.legend(loc="best", fontsize=8)
    return _save(fig, folder, name)


def plot_all_contour(log: RunLog, folder: str | Path, *, polygon: Polygon | None = None,
                     friction: Sequence[EdgeFriction] | None = None,
                     window: float = 1e-3, numbers: Mapping[str, str] | None = None
                     ) -> list[Path]:
    """The contour set: the contour with its force directions, the force,
    the filtered contour and the force band, then Fig. 2.31 when a polygon is
    given and 2.32-2.33 when its friction estimates are too.

    Args:
        numbers: the report's figure number of each (keys ``"contour"``,
            ``"force"``, ``"filtered"``, ``"band"``, e.g. the wood's 2.23,
            2.25, 2.24, 2.26), which name the files ``fig_2_23_...png``;
            without, the files are named by what they show.

    Returns:
        the written files, in that order.
    """
    contour_stats(log)  # validates the log (rows, columns, metadata) before drawing
    n = dict(numbers or {})
    out = [plot_contour_with_forces(log, folder, number=n.get("contour")),
           plot_force(log, folder, number=n.get("force")),
           plot_filtered_contour(log, folder, window=window, number=n.get("filtered")),
           plot_force_band(log, folder, number=n.get("band"))]
    if polygon is not None:
        out.append(plot_polygon(log.stack("u", "v")[contact_mask(log)], polygon, folder))
        if friction is not None:
            out.append(plot_friction(polygon, friction, folder))
    return out


# ------------------------------------------------------------------ helpers
def plot_sensor_errors(stats: Mapping[str, Any], path: str | Path) -> Path:
    """The sensor error test's errors per sensor (§2.4.1's table as bars):
    each of our tests at the lowest threshold beside the report's four.
    ``stats`` is a :class:`~gauche_pin.tasks.sensor_test.SensorTestTask`'s
    statistics; writes ``path`` and returns it."""
    fig, (ax,) = _figure(1, (7.0, 4.0))
    th = str(stats["thresholds"][0])
    groups = [(f"ours {row['test']} ({row['thresholds'][th]['error_percent']:.2f} %)",
               row["thresholds"][th]["errors_per_sensor"], row["readings"])
              for row in stats["tests"]]
    if th == "20":
        groups += [(f"report {k} ({r['error_percent']:g} %)", r["errors_per_sensor"],
                    r["readings"]) for k, r in enumerate(stats["report"], start=1)]
    width = 0.8 / len(groups)
    x = np.arange(1, 7)
    for j, (label, errors, n) in enumerate(groups):
        hatch = "//" if label.startswith("report") else None
        ax.bar(x - 0.4 + (j + 0.5) * width, 1000.0 * np.asarray(errors) / n, width,
               label=label, hatch=hatch)
    ax.set_ylim(0.0, 1.7 * max(1.0, *(1000.0 * max(e) / n for _, e, n in groups)))
    ax.set_xticks(x)
    ax.set_xlabel("sensor")
    ax.set_ylabel("errors per 1000 readings")
    ax.set_title(f"§2.4.1 — counts more than {th} off the reference")
    ax.legend(fontsize="small", ncols=2)
    return _save(fig, Path(path).parent, Path(path).name)


def plot_calibration(stats: Mapping[str, Any], folder: str | Path) -> list[Path]:
    """The calibration's figures (§2.4.2): ``calibration_residuals.png``,
    each equation's error per pose (F in N, M_C in N·m), and, when
    ``stats`` holds the robot's truth, ``calibration_estimates.png``: each
    gain's relative error and each offset's error in counts, with their
    standard errors. ``stats`` is a
    :class:`~gauche_pin.tasks.calibration.CalibrationTask`'s statistics."""
    e = stats["estimate"]
    r = np.asarray(e["residuals"])
    fig, axes = _figure(2, (9.0, 3.8))
    poses = np.arange(1, len(r) + 1)
    for ax, cols, unit, names in ((axes[0], slice(0, 3), "N", "F_x F_y F_z"),
                                  (axes[1], slice(3, 6), "N·m", "M_x M_y M_z")):
        for j, name in zip(range(cols.start, cols.stop), names.split(), strict=True):
            ax.plot(poses, r[:, j], "o-", label=f"${name}$")
        ax.axhline(0.0, color="0.6", lw=0.8)
        ax.set_xlabel("pose (record)")
        ax.set_ylabel(f"left − right side [{unit}]")
        ax.legend(fontsize="small")
    axes[0].set_title(f"§2.4.2 — residuals, Σ² {e['residual']:.3g} ({stats['procedure']}, "
                      f"rank {e['rank']} of {e['unknowns']})", fontsize="medium", loc="left")
    out = [_save(fig, folder, "calibration_residuals.png")]
    truth = stats.get("truth")
    if truth is not None:
        fig, axes = _figure(2, (9.0, 3.8))
        se = e["standard_errors"]
        legs = np.arange(1, 7)
        gains = np.asarray(truth["gains"])
        g_err = 100.0 * np.asarray(truth["gain_errors_relative"])
        g_se = [100.0 * (se.get(f"a{i}") or np.nan) / gains[i - 1] for i in legs]
        o_err = np.asarray(truth["offset_errors_counts"])
        o_se = [(se.get(f"b{i}") or np.nan) / gains[i - 1] for i in legs]
        for ax, err, bars, label in ((axes[0], g_err, g_se, "gain error [%]"),
                                     (axes[1], o_err, o_se, "offset error [counts]")):
            ax.errorbar(legs, err, yerr=np.nan_to_num(bars, nan=0.0), fmt="o", capsize=4)
            ax.axhline(0.0, color="0.6", lw=0.8)
            ax.set_xticks(legs)
            ax.set_xlabel("sensor")
            ax.set_ylabel(label)
        axes[0].set_title("estimated − true, ± one standard error", fontsize="medium",
                          loc="left")
        out.append(_save(fig, folder, "calibration_estimates.png"))
    return out


def _fig(number: str | None) -> str:
    """A title's prefix: ``"Fig. 2.23 — "``, or nothing."""
    return f"Fig. {number} — " if number else ""


def _name(number: str | None, what: str) -> str:
    """A figure's file name: ``fig_2_23_<what>.png``, or ``<what>.png``."""
    return f"fig_{number.replace('.', '_')}_{what}.png" if number else f"{what}.png"


def _figure(ncols: int, size: tuple[float, float] = (6.0, 5.5)) -> tuple[Any, Any]:
    from matplotlib.figure import Figure

    fig = Figure(figsize=size, layout="constrained")
    return fig, np.atleast_1d(fig.subplots(1, ncols))


def _save(fig: Any, folder: str | Path, name: str) -> Path:
    out = Path(folder)
    out.mkdir(parents=True, exist_ok=True)
    path = out / name
    fig.savefig(path, dpi=120)
    return path


def _contour_axes(ax: Any, title: str) -> None:
    ax.set_aspect("equal", adjustable="datalim")
    ax.set(xlabel="u [mm]", ylabel="v [mm]", title=title)
    ax.grid(True, lw=0.3, alpha=0.5)
    ax.title.set_fontsize(10)


def _about(log: RunLog) -> str:
    """The object and the robot's link preset (an emulator's) of a run."""
    robot = log.metadata.get("robot")
    robot = robot if isinstance(robot, dict) else {}
    server = robot.get("server")  # a remote robot's: what it serves
    preset = robot.get("preset") or (server.get("preset") if isinstance(server, dict) else None)
    what = [str(x) for x in (log.metadata.get("object"), preset) if x]
    return f"\n{', '.join(what)}" if what else ""


def _regular(P: np.ndarray, spacing: float) -> np.ndarray:
    """Indices of samples every ``spacing`` [m] of arc length."""
    s = np.concatenate(([0.0], np.cumsum(np.hypot(*np.diff(P, axis=0).T))))
    marks = np.arange(0.0, s[-1] + 1e-12, max(spacing, 1e-9))
    return np.unique(np.clip(np.searchsorted(s, marks), 0, len(P) - 1))


def _scale(P: np.ndarray, log: RunLog, scale: float | None) -> float:
    """[m/N]: the given one, or the set-point force (default 5 N) draws 4 %
    of the trace's bounding box diagonal."""
    if scale is not None:
        return scale
    size = float(np.hypot(*np.ptp(P, axis=0))) or 1e-2
    return 0.04 * size / float(log.metadata.get("force_setpoint", 5.0))


def _ticks(P: np.ndarray, F: np.ndarray, scale: float, **style: Any) -> Any:
    from matplotlib.collections import LineCollection

    seg = np.stack((P, P + scale * F), axis=1) * MM
    return LineCollection(list(seg), **style)


def _outline(polygon: Polygon) -> np.ndarray:
    V = polygon.vertices
    return np.vstack((V, V[:1])) if polygon.closed else V
