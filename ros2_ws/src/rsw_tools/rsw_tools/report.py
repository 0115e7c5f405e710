"""`rsw report`: one self-contained HTML page of a recorded run or a Monte Carlo folder.

The page inlines its charting library (uPlot, from the pinned npm package that scripts/bootstrap.sh
installs into web/node_modules; see docs/RECORDING.md for why uPlot) and its data, so it opens
anywhere without a network. Tables are written here from the full-resolution numbers: the run's
summary is `rsw_analysis.inspect_run.summarize` itself, the Monte Carlo table is the folder's
aggregate.json (rsw_analysis.montecarlo). Only the charts are downsampled, min/max per bucket,
so a spike inside a bucket is still drawn and a 100,000-step run stays responsive.
"""

from __future__ import annotations

import html
import json
import math
import os
from pathlib import Path
from typing import Any

import numpy as np

from rsw_graph import topics

BUCKETS = 1000
"""Display buckets per chart: each keeps the k of its minimum and maximum of every series."""
UPLOT_JS = Path("web/node_modules/uplot/dist/uPlot.iife.min.js")
UPLOT_CSS = Path("web/node_modules/uplot/dist/uPlot.min.css")
LOG_FLOOR = 1e-300
COLORS = ("#1f4e9c", "#c0392b", "#2e7d32", "#8e44ad", "#e67e22", "#16a085", "#7f8c8d", "#d35400")


class ReportError(ValueError):
    """The input is neither an rsw MCAP file nor a Monte Carlo folder, or uPlot is not installed."""


# ---------------------------------------------------------------- downsampling (display only)


def minmax_indices(cols: np.ndarray, buckets: int = BUCKETS) -> np.ndarray:
    """Sorted row indices that keep, per bucket of rows, the minimum and maximum of every column.

    cols: (n, m) values (NaN allowed). Rows are all kept when n <= 2 * buckets; the first and last
    rows always are.
    """
    v = np.asarray(cols, dtype=float)
    if v.ndim == 1:
        v = v[:, None]
    n = v.shape[0]
    if n <= 2 * buckets:
        return np.arange(n)
    w = math.ceil(n / buckets)
    b = math.ceil(n / w)
    pad = np.full((b * w - n, v.shape[1]), np.nan)
    blocks = np.vstack([v, pad]).reshape(b, w, v.shape[1])
    lo = np.where(np.isnan(blocks), np.inf, blocks).argmin(axis=1)
    hi = np.where(np.isnan(blocks), -np.inf, blocks).argmax(axis=1)
    base = (np.arange(b) * w)[:, None]
    idx = np.concatenate([(base + lo).ravel(), (base + hi).ravel(), [0, n - 1]])
    return np.unique(idx[idx < n])


def _js(v: np.ndarray, log: bool = False) -> list[float | None]:
    """Values for the page: NaN/inf (and, on a log axis, values <= 0) become gaps (null)."""
    a = np.asarray(v, dtype=float)
    ok = np.isfinite(a) & ((a > 0) if log else True)
    return [float(x) if good else None for x, good in zip(a.tolist(), ok.tolist(), strict=True)]


def _chart(cid: str, title: str, t: np.ndarray, series: list[dict[str, Any]], *, ylabel: str = "",
           log: bool = False, bands: list[tuple[int, int]] | None = None, marks: list[float] | None = None,
           note: str = "", ymin: float | None = None, ymax: float | None = None) -> dict[str, Any]:
    """One chart: every series on the time axis t, downsampled together (min/max per bucket)."""
    cols = np.column_stack([np.asarray(s["values"], dtype=float) for s in series]) if series else np.empty((len(t), 0))
    idx = minmax_indices(cols) if cols.size else np.arange(len(t))
    out = []
    for j, s in enumerate(series):
        out.append({**{k: v for k, v in s.items() if k != "values"}, "values": _js(cols[idx, j], log)})
    return {"id": cid, "title": title, "ylabel": ylabel, "log": log, "x": _js(t[idx]), "series": out,
            "bands": bands or [], "marks": marks or [], "note": note, "points": len(t),
            "shown": len(idx), "ymin": ymin, "ymax": ymax}


# ---------------------------------------------------------------- one run


