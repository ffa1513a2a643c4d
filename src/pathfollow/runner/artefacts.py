"""The figures, animation and ``report.html`` of a run (matplotlib and plotly imported
only when they are written)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from pathfollow.runner.assembly import Setup
from pathfollow.runner.execution import RunResult


def _html_report(result: RunResult, folder: Path, figures: bool) -> list[Path]:
    """``report.html`` (plotly, the ``[report]`` extra) beside the figures of a completed
    run: a view of the files ``summary.json`` lists, written after it."""
    if not (figures and result.completed):
        return []
    from pathfollow.viz.html_report import report_available, write_run_report

    if not report_available():
        return []
    setup = result.setup
    return [write_run_report(folder, scenario=setup.scenario, model=setup.controller.model)]


def _figure_context(result: RunResult) -> dict[str, Any]:
    """What the figure writers need besides the trajectory; ``model`` is the controller's
    (the plant may differ only in its parameters: same sizes, names and drawing)."""
    setup = result.setup
    a, b = setup.path.domain
    u = np.linspace(a, b, 2000)
    return {
        # A governed run crosses its knots later than planned: the summary has when.
        "knot_times": list(result.summary.get("knot_times", setup.knot_times.tolist())),
        "knot_params": setup.knot_params.tolist(),
        "approach_duration": setup.controller.reference.approach_time(),
        "scenario_name": setup.scenario.name,
        "frame": setup.scenario.path.frame,
        "path_xyz": setup.path.evaluate(u, embed=True),
        "path_u": u,
        "model": setup.controller.model,
        **_limit_context(setup),
    }


def _limit_context(setup: Setup) -> dict[str, Any]:
    """The actuator limits and the governor's settings, for the controls and speed figures."""
    limits = setup.plant.reduced.limits
    gov, ref = setup.controller.governor, setup.controller.reference
    return {
        "effort_limits": None if limits is None else np.asarray(limits).tolist(),
        "governor_margin": None if gov is None else float(gov.margin),
        # By speed udot is not constant: no nominal u(t) line.
        "nominal_rate": None if ref.udot_fn is not None or ref.by_speed else float(ref.udot_const),
        "ramp": float(ref.ramp),
    }


#: With a MuJoCo plant: the run against its reduced-model twin, in ``figures/``.
PLANT_COMPARISON_FIGURE = "mujoco-vs-model.png"


def _figures(result: RunResult, folder: Path) -> list[Path]:
    from pathfollow.viz.run_figures import write_run_figures

    ctx = _figure_context(result)
    written = list(write_run_figures(result.trajectory, folder, **ctx))
    if result.twin is not None:
        from pathfollow.viz.plant_comparison import plant_comparison_figure

        written.append(
            plant_comparison_figure(
                result.twin.trajectory,
                result.trajectory,
                result.setup.plant.records(),
                folder / PLANT_COMPARISON_FIGURE,
                model=ctx["model"],
                scenario_name=ctx["scenario_name"],
            )
        )
    return written


#: Said once per process when a MuJoCo run falls back to the matplotlib animation.
_GL_FALLBACK_SAID: list[bool] = []


def _animation(result: RunResult, target: Path) -> list[Path]:
    """``animation.gif``: the plant's own frames through MuJoCo's renderer, else (or when
    it cannot render here) matplotlib's drawing of the reduced model."""
    from pathfollow.viz.animation import write_animation

    ctx = _figure_context(result)
    plant = result.setup.plant
    frames = plant.frames()
    if frames is not None:
        from pathfollow.viz.mujoco_render import mujoco_gl_reason, render_mujoco_animation

        times, qpos = frames
        # 10 frames/s at 480x360: MuJoCo renders ~0.1 s a frame on a CPU (40 s of path).
        made = render_mujoco_animation(
            plant, times, qpos, target, fps=10, width=480, height=360,
            path_xyz=ctx["path_xyz"], title=ctx["scenario_name"],
        )  # fmt: skip
        if made is not None:
            return [made]
        if not _GL_FALLBACK_SAID:
            _GL_FALLBACK_SAID.append(True)
            import sys

            print(
                "note: MuJoCo cannot render here (" + mujoco_gl_reason() + "); the animation "
                "is matplotlib's drawing of the reduced model",
                file=sys.stderr,
            )
    write_animation(
        result.trajectory,
        target,
        model=ctx["model"],
        path_xyz=ctx["path_xyz"],
        scenario_name=ctx["scenario_name"],
        frame=result.setup.scenario.path.frame,
    )
    return [target]
