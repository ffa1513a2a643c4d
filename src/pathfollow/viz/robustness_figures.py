"""The robustness study's figure: path error after the approach against each perturbation."""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import numpy as np

from pathfollow.viz.style import new_figure, save_figure

MAX_STYLE: dict[str, Any] = {"color": "tab:blue", "marker": "o", "lw": 1.6, "ms": 6}
FINAL_STYLE: dict[str, Any] = {
    "color": "tab:orange",
    "marker": "s",
    "lw": 1.2,
    "ms": 5,
    "ls": "--",
    "mfc": "none",
}
#: Below this, an error is drawn at the floor (log axes cannot show 0).
FLOOR = 1e-12


def _y(rows: list[dict], key: str) -> np.ndarray:
    return np.array(
        [max(r[key], FLOOR) if r["completed"] and r.get(key) is not None else np.nan for r in rows]
    )


def _group(rows: list[dict], group: str) -> list[dict]:
    return sorted((r for r in rows if r["group"] == group), key=lambda r: r["value"])


def _two_lines(ax, x: np.ndarray, rows: list[dict]) -> None:
    ax.plot(
        x, _y(rows, "max_path_error_after_approach"), label="max after the approach", **MAX_STYLE
    )
    ax.plot(x, _y(rows, "final_path_error"), label="final", **FINAL_STYLE)
    for xi, r in zip(x, rows, strict=True):
        if not r["completed"]:
            ax.annotate("diverged", (xi, 1.0), xycoords=("data", "axes fraction"),
                        xytext=(0, -14), textcoords="offset points", ha="center",
                        color="tab:red", fontsize=9)  # fmt: skip


def _baseline(ax, rows: list[dict], label: str) -> None:
    base = [r for r in rows if r["group"] == "digital" and r["completed"]]
    if base and base[0]["max_path_error_after_approach"] is not None:
        y = max(base[0]["max_path_error_after_approach"], FLOOR)
        ax.axhline(y, color="0.4", ls=":", lw=1.2, label=label)


def _finish(ax, xlabel: str, title: str) -> None:
    ax.set_yscale("log")
    ax.set_xlabel(xlabel)
    ax.set_ylabel("path error ‖d − d_d‖ [m]")
    ax.set_title(title, fontsize=11)
    ax.grid(True, which="both", alpha=0.3)
    if ax.get_legend_handles_labels()[0]:
        ax.legend(fontsize=8.5, loc="best")


def robustness_figure(
    rows: list[dict], out: str | os.PathLike[str], t_end: float | None = None
) -> Path:
    """(a) error vs payload (+ the gain variants), (b) vs mass error, (c) vs noise, (d) delay.

    Parameters
    ----------
    rows
        The study's rows (``group``, ``value``, ``completed``,
        ``max_path_error_after_approach``, ``final_path_error``, ``case``).
    out
        PNG path.
    t_end
        The runs' horizon (s), shown in the title.
    """
    fig = new_figure(11.5, 8.4)
    (ax_a, ax_b), (ax_c, ax_d) = fig.subplots(2, 2)

    pay = _group(rows, "payload")
    if pay:
        _two_lines(ax_a, np.array([r["value"] for r in pay]), pay)
    # Side by side at their payload (they may coincide).
    markers = {"K_k": ("^", "tab:green", -0.06), "K_d": ("v", "tab:purple", 0.06)}
    for r in _group(rows, "gain"):
        name = "K_k" if "K_k" in r["case"] else "K_d"
        marker, color, dx = markers[name]
        y = _y([r], "max_path_error_after_approach")
        x = [float(r["plant"].get("payload_kg", 1.0)) + dx]
        ax_a.plot(x, y, ls="none", marker=marker, ms=9, color=color,
                  label=f"max, {name} ×{r['value']:g}")  # fmt: skip
    _finish(ax_a, "payload at the end effector [kg]", "(a) unmodelled payload (continuous)")

    mass = _group(rows, "mass")
    zero = [r for r in pay if r["value"] == 0.0]
    mass_pts = sorted(mass + zero, key=lambda r: r["value"] if r["group"] == "mass" else 0.0)
    if mass:
        x = np.array([100 * r["value"] if r["group"] == "mass" else 0.0 for r in mass_pts])
        _two_lines(ax_b, x, mass_pts)
        ax_b.set_xticks(x)
    _finish(
        ax_b,
        "plant mass error, link 3 and platform [%] (0: the 0 kg payload run)",
        "(b) mass errors of the model (continuous)",
    )

    noise = _group(rows, "noise")
    if noise:
        _two_lines(ax_c, np.array([r["value"] for r in noise]), noise)
        ax_c.set_xscale("log")
    _baseline(ax_c, rows, "digital, no noise")
    _finish(ax_c, "noise σ_q [m or rad] (σ_z = 10 σ_q)", "(c) measurement noise (digital)")

    bars = [r for r in rows if r["group"] == "digital"] + _group(rows, "delay")
    if bars:
        labels = ["none" if r["group"] == "digital" else f"{r['value']:g}" for r in bars]
        x = np.arange(len(bars))
        for key, dx, color, name in (
            ("max_path_error_after_approach", -0.27, MAX_STYLE["color"], "max after the approach"),
            ("final_path_error", 0.0, FINAL_STYLE["color"], "final"),
            ("max_path_error", 0.27, "tab:red", "max over the run (with the approach)"),
        ):
            y = _y(bars, key)
            ax_d.bar(x + dx, np.nan_to_num(y, nan=0.0), width=0.26, color=color, alpha=0.8,
                     label=name)  # fmt: skip
        for xi, r in zip(x, bars, strict=True):
            if not r["completed"]:
                ax_d.annotate("diverged", (xi, 0.5), xycoords=("data", "axes fraction"),
                              ha="center", color="tab:red", rotation=90)  # fmt: skip
            wheels = r["max_abs_control"][:2]
            if all(v is not None for v in wheels):
                labels[int(xi)] += "\npeak |τ_R|, |τ_L| [N·m]\n" + ", ".join(
                    f"{v:.3g}" for v in wheels
                )
        ax_d.set_xticks(x, labels, fontsize=9)
    _finish(ax_d, "computation delay [controller samples]", "(d) computation delay (digital)")
    if bars:
        # Bars start near the smallest value; room above the tallest for the legend.
        keys = ("final_path_error", "max_path_error_after_approach", "max_path_error")
        ys = np.concatenate([_y(bars, k) for k in keys])
        if np.isfinite(ys).any():
            ax_d.set_ylim(np.nanmin(ys) / 10, np.nanmax(ys) * 1e3)
        ax_d.legend(fontsize=8.5, loc="upper left", ncols=2)

    horizon = f"t ∈ [0, {t_end:g}] s; " if t_end is not None else ""
    fig.suptitle(
        "paper-k4 under model errors, measurement noise and delay: path error "
        f"({horizon}after the approach: t ≥ 6 s)"
    )
    return save_figure(fig, out)