def _on_grid(k_grid: np.ndarray, k: np.ndarray, v: np.ndarray) -> np.ndarray:
    """v (indexed like k) placed on k_grid; NaN where a step has no message."""
    shape = (len(k_grid), *v.shape[1:])
    out = np.full(shape, np.nan)
    if len(k):
        pos = np.searchsorted(k_grid, k)
        ok = (pos < len(k_grid)) & (k_grid[np.minimum(pos, len(k_grid) - 1)] == k)
        out[pos[ok]] = v[ok]
    return out


def _ffill(v: np.ndarray) -> np.ndarray:
    """Hold the last row that is not all-NaN (the controller's held x̄ over lost slots)."""
    good = ~np.all(np.isnan(v), axis=1) if v.ndim == 2 else ~np.isnan(v)
    idx = np.where(good, np.arange(len(v)), 0)
    np.maximum.accumulate(idx, out=idx)
    out = v[idx].copy()
    out[~good & (np.cumsum(good) == 0)] = np.nan
    return out


def run_page_data(path: str | Path) -> tuple[dict[str, Any], Any, str]:
    """The charts of one run, its summary (inspect's) and its scenario text."""
    from rsw_analysis.inspect_run import InspectError, read_columns, summarize

    run = read_columns(path)
    if "rsw_run" not in run.metadata:
        raise InspectError(f"'{path}' is not an rsw run (no rsw_run metadata); `rsw inspect` lists what it holds")
    s = summarize(run)
    dt = float(s["sample_time"])
    st, ctl, ev, meas = (run.topics.get(t, {}) for t in (topics.STATE, topics.CONTROL, topics.EVENTS,
                                                          topics.MEASUREMENT))
    sk = st.get("k", np.empty(0, dtype=np.int64)).astype(np.int64)
    t = sk * dt
    x = run.states()
    charts: list[dict[str, Any]] = []
    nx = x.shape[1] if x.ndim == 2 else 0
    series: list[dict[str, Any]] = [{"label": f"x{i + 1}(k)", "color": COLORS[i % len(COLORS)], "values": x[:, i]}
                                    for i in range(nx)]
    mx = meas.get("x", np.empty((0, nx)))
    if len(meas.get("k", ())) and mx.ndim == 2 and mx.shape[1]:
        xbar = _ffill(_on_grid(sk, meas["k"].astype(np.int64), mx))
        series += [{"label": f"x̄{i + 1}(k) received", "color": COLORS[i % len(COLORS)], "dash": True,
                    "values": xbar[:, i]} for i in range(min(nx, xbar.shape[1]))]
    charts.append(_chart("states", "x(k) beside the received x̄(k) (held over DoS slots)", t, series,
                         ylabel="state"))
    norm = np.sqrt(np.einsum("ij,ij->i", x, x)) if x.size else np.empty(0)
    psi_note = ("ψ bounds the mean square over runs, limsup E||x̃(k)||² (time law), not one run's norm: it is "
                "drawn on the Monte Carlo report (`rsw run --runs R`, then `rsw report DIR`)")
    charts.append(_chart("norm", "||x(k)||", t, [{"label": "||x(k)||", "color": COLORS[0], "values": norm}],
                         ylabel="||x||", log=bool(norm.size and np.any(norm > 0)), note=psi_note))
    sigma = st.get("mode", np.empty(0)).astype(float)
    sbar = _on_grid(sk, ctl.get("k", np.empty(0, dtype=np.int64)).astype(np.int64),
                    ctl.get("controller_mode", np.empty(0)).astype(float))
    charts.append(_chart("modes", "σ(k) plant mode and σ̄(k) controller mode", t,
                         [{"label": "σ(k)", "color": COLORS[0], "values": sigma, "step": True},
                          {"label": "σ̄(k)", "color": COLORS[1], "values": sbar, "step": True, "dash": True}],
                         ylabel="mode"))
    ek = ev.get("k", np.empty(0, dtype=np.int64)).astype(np.int64)
    dos = _on_grid(sk, ek, ev.get("dos", np.empty(0, dtype=bool)).astype(float))
    dec = _on_grid(sk, ek, (ev.get("deception", np.empty(0, dtype=bool))
                            & ~ev.get("dos", np.empty(0, dtype=bool))).astype(float))
    charts.append(_chart("attacks", f"attack lanes: DoS ({s['dos_steps']} steps), deception delivered "
                         f"({s['deception_steps']} steps)", t,
                         [{"label": "DoS", "color": "#c0392b", "values": 0.8 * dos, "step": True, "fill": True},
                          {"label": "deception", "color": "#8e44ad", "values": 1.0 + 0.8 * dec, "step": True,
                           "fill": True, "fill_to": 1.0}], ylabel="lane", ymin=-0.1, ymax=2.0))
    mon = run.topics.get(topics.MONITOR, {})
    m = s.get("monitor")
    if m and len(mon.get("k", ())):
        mt = mon["k"].astype(np.int64) * dt
        for key, design, col, name, kind in (("dos", m["design_beta_bar"], "#c0392b", "DoS rate", "dos_rate"),
                                             ("deception", m["design_alpha_bar"], "#8e44ad", "deception rate",
                                              "deception_rate")):
            ser: list[dict[str, Any]] = [
                {"label": f"{name} estimate", "color": col, "values": mon[f"{key}_rate"]},
                {"label": "95% high", "color": col, "values": mon[f"{key}_high"], "thin": True},
                {"label": "95% low", "color": col, "values": mon[f"{key}_low"], "thin": True},
                {"label": "window estimate", "color": "#7f8c8d", "values": mon[f"{key}_window_rate"], "thin": True}]
            if design is not None:
                ser.append({"label": f"design {float(design):g}", "color": "#2e7d32", "dash": True,
                            "values": np.full(len(mt), float(design))})
            marks = [a["k"] * dt for a in m["alarms"] if a["kind"] == kind and a["raised"]]
            charts.append(_chart(f"monitor-{key}", f"monitor: {name} with its 95% interval; alarms raised "
                                 f"({len(marks)}) as vertical lines", mt, ser, ylabel="rate", bands=[(2, 3)],
                                 marks=marks, ymin=0.0, ymax=1.0))
    det = run.topics.get(topics.DETECTOR, {})
    d = s.get("detector")
    if d and len(det.get("k", ())):
        charts.append(_detector_chart(det, d, dt))
    return {"kind": "run", "sample_time": dt, "charts": charts}, s, run.info.get("scenario", "")


