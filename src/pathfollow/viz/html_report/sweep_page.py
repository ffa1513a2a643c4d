"""A sweep folder's ``report.html`` (:func:`write_sweep_report`): the sweep's figures,
the table of its variants, and the script (``assets/sweep.js``) that shows a clicked
variant's numbers and trajectory."""

from __future__ import annotations

import html
import math
import os
from pathlib import Path
from typing import Any

import numpy as np

from pathfollow.errors import InputError
from pathfollow.sim.io import write_text_atomic
from pathfollow.viz.html_report.common import (
    REPORT_NAME,
    _bundle_script,
    _fmt,
    _plotly,
    _read_json,
    _script_json,
    asset_text,
    folder_kind,
    page_html,
)
from pathfollow.viz.html_report.sweep_figures import (
    STATUS_COLORS,
    SWEEP_METRICS,
    _load_variant_trajectory,
    _numeric_axes,
    _sweep_figures,
    _sweep_units,
)

#: Samples of each variant's trajectory in a sweep report (at most).
SWEEP_SAMPLES = 500
#: Numbers of all the embedded trajectories of a sweep together (at most): with hundreds
#: of variants each gets fewer samples, so the page stays a few MB.
SWEEP_NUMBER_BUDGET = 1_500_000


def write_sweep_report(folder: str | os.PathLike[str]) -> Path:
    """Write ``folder/report.html``: a sweep's variants, their metrics and trajectories.

    Parallel coordinates of the swept keys and the main metrics
    (:data:`~pathfollow.viz.html_report.sweep_figures.SWEEP_METRICS`; errors as log10, a
    failed variant's missing metric on an "n/a" tick), coloured by status; a scatter of
    any swept key against any metric (menus choose them); a table of every variant. A
    click on a point or a table row shows the variant's numbers and, when
    ``trajectories/<variant>.npz`` exists, its path error and inputs (at most
    :data:`SWEEP_SAMPLES` evenly spaced samples each, fewer when many variants share
    :data:`SWEEP_NUMBER_BUDGET`).

    Parameters
    ----------
    folder
        A sweep folder (docs/sweeps.md): ``rows/part-*.parquet`` and ``sweep.json``.

    Returns
    -------
    pathlib.Path
        ``folder/report.html``, written atomically.

    Raises
    ------
    InputError
        ``folder`` is not a sweep folder, or it has no rows yet.
    PathfollowError
        plotly or pyarrow is not installed.
    """
    _plotly()
    from pathfollow.sweep.results import TRAJECTORIES_DIR, read_rows

    f = Path(folder)
    if folder_kind(f) != "sweep":
        raise InputError("DIR", f"'{f}' is not a sweep folder (sweep.json and rows/*.parquet)")
    record = _read_json(f / "sweep.json") if (f / "sweep.json").is_file() else {}
    try:
        table = read_rows(f)
    except (OSError, ValueError) as exc:
        raise InputError("DIR", f"cannot read the rows of '{f}': {exc}") from None
    if table.num_rows == 0:
        raise InputError("DIR", f"'{f}' has no rows yet (rows/part-*.parquet)")
    if "index" in table.column_names:
        table = table.sort_by("index")
    cols = table.column_names
    axes = [a for a in record.get("axes") or [] if a in cols]
    if not axes:
        # Without sweep.json the swept keys are the dotted columns before "variant".
        stop = cols.index("variant") if "variant" in cols else 0
        axes = cols[:stop]
    inputs = [c.split(".", 1)[1] for c in cols if c.startswith("max_abs_control_after_1s.")]
    units = _sweep_units(record, inputs)
    status = [str(s) for s in table.column("status").to_pylist()] if "status" in cols else []
    n = table.num_rows
    status = status or ["completed"] * n
    variants = (
        [str(v) for v in table.column("variant").to_pylist()]
        if "variant" in cols
        else [str(i) for i in range(n)]
    )
    metrics = {
        k: np.array([np.nan if v is None else float(v) for v in table.column(k).to_pylist()])
        for k in SWEEP_METRICS
        if k in cols
    }
    numeric = _numeric_axes(table, axes)
    parcoords, scatter = _sweep_figures(numeric, metrics, status)

    # The rows as JSON for the click handler: every column but the bulky solver record.
    detail_columns = [c for c in cols if c not in ("solver_stats",)]
    rows = []
    py = {c: table.column(c).to_pylist() for c in detail_columns}
    for i in range(n):
        row: dict[str, Any] = {}
        for c in detail_columns:
            v = py[c][i]
            if isinstance(v, float):
                v = v if math.isfinite(v) else None
            elif isinstance(v, list):
                v = [x if not isinstance(x, float) or math.isfinite(x) else None for x in v]
            row[c] = v
        row.setdefault("variant", variants[i])
        row.setdefault("status", status[i])
        rows.append(row)
    traj_dir = f / TRAJECTORIES_DIR
    saved = [v for v in variants if (traj_dir / f"{v}.npz").is_file()]
    per = SWEEP_NUMBER_BUDGET // max(1, len(saved) * (2 + len(inputs)))
    samples = int(min(SWEEP_SAMPLES, max(50, per)))
    trajectories = {}
    for v in saved:
        tr = _load_variant_trajectory(traj_dir / f"{v}.npz", samples)
        if tr is not None:
            trajectories[v] = tr
    if not inputs:
        # No peak-control columns: number the inputs of the saved trajectories.
        width = max((len(tr["u"]) for tr in trajectories.values()), default=0)
        inputs, units = [f"u{j + 1}" for j in range(width)], [""] * width
    payload = {
        "rows": rows,
        "detail_columns": detail_columns,
        "trajectories": trajectories,
        "inputs": inputs,
        "units": units,
        "colors": STATUS_COLORS,
    }

    # The table: swept keys, status and the main metrics; a row click shows the rest.
    shown_cols = [*axes, "status", *metrics]
    head = "".join(f"<th>{html.escape(c)}</th>" for c in ["#", *shown_cols])
    body_rows = []
    for i, row in enumerate(rows):
        cells = [f"<td>{i}</td>"]
        for c in shown_cols:
            v = row.get(c)
            style = f' style="color:{STATUS_COLORS.get(str(v), "#333")}"' if c == "status" else ""
            cells.append(f"<td{style}>{html.escape(_fmt(v))}</td>")
        body_rows.append(f'<tr data-row="{i}">{"".join(cells)}</tr>')
    table_html = (
        f'<div class="scroll"><table class="num" id="variants"><thead><tr>{head}</tr></thead>'
        f"<tbody>{''.join(body_rows)}</tbody></table></div>"
    )
    counts: dict[str, int] = {}
    for s in status:
        counts[s] = counts.get(s, 0) + 1
    name = str(record.get("name") or f.name)
    base = (record.get("sweep") or {}).get("base")
    best = (record.get("summary") or {}).get("best")
    best_html = ""
    if isinstance(best, dict) and isinstance(best.get("values"), dict):
        vals = ", ".join(f"{k} = {_fmt(v)}" for k, v in best["values"].items())
        best_html = f"<p>Best (max path error after the approach): {html.escape(vals)}</p>"
    counts_html = ", ".join(
        f'<span style="color:{STATUS_COLORS.get(s, "#333")}">{html.escape(s)} {k}</span>'
        for s, k in counts.items()
    )
    cfg = {"responsive": True, "displaylogo": False}
    body = (
        f"<h1>sweep {html.escape(name)}</h1>"
        f"<p class='sub'>{n} variants of {html.escape(str(base or '?'))} over "
        f"{html.escape(', '.join(axes) or 'no recorded axes')}; {counts_html}; "
        f"status {html.escape(str(record.get('status', '?')))}. "
        f"{len(trajectories)} trajectories saved.</p>{best_html}"
        f"{_bundle_script()}"
        "<h2>Parallel coordinates</h2><p class='sub'>Drag along an axis to filter the "
        "variants; colour by status.</p>"
        + parcoords.to_html(full_html=False, include_plotlyjs=False, div_id="sweep-parcoords",
                            config=cfg)
        + "<h2>Variants</h2><p class='sub'>Choose the axes with the menus; click a point "
        "or a table row for the variant's numbers and trajectory.</p>"
        + scatter.to_html(full_html=False, include_plotlyjs=False, div_id="sweep-scatter",
                          config=cfg)
        # The variant's numbers beside its plots, not above them: the table is long.
        + '<div style="display:flex; gap:1.5em; align-items:flex-start">'
        '<div id="detail"><p class="sub">No variant selected.</p></div>'
        '<div id="detail-plot" style="display:none; flex:1; min-width:0"></div></div>'
        + table_html
        + f'<script type="application/json" id="sweep-data">{_script_json(payload)}</script>'
        f"<script>\n{asset_text('sweep.js')}</script>"
    )  # fmt: skip
    page = page_html(html.escape(f"sweep {name}: pathfollow report"), body)
    return write_text_atomic(f / REPORT_NAME, page)
