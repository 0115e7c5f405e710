"""Figures of a recorded run and of a Monte Carlo aggregate (matplotlib, Agg backend, PNG).

plot_run: (1) sigma(k), sigma_bar(k) and the attack steps on one time axis (the paper's Fig. 1),
(2) ||x(k)|| with the stated bound psi (Fig. 2), (3) the state trajectories x_i(k).
plot_mc: E||x(k)||^2 and ||chi(k)|| against k, with psi.
Time is k * sample_time (seconds), from the scenario stored in the file.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from rsw_graph import topics

DPI = 150
STYLE = {
    "font.size": 11, "axes.titlesize": 12, "axes.labelsize": 11, "legend.fontsize": 9.5,
    "xtick.labelsize": 10, "ytick.labelsize": 10, "axes.grid": True, "grid.alpha": 0.3,
    "lines.linewidth": 1.4, "figure.constrained_layout.use": True,
}
C_SIGMA, C_SBAR, C_DOS, C_DEC, C_PSI = "#1f4e9c", "#e07b00", "#c0392b", "#7d3c98", "#2e7d32"


def _plt() -> Any:
    import matplotlib

    matplotlib.use("Agg", force=True)
    import matplotlib.pyplot as plt

    return plt


def _title(s: dict[str, Any]) -> str:
    tail = "" if s["complete"] else (" (truncated)" if s["truncated"] else " (incomplete)")
    return f"{s['scenario']}, seed {s['seed']}, run {s['run_index']}{tail}"


def plot_run(path: str | Path, outdir: str | Path, logy: bool = True) -> list[Path]:
    """Write <stem>-modes.png, -norm.png, -states.png (and -monitor.png when recorded) into outdir."""
    from rsw_bringup.inspect_run import inspect_columns

    s, run = inspect_columns(path)
    out = Path(outdir)
    out.mkdir(parents=True, exist_ok=True)
    stem = Path(path).stem
    dt = float(s["sample_time"])
    st, ctl, ev = (run.topics.get(t, {}) for t in (topics.STATE, topics.CONTROL, topics.EVENTS))
    sk, sigma = st.get("k", np.empty(0)), st.get("mode", np.empty(0))
    ck, sbar = ctl.get("k", np.empty(0)), ctl.get("controller_mode", np.empty(0))
    ek = ev.get("k", np.empty(0))
    dos = ev.get("dos", np.empty(0, dtype=bool))
    dec = ev.get("deception", np.empty(0, dtype=bool)) & ~dos
    x = run.states()
    plt = _plt()
    paths: list[Path] = []
    n_modes = int(max(sigma.max(initial=1), sbar.max(initial=1)))

    with plt.rc_context(STYLE):
        # (1) switching signal, controller mode and attacks
        fig, (ax1, ax2) = plt.subplots(2, 1, figsize=(7.5, 4.6), sharex=True, height_ratios=[3, 1.3])
        ax1.step(sk * dt, sigma, where="post", color=C_SIGMA, label=r"$\sigma(k)$ plant mode")
        ax1.step(ck * dt, sbar, where="post", color=C_SBAR, linestyle="--", label=r"$\bar\sigma(k)$ controller mode")
        # shade the steps where the controller runs the wrong mode's gain (asynchronous)
        _, si, ci = np.intersect1d(sk, ck, return_indices=True)
        wrong = sk[si][sigma[si] != sbar[ci]]
        for j, kk in enumerate(wrong):
            ax1.axvspan(kk * dt, (kk + 1) * dt, color=C_SBAR, alpha=0.18, linewidth=0,
                        label=f"asynchronous ({len(wrong)} step{'' if len(wrong) == 1 else 's'})" if j == 0 else None)
        ax1.set_yticks(range(1, n_modes + 1))
        ax1.set_ylim(0.6, n_modes + 0.9)
        ax1.set_ylabel("mode")
        ax1.legend(loc="upper left", ncols=3, framealpha=0.95, fontsize=9)
        ax1.set_title(f"Switching signal and attacks: {_title(s)}")
        ax2.vlines(ek[dec] * dt, 1.6, 2.4, color=C_DEC, linewidth=1.0)
        ax2.vlines(ek[dos] * dt, 0.6, 1.4, color=C_DOS, linewidth=1.0)
        ax2.set_yticks([1, 2], [f"DoS\n({int(dos.sum())} steps)", f"deception\n({int(dec.sum())} steps)"])
        for lab, col in zip(ax2.get_yticklabels(), (C_DOS, C_DEC), strict=True):
            lab.set_color(col)
        ax2.set_ylim(0.4, 2.6)
        ax2.grid(axis="y", visible=False)
        ax2.set_xlabel(f"time t = k·T  [s]   (T = {dt:g} s)")
        paths.append(_save(fig, out / f"{stem}-modes.png", plt))

        # (2) ||x(k)|| with psi
        fig, ax = plt.subplots(figsize=(7.5, 4.0))
        norm = np.sqrt(np.einsum("ij,ij->i", x, x)) if x.size else np.empty(0)
        ax.plot(sk * dt, norm, color=C_SIGMA, label=r"$\|x(k)\|$")
        if s["psi"] is not None:
            ax.axhline(s["psi"], color=C_PSI, linestyle="--", label=rf"$\psi$ = {s['psi']:.4g} (stated bound)")
        if logy and norm.size and np.all(norm[np.isfinite(norm)] >= 0) and np.any(norm > 0):
            ax.set_yscale("log")
        ax.set_xlabel(f"time t = k·T  [s]   (T = {dt:g} s)")
        ax.set_ylabel(r"$\|x(k)\|$")
        ax.set_title(f"State norm: {_title(s)}")
        ax.legend(loc="upper right", framealpha=0.9)
        paths.append(_save(fig, out / f"{stem}-norm.png", plt))

        # (3) state trajectories
        fig, ax = plt.subplots(figsize=(7.5, 4.0))
        for i in range(x.shape[1] if x.ndim == 2 else 0):
            ax.plot(sk * dt, x[:, i], label=rf"$x_{{{i + 1}}}(k)$")
        ax.axhline(0.0, color="0.4", linewidth=0.8)
        ax.set_xlabel(f"time t = k·T  [s]   (T = {dt:g} s)")
        ax.set_ylabel("state")
        ax.set_title(f"State trajectories: {_title(s)}")
        ax.legend(loc="upper right", framealpha=0.9)
        paths.append(_save(fig, out / f"{stem}-states.png", plt))

        # (4) the online monitor's estimates, when the file has them
        mon = run.topics.get(topics.MONITOR, {})
        if len(mon.get("k", ())) and s.get("monitor"):
            paths.append(_plot_monitor(mon, s, stem, out, dt, plt))
    return paths


def _plot_monitor(mon: dict[str, np.ndarray], s: dict[str, Any], stem: str, out: Path, dt: float, plt: Any) -> Path:
    """DoS and deception estimates with 95% intervals, the design rates and the alarms raised."""
    m = s["monitor"]
    t = mon["k"] * dt
    fig, axes = plt.subplots(2, 1, figsize=(7.5, 5.2), sharex=True)
    for ax, key, design, col, name in ((axes[0], "dos", m["design_beta_bar"], C_DOS, "DoS rate"),
                                       (axes[1], "deception", m["design_alpha_bar"], C_DEC, "deception rate")):
        ax.fill_between(t, mon[f"{key}_low"], mon[f"{key}_high"], color=col, alpha=0.18, linewidth=0,
                        label="95% interval")
        ax.plot(t, mon[f"{key}_rate"], color=col, label="cumulative estimate")
        ax.plot(t, mon[f"{key}_window_rate"], color=col, alpha=0.45, linewidth=0.8, label="window estimate")
        if design is not None:
            ax.axhline(float(design), color=C_PSI, linestyle="--", label=f"design {float(design):g}")
        kind = "dos_rate" if key == "dos" else "deception_rate"
        for j, a in enumerate(a for a in m["alarms"] if a["kind"] == kind and a["raised"]):
            ax.axvline(a["k"] * dt, color="k", linewidth=0.8, label="alarm raised" if j == 0 else None)
        ax.set_ylim(0.0, 1.0)
        ax.set_ylabel(name)
        ax.legend(loc="upper right", fontsize=8.5, framealpha=0.9, ncols=2)
    axes[0].set_title(f"Online attack monitor: {_title(s)}")
    axes[1].set_xlabel(f"time t = k·T  [s]   (T = {dt:g} s)")
    return _save(fig, out / f"{stem}-monitor.png", plt)


def plot_mc(aggregate: dict[str, Any], outdir: str | Path, logy: bool = True) -> list[Path]:
    """E||x(k)||^2 and ||chi(k)|| over the runs of an aggregate (graph or simulator), psi if known."""
    out = Path(outdir)
    out.mkdir(parents=True, exist_ok=True)
    ms = np.asarray(aggregate["ms_x"], dtype=float)
    chi = np.asarray(aggregate["chi"], dtype=float)
    dt = float(aggregate.get("sample_time", 1.0))
    k = np.arange(len(ms)) * dt
    psi = aggregate.get("psi")
    runs = aggregate.get("runs_complete", aggregate.get("runs"))
    plt = _plt()
    with plt.rc_context(STYLE):
        fig, (ax1, ax2) = plt.subplots(2, 1, figsize=(7.5, 6.0), sharex=True)
        ax1.plot(k, ms, color=C_SIGMA, label=rf"$E\|x(k)\|^2$ over {runs} runs")
        ax2.plot(k, chi, color=C_SBAR, label=r"$\|\chi(k)\| = \|\sum_i x^i(k)\|/R$")
        if psi is not None:  # psi bounds the mean square, so only on that panel
            ax1.axhline(psi, color="red", linestyle="--", label=rf"$\psi$ = {psi:.4g} (Theorem 1 bound)")
        if logy:
            for ax, v in ((ax1, ms), (ax2, chi)):
                if v.size and np.any(v > 0):
                    ax.set_yscale("log")
        ax1.set_ylabel(r"$E\|x(k)\|^2$")
        ax2.set_ylabel(r"$\|\chi(k)\|$")
        ax2.set_xlabel(f"time t = k·T [s]   (T = {dt:g} s)")
        ax1.legend(loc="upper right", framealpha=0.9)
        ax2.legend(loc="upper right", framealpha=0.9)
        src = aggregate.get("source", "graph")
        ax1.set_title(f"Monte Carlo ({src}): {aggregate.get('scenario', '?')}, seed {aggregate.get('seed')}, "
                      f"{runs} runs x {len(ms) - 1} steps")
        path = _save(fig, out / "mc.png", plt)
    return [path]


def _save(fig: Any, path: Path, plt: Any) -> Path:
    fig.savefig(path, dpi=DPI)
    plt.close(fig)
    return path