def _detector_chart(det: dict[str, np.ndarray], d: Any, dt: float) -> dict[str, Any]:
    """The hosted detector's statistic (gaps where it is not defined) against its threshold, alarms as lines.

    A log axis once the statistic runs far past the threshold (a bounded deception against chi-square),
    as `rsw plot`'s detector figure does, so the threshold stays visible.
    """
    dk = det["k"].astype(np.int64)
    stat = np.where(np.asarray(det["defined"], dtype=bool), np.asarray(det["statistic"], dtype=float), np.nan)
    thr = float(d["threshold"])
    finite = stat[np.isfinite(stat)]
    log = bool(finite.size and thr > 0 and finite.max() > 50 * thr)
    marks = (dk[np.asarray(det["alarm"], dtype=bool)] * dt).tolist()
    return _chart("detector", f"detector {d['kind'] or ''}: statistic against its threshold; alarms ({d['alarms']}) "
                  "as vertical lines", dk * dt,
                  [{"label": "statistic", "color": COLORS[0], "values": stat},
                   {"label": f"threshold {thr:.4g}", "color": "#c0392b", "dash": True,
                    "values": np.full(len(dk), thr)}], ylabel="statistic", log=log, marks=marks)


# ---------------------------------------------------------------- a Monte Carlo folder


