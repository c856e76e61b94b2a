"""Figures of runs and of the paper reproduction. Drawing only: every function takes arrays that
:mod:`mecanav.analysis` computed and returns a :class:`matplotlib.figure.Figure`.

Figures are built with the object API on the Agg canvas (no pyplot state, no display needed), so
they can be drawn in worker processes and in CI. :func:`save_png` writes one to an open binary
file, which lets the caller fsync and rename it (see :mod:`mecanav.outputs`).
"""

from __future__ import annotations

from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

WHEEL_LABELS = ("front-left", "front-right", "rear-left", "rear-right")


def _figure(w: float = 7.0, h: float = 5.0) -> Figure:
    fig = Figure(figsize=(w, h), dpi=100, layout="constrained")
    FigureCanvasAgg(fig)
    return fig


def _finish(ax, title: str) -> None:
    """Grid, legend and title: how every single-panel figure ends."""
    ax.grid(True, alpha=0.3)
    ax.legend(loc="best", fontsize="small")
    ax.set_title(title)


def _wheel_panels(draw, ylabel: str, title: str) -> Figure:
    """One panel per wheel (FL, FR, RL, RR) against time; ``draw(ax, k)`` draws wheel k."""
    fig = _figure(9.0, 6.0)
    axes = fig.subplots(2, 2, sharex=True, sharey=True)
    for k, ax in enumerate(axes.flat):
        draw(ax, k)
        ax.set_title(WHEEL_LABELS[k], fontsize="medium")
        ax.grid(True, alpha=0.3)
    for ax in axes[1]:
        ax.set_xlabel("t (s)")
    for ax in axes[:, 0]:
        ax.set_ylabel(ylabel)
    axes[0, 0].legend(loc="best", fontsize="small")
    fig.suptitle(title)
    return fig


def save_png(fig: Figure, fileobj) -> None:
    """Write ``fig`` as PNG to an open binary file."""
    fig.savefig(fileobj, format="png")


def route(x, y, x_est, y_est, x_ref, y_ref, title: str = "route") -> Figure:
    """True, estimated (odometry) and reference paths in the field frame, equal axis scales."""
    fig = _figure()
    ax = fig.add_subplot()
    ax.plot(x_ref, y_ref, "k--", lw=1.2, label="reference")
    ax.plot(x, y, "C0-", lw=1.6, label="true")
    ax.plot(x_est, y_est, "C1:", lw=1.6, label="estimated (odometry)")
    ax.plot([x[0]], [y[0]], "go", label="start")
    ax.plot([x[-1]], [y[-1]], "rx", label="end (true)")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_aspect("equal", adjustable="datalim")
    _finish(ax, title)
    return fig


def position_error(t, tracking_err_m, odometry_err_m, title: str = "position error") -> Figure:
    """Tracking error (true vs reference) and odometry error (true vs estimate) against time."""
    fig = _figure(7.0, 4.0)
    ax = fig.add_subplot()
    ax.plot(t, 1000.0 * tracking_err_m, "C0-", label="|true - reference|")
    ax.plot(t, 1000.0 * odometry_err_m, "C1-", label="|true - estimate| (odometry)")
    ax.set_xlabel("t (s)")
    ax.set_ylabel("error (mm)")
    _finish(ax, title)
    return fig


def wheel_speeds(t, rpm_set, rpm_meas, title: str = "wheel speed: setpoint vs measured") -> Figure:
    """One panel per wheel (FL, FR, RL, RR): RPM setpoint and measured RPM against time."""
    def draw(ax, k):
        ax.plot(t, rpm_set[k], "k--", lw=1.0, label="setpoint")
        ax.plot(t, rpm_meas[k], "C0-", lw=1.0, label="measured")

    return _wheel_panels(draw, "wheel rpm", title)


def slip(t, slip_true_mps, slip_flag, title: str = "contact slip per wheel") -> Figure:
    """One panel per wheel: the plant's contact slip speed and the estimator's slip flag."""
    def draw(ax, k):
        ax.plot(t, slip_true_mps[k], "C3-", lw=1.0, label="true slip speed (m/s)")
        flagged = slip_flag[k] != 0
        if flagged.any():
            ax.fill_between(t, 0, 1, where=flagged, transform=ax.get_xaxis_transform(),
                            color="C1", alpha=0.25, lw=0, label="flagged slipping")

    return _wheel_panels(draw, "slip speed (m/s)", title)