def mc_page_data(folder: Path) -> tuple[dict[str, Any], dict[str, Any]]:
    """The charts of a Monte Carlo folder: its aggregate's curves and each run's spread."""
    from rsw_analysis.inspect_run import InspectError, read_columns

    agg = json.loads((folder / "aggregate.json").read_text())
    dt = float(agg.get("sample_time", 1.0))
    ms = np.asarray(agg.get("ms_x") or [], dtype=float)
    chi = np.asarray(agg.get("chi") or [], dtype=float)
    t = np.arange(len(ms)) * dt
    per_sq: list[np.ndarray] = []
    for row in agg.get("per_run", []):
        f = folder / Path(str(row.get("file", ""))).name
        if not row.get("complete") or not f.is_file():
            continue
        try:
            x = read_columns(f).states()
        except InspectError:
            continue
        if x.shape[0] == len(ms):
            per_sq.append(np.einsum("ij,ij->i", x, x))
    series: list[dict[str, Any]] = [{"label": f"E||x(k)||² over {agg.get('runs_complete', agg.get('runs'))} runs",
                                     "color": COLORS[0], "values": ms}]
    bands: list[tuple[int, int]] = []
    if per_sq:
        sq = np.vstack(per_sq)
        series += [{"label": f"max over runs of ||xⁱ(k)||² ({len(per_sq)} runs)", "color": "#7f8c8d",
                    "values": sq.max(axis=0), "thin": True},
                   {"label": "min over runs of ||xⁱ(k)||²", "color": "#7f8c8d", "values": sq.min(axis=0),
                    "thin": True}]
        bands.append((1, 2))
    mst = agg.get("ms_xtilde")
    psi = agg.get("psi")
    note = f"ψ: {agg.get('psi_source', 'no bound')}"
    if mst:
        series.append({"label": "E||x̃(k)||², x̃ = [x(k); x̄(k−1)]", "color": "#8e44ad",
                       "values": np.asarray(mst, dtype=float)})
        if psi is not None:
            series.append({"label": f"ψ = {psi:.6g}: bound on limsup E||x̃||²", "color": "red", "dash": True,
                           "values": np.full(len(ms), float(psi))})
    else:
        note += "; ψ is drawn only beside E||x̃(k)||², the quantity it bounds"
    exact = agg.get("exact") or {}
    if exact.get("covered") and exact.get("ms_x"):
        ex = np.array([np.nan if v is None else v for v in exact["ms_x"]], dtype=float)
        if len(ex) == len(ms):
            series.append({"label": "exact E||x(k)||² (rsw moments)", "color": "#000000", "dash": True, "values": ex})
    charts = [_chart("ms", "mean square over runs, with the per-run spread (min..max of ||xⁱ(k)||²)", t, series,
                     ylabel="mean square", log=True, bands=bands, note=note)]
    cser: list[dict[str, Any]] = [{"label": "||χ(k)|| = ||Σᵢ xⁱ(k)||/R", "color": COLORS[1], "values": chi}]
    cb: list[tuple[int, int]] = []
    if per_sq:
        nrm = np.sqrt(np.vstack(per_sq))
        cser += [{"label": "max over runs of ||xⁱ(k)||", "color": "#7f8c8d", "values": nrm.max(axis=0), "thin": True},
                 {"label": "min over runs of ||xⁱ(k)||", "color": "#7f8c8d", "values": nrm.min(axis=0), "thin": True}]
        cb.append((1, 2))
    charts.append(_chart("chi", "the paper's ||χ(k)||, with the per-run spread of ||xⁱ(k)||", t, cser,
                         ylabel="norm", log=True, bands=cb))
    return {"kind": "montecarlo", "sample_time": dt, "charts": charts}, agg


# ---------------------------------------------------------------- HTML


def _cell(v: Any) -> str:
    """A value as the JSON `rsw inspect --json` prints for it (exact: never rounded here)."""
    return html.escape(json.dumps(v, ensure_ascii=False))


def _kv_table(rows: dict[str, Any], cls: str) -> str:
    body = "".join(f'<tr><th>{html.escape(k)}</th><td data-key="{html.escape(k)}">{_cell(v)}</td></tr>'
                   for k, v in rows.items())
    return f'<table class="{cls}">{body}</table>'


def _run_tables(s: Any) -> str:
    from rsw_analysis.inspect_run import format_summary

    flat = {k: v for k, v in s.items() if not isinstance(v, dict | list)}
    parts = [f"<h2>Summary (<code>rsw inspect</code>)</h2><pre id=\"inspect-text\">{html.escape(format_summary(s))}"
             "</pre>", "<details open><summary>every number of <code>rsw inspect --json</code></summary>",
             _kv_table(flat, "summary"), "<h3>messages per topic</h3>", _kv_table(dict(s["topics"]), "topics")]
    m = s.get("monitor")
    if m:
        parts += ["<h3>monitor</h3>", _kv_table({k: v for k, v in m.items() if k != "alarms"}, "monitor")]
        rows = "".join("<tr>" + "".join(f"<td>{_cell(a[c])}</td>" for c in ("k", "kind", "raised", "estimate", "low",
                                                                             "high", "design")) + "</tr>"
                       for a in m["alarms"])
        parts.append("<h3>alarms</h3><table class=\"alarms\"><tr><th>k</th><th>kind</th><th>raised</th>"
                     f"<th>estimate</th><th>low</th><th>high</th><th>design</th></tr>{rows}</table>")
    d = s.get("detector")
    if d:
        parts += ["<h3>detector</h3>", _kv_table(dict(d), "detector")]
    parts.append("</details>")
    return "".join(parts)


def _mc_tables(agg: dict[str, Any]) -> str:
    from rsw_analysis.montecarlo import PER_RUN_FIELDS

    keys = ("source", "scenario", "seed", "runs", "runs_complete", "steps", "sample_time", "psi", "psi_source",
            "all_equal_simulator", "layout", "seconds", "failed")
    head: dict[str, Any] = {k: agg.get(k) for k in keys if k in agg}
    if agg.get("ms_x"):
        head["ms_x_final"] = agg["ms_x"][-1]
        head["chi_final"] = agg["chi"][-1]
    if agg.get("ms_xtilde"):
        head["ms_xtilde_final"] = agg["ms_xtilde"][-1]
    rows = "".join('<tr data-run="{}">'.format(int(r.get("run_index", -1)))
                   + "".join(f'<td data-field="{f}">{_cell(r.get(f))}</td>' for f in PER_RUN_FIELDS) + "</tr>"
                   for r in agg.get("per_run", []))
    heads = "".join(f"<th>{f}</th>" for f in PER_RUN_FIELDS)
    return ("<h2>Aggregate (<code>aggregate.json</code>)</h2>" + _kv_table(head, "summary")
            + f'<h2>Per run (<code>runs.csv</code>)</h2><table class="per-run"><tr>{heads}</tr>{rows}</table>')


def _assets(root: Path | None) -> tuple[str, str]:
    base = root or Path(os.environ.get("RSW_ROOT", Path.cwd()))
    js, css = base / UPLOT_JS, base / UPLOT_CSS
    if not js.is_file() or not css.is_file():
        raise ReportError(f"uPlot is not installed ({js} is missing): run `make setup` (it runs `npm ci` in web/; "
                          "Node.js and npm are needed)")
    return js.read_text(), css.read_text()


def _json_script(obj: Any) -> str:
    text = json.dumps(obj, ensure_ascii=False, allow_nan=False).replace("</", "<\\/")
    return f'<script type="application/json" id="rsw-data">{text}</script>'


def render(title: str, tables: str, data: dict[str, Any], scenario: str = "", root: Path | None = None) -> str:
    """The whole page: styles, uPlot, the data and the code that draws it, all inline."""
    js, css = _assets(root)
    scen = (f"<details><summary>scenario (as recorded)</summary><pre id=\"scenario\">{html.escape(scenario)}</pre>"
            "</details>") if scenario else ""
    return f"""<!doctype html>
<html lang="en"><head><meta charset="utf-8"><title>{html.escape(title)}</title>
<meta name="viewport" content="width=device-width, initial-scale=1">
<style>{css}</style><style>{_CSS}</style></head>
<body><h1>{html.escape(title)}</h1>
<p class="hint">Charts: drag to zoom, double-click to reset; each keeps the minimum and maximum of every
{BUCKETS}th of the steps (tables show the full-resolution numbers).</p>
{scen}<div id="charts"></div>{tables}
{_json_script(data)}
<script>{js}</script>
<script>{_JS}</script>
</body></html>
"""


def report(src: str | Path, out: str | Path, root: Path | None = None) -> dict[str, Any]:
    """Write the page for a run (an .mcap file) or a Monte Carlo folder (aggregate.json); what was written."""
    p = Path(src)
    if p.is_dir():
        if not (p / "aggregate.json").is_file():
            raise ReportError(f"'{p}' is a folder without aggregate.json: give an .mcap file or a folder that "
                              "`rsw run --runs R --out DIR` wrote")
        data, agg = mc_page_data(p)
        title = (f"Monte Carlo: {agg.get('scenario', '?')}, seed {agg.get('seed')}, "
                 f"{agg.get('runs_complete', agg.get('runs'))}/{agg.get('runs')} runs x {agg.get('steps')} steps")
        page = render(title, _mc_tables(agg), data, root=root)
    else:
        data, s, scenario = run_page_data(p)
        tail = "" if s["complete"] else (" (truncated)" if s["truncated"] else " (incomplete)")
        title = f"Run: {s['scenario']}, seed {s['seed']}, {s['steps']} steps{tail}"
        page = render(title, _run_tables(s), data, scenario, root=root)
    o = Path(out)
    o.parent.mkdir(parents=True, exist_ok=True)
    o.write_text(page, encoding="utf-8")
    return {"out": str(o), "kind": data["kind"], "charts": len(data["charts"]), "bytes": len(page.encode())}