# --- the paper's figures ----------------------------------------------------------------------


def arms_paths(arms, reference=None, title: str = "", lateral_mm: bool = False) -> Figure:
    """Both arms' true paths on one plot, every seed a thin line (like the paper's Fig. 8-10).

    ``arms``: list of ``(label, [(x, y), ...])``; ``reference``: optional ``(x, y)`` of the route.
    ``lateral_mm``: draw y in millimetres with its own scale (straight runs, where the sideways
    deviation is what matters and would be invisible at equal scales).
    """
    fig = _figure(8.0, 4.5)
    ax = fig.add_subplot()
    k = 1000.0 if lateral_mm else 1.0
    if reference is not None:
        ax.plot(reference[0], k * reference[1], "k--", lw=1.0, label="reference route")
    for n, (label, paths) in enumerate(arms):
        for j, (x, y) in enumerate(paths):
            ax.plot(x, k * y, color=f"C{n}", lw=0.9, alpha=0.7, label=label if j == 0 else None)
            ax.plot([x[-1]], [k * y[-1]], "x", color=f"C{n}", ms=5)
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (mm)" if lateral_mm else "y (m)")
    if not lateral_mm:
        ax.set_aspect("equal", adjustable="datalim")
    _finish(ax, title)
    return fig


def error_vs_distance(arms, ylabel: str = "error (mm)", title: str = "") -> Figure:
    """Error against distance travelled for both arms, every seed a thin line.

    ``arms``: list of ``(label, [(distance_m, error_m), ...])``.
    """
    fig = _figure(8.0, 4.0)
    ax = fig.add_subplot()
    for n, (label, curves) in enumerate(arms):
        for j, (d, e) in enumerate(curves):
            ax.plot(d, 1000.0 * e, color=f"C{n}", lw=0.9, alpha=0.7, label=label if j == 0 else None)
    ax.set_xlabel("distance travelled (m)")
    ax.set_ylabel(ylabel)
    _finish(ax, title)
    return fig


def method_bars(labels, means_m, stds_m, title: str = "") -> Figure:
    """Bar chart of per-method mean error with a +-1 std whisker (mm)."""
    fig = _figure(7.0, 4.0)
    ax = fig.add_subplot()
    pos = range(len(labels))
    ax.bar(pos, [1000.0 * m for m in means_m], yerr=[1000.0 * s for s in stds_m], capsize=4,
           color=[f"C{n}" for n in pos])
    ax.set_xticks(list(pos), labels, rotation=15, ha="right")
    vals = [1000.0 * m for m in means_m]
    if vals and min(vals) > 0 and max(vals) / min(vals) > 20:
        ax.set_yscale("log")  # one method far off: keep the others readable
    for x, v in zip(pos, vals):
        ax.annotate(f"{v:.1f} mm", (x + 0.06, v), textcoords="offset points", xytext=(2, 3), ha="left",
                    fontsize="small")
    ax.set_ylabel("odometry error at the end (mm)")
    ax.grid(True, axis="y", alpha=0.3)
    ax.set_title(title)
    return fig


def oscillation(arms, title: str = "") -> Figure:
    """Lateral deviation, heading and the front-left wheel's measured (solid) and set (dashed)
    speed against time, one colour per arm. ``arms``: list of ``(label, {t, y, theta,
    rpm_meas_fl, rpm_set_fl})`` (full-rate arrays of one run)."""
    import numpy as np

    fig = _figure(9.0, 7.0)
    ax1, ax2, ax3 = fig.subplots(3, 1, sharex=True)
    for n, (label, o) in enumerate(arms):
        ax1.plot(o["t"], 1000.0 * o["y"], color=f"C{n}", lw=1.0, label=label)
        ax2.plot(o["t"], np.degrees(o["theta"]), color=f"C{n}", lw=1.0)
        ax3.plot(o["t"], o["rpm_meas_fl"], color=f"C{n}", lw=1.0)
        ax3.plot(o["t"], o["rpm_set_fl"], color=f"C{n}", lw=0.8, ls="--")
    ax1.set_ylabel("y (mm)")
    ax2.set_ylabel("heading (deg)")
    ax3.set_ylabel("FL wheel rpm\n(dashed: setpoint)")
    ax3.set_xlabel("t (s)")
    for ax in (ax1, ax2, ax3):
        ax.grid(True, alpha=0.3)
    ax1.legend(loc="best", fontsize="small")
    fig.suptitle(title)
    return fig