_CSS = """
body{font-family:system-ui,sans-serif;margin:1.2em;color:#222;max-width:1100px}
h1{font-size:1.35em}h2{font-size:1.15em;margin-top:1.4em}h3{font-size:1em}
.hint,.note{color:#555;font-size:.9em}.chart{margin:1.2em 0}.chart h3{margin:.2em 0}
table{border-collapse:collapse;font-size:.85em;margin:.4em 0}td,th{border:1px solid #ccc;padding:2px 6px;
text-align:left;font-variant-numeric:tabular-nums}pre{background:#f6f6f6;padding:.6em;overflow-x:auto;font-size:.85em}
"""

_JS = r"""
(function () {
  const data = JSON.parse(document.getElementById('rsw-data').textContent);
  const root = document.getElementById('charts');
  const width = () => Math.max(480, Math.min(1100, document.body.clientWidth - 10));
  const plots = [];
  const logTicks = (u, vals) => vals.map(v => v == null ? '' : (v >= 0.01 && v < 1e4 ? String(+v.toPrecision(3))
    : v.toExponential(0)));
  function marksPlugin(marks) {
    return { hooks: { draw: [u => {
      const ctx = u.ctx; ctx.save(); ctx.strokeStyle = '#000'; ctx.lineWidth = 1;
      for (const m of marks) {
        const px = u.valToPos(m, 'x', true);
        if (px < u.bbox.left || px > u.bbox.left + u.bbox.width) continue;
        ctx.beginPath(); ctx.moveTo(px, u.bbox.top); ctx.lineTo(px, u.bbox.top + u.bbox.height); ctx.stroke();
      }
      ctx.restore();
    }] } };
  }
  for (const c of data.charts) {
    const box = document.createElement('div'); box.className = 'chart'; box.id = 'chart-' + c.id;
    const h = document.createElement('h3'); h.textContent = c.title; box.appendChild(h);
    const info = document.createElement('div'); info.className = 'note';
    info.textContent = 'time t = k·T [s], T = ' + data.sample_time + ' s; ' + c.points + ' steps, ' + c.shown +
      ' drawn' + (c.note ? '. ' + c.note : '');
    root.appendChild(box);
    const series = [{ label: 't [s]' }];
    for (const s of c.series) {
      const o = { label: s.label, stroke: s.color, width: s.thin ? 0.8 : 1.5, spanGaps: false };
      if (s.dash) o.dash = [6, 4];
      if (s.step) o.paths = uPlot.paths.stepped({ align: 1 });
      if (s.fill) { o.fill = s.color + '55'; o.fillTo = s.fill_to === undefined ? 0 : s.fill_to; }
      series.push(o);
    }
    const y = { distr: c.log ? 3 : 1 };
    if (c.ymin !== null && c.ymax !== null) y.range = [c.ymin, c.ymax];
    const opts = {
      width: width(), height: 260, series: series,
      scales: { x: { time: false }, y: y },
      axes: [{ label: 't [s]' }, { label: c.ylabel, size: 70, values: c.log ? logTicks : undefined }],
      bands: c.bands.map(b => ({ series: [b[0] + 1, b[1] + 1], fill: 'rgba(120,120,120,0.18)' })),
      cursor: { sync: { key: 'rsw' } },
      plugins: c.marks.length ? [marksPlugin(c.marks)] : [],
    };
    plots.push(new uPlot(opts, [c.x, ...c.series.map(s => s.values)], box));
    box.appendChild(info);
  }
  window.addEventListener('resize', () => { for (const p of plots) p.setSize({ width: width(), height: 260 }); });
  document.body.dataset.charts = String(plots.length);
})();
"""
