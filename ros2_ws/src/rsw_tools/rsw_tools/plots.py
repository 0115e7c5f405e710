"""Figures of a recorded run and of a Monte Carlo aggregate (matplotlib, Agg backend, PNG).

plot_run: (1) sigma(k), sigma_bar(k) and the attack steps on one time axis (the paper's Fig. 1),
(2) ||x(k)|| (Fig. 2; psi is not drawn: it bounds a mean square over runs), (3) the state trajectories x_i(k),
(4) the online monitor's rate estimates, (5) the hosted residual detector's statistic against its threshold.
plot_mc: E||x(k)||^2 and ||chi(k)|| against k, with psi.
Time is k * sample_time (seconds), from the scenario stored in the file.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from rsw_core.scenario import Scenario
from rsw_graph import topics
from rsw_tools.figures import C_DEC, C_DOS, C_PSI, C_SBAR, C_SIGMA, DPI, STYLE, time_label
from rsw_tools.figures import pyplot as _plt


def _title(s: Mapping[str, Any]) -> str:
    tail = "" if s["complete"] else (" (truncated)" if s["truncated"] else " (incomplete)")
    return f"{s['scenario']}, seed {s['seed']}, run {s['run_index']}{tail}"


def plot_run(path: str | Path, outdir: str | Path, logy: bool = True) -> list[Path]:
    """Write <stem>-modes.png, -norm.png, -states.png (and -monitor.png, -detector.png when recorded) into outdir."""
    from rsw_analysis.inspect_run import inspect_columns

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

        # (2) ||x(k)|| of this run. psi bounds a mean square over runs (E||xtilde||^2), not one run's
        # norm, so it is not drawn here: `rsw run --runs` / `rsw mc` draw it against what it bounds.
        fig, ax = plt.subplots(figsize=(7.5, 4.0))
        norm = np.sqrt(np.einsum("ij,ij->i", x, x)) if x.size else np.empty(0)
        ax.plot(sk * dt, norm, color=C_SIGMA, label=r"$\|x(k)\|$")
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
        # (5) the hosted residual detector, when the scenario had one
        det = run.topics.get(topics.DETECTOR, {})
        if len(det.get("k", ())) and s.get("detector"):
            paths.append(_plot_detector(det, s, ek[dec], stem, out, dt, plt))
    return paths


def _plot_detector(det: dict[str, np.ndarray], s: Mapping[str, Any], deceived: np.ndarray, stem: str, out: Path,
                   dt: float, plt: Any) -> Path:
    """The detector's statistic against its threshold, its alarms, and the steps that were deceived."""
    d = s["detector"]
    defined = np.asarray(det["defined"], dtype=bool)
    alarm = np.asarray(det["alarm"], dtype=bool)
    t = np.asarray(det["k"]) * dt
    stat = np.where(defined, np.asarray(det["statistic"], dtype=np.float64), np.nan)  # gaps where undefined
    fig, ax = plt.subplots(figsize=(7.5, 4.0))
    for j, kk in enumerate(deceived):
        ax.axvspan(kk * dt, (kk + 1) * dt, color=C_DEC, alpha=0.3, linewidth=0,
                   label=f"deceived ({len(deceived)} step{'' if len(deceived) == 1 else 's'})" if j == 0 else None)
    ax.plot(t, stat, color=C_SIGMA, linewidth=0.9, label=f"{d['kind']} statistic")
    ax.axhline(float(d["threshold"]), color=C_PSI, linestyle="--", label=f"threshold {float(d['threshold']):.4g}")
    if alarm.any():
        ax.plot(t[alarm], stat[alarm], "v", color="k", markersize=4, linestyle="none",
                label=f"alarm ({int(alarm.sum())})")
    top = float(np.nanmax(stat)) if defined.any() else 0.0
    if top > 50 * float(d["threshold"]) > 0:  # a large excursion would flatten the threshold's neighbourhood
        ax.set_yscale("symlog", linthresh=float(d["threshold"]))
    ax.set_xlabel(f"time t = k·T  [s]   (T = {dt:g} s)")
    ax.set_ylabel("statistic")
    ax.set_title(f"Residual detector: {_title(s)}")
    ax.legend(loc="upper right", fontsize=8.5, framealpha=0.9)
    return _save(fig, out / f"{stem}-detector.png", plt)


def _plot_monitor(mon: dict[str, np.ndarray], s: Mapping[str, Any], stem: str, out: Path, dt: float, plt: Any) -> Path:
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
        exact = aggregate.get("exact") or {}
        if exact.get("covered"):  # the truth beside the sample mean, with the mean's 95% band
            ex = np.array([np.nan if v is None else v for v in exact["ms_x"]], dtype=float)
            ax1.plot(k[:len(ex)], ex, color="k", linestyle=":", linewidth=1.2,
                     label=rf"exact $E\|x(k)\|^2$ (rsw moments); MC within 95% band at "
                           rf"{100 * (exact.get('mc_within_95') or 0):.0f}% of k")
            se = np.array([np.nan if v is None else v for v in aggregate.get("ms_x_se", [])], dtype=float)
            if se.shape == ms.shape:
                ax1.fill_between(k, np.maximum(ms - 1.96 * se, 1e-300), ms + 1.96 * se, color=C_SIGMA, alpha=0.2,
                                 linewidth=0, label="MC mean ± 1.96 s.e.")
        mst = aggregate.get("ms_xtilde")
        if mst:  # psi bounds E||xtilde||^2: drawn only beside that curve, never against E||x||^2 alone
            ax1.plot(k, np.asarray(mst, dtype=float), color=C_DEC, lw=1.0,
                     label=r"$E\|\tilde x(k)\|^2$, $\tilde x = [x(k); \bar x(k-1)]$")
            if psi is not None:
                ax1.axhline(psi, color="red", linestyle="--",
                            label=rf"$\psi$ = {psi:.4g}: bound on $\limsup E\|\tilde x\|^2$")
        if logy:
            for ax, v in ((ax1, ms), (ax2, chi)):
                if v.size and np.any(v > 0):
                    ax.set_yscale("log")
        ax1.set_ylabel(r"mean square over runs")
        ax2.set_ylabel(r"$\|\chi(k)\|$")
        ax2.set_xlabel(f"time t = k·T [s]   (T = {dt:g} s)")
        ax1.legend(loc="upper right", framealpha=0.9, fontsize=8.5)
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


def params_text(p: dict[str, Any]) -> str:
    """An attack model's parameters as k=v, k=v."""
    return ", ".join(f"{k}={v}" for k, v in p.items())


def plot_stress(res: Mapping[str, Any], path: Path, title: str | None = None) -> None:
    """E||x(k)||^2 under the model and its Bernoulli twin, the worst run, and psi (log scale)."""
    plt = _plt()
    c = res["_curves"]
    t = c["k"] * c["sample_time"]
    fig, ax = plt.subplots(figsize=(7.5, 4.2), constrained_layout=True)
    floor = 1e-12
    q = "x̃" if res["law"] == "time" else "x"
    ax.semilogy(t, np.maximum(c["model_ms"], floor), color="#c0392b", label=f"E||{q}||² under {res['model']}")
    ax.semilogy(t, np.maximum(c["baseline_ms"], floor), color="#1f4e9c",
                label=f"E||{q}||² under Bernoulli, same mean rates")
    ax.semilogy(t, np.maximum(c["worst"], floor), color="#c0392b", alpha=0.35, lw=0.9,
                label=f"worst run ({res['model_result']['worst_run']}) ||{q}||²")
    for name, color, who in (("model_exact", "#7b241c", res["model"]), ("baseline_exact", "k", "Bernoulli")):
        if name in c:
            ax.semilogy(t, np.maximum(c[name], floor), color=color,
                        ls=":", lw=1.1, label=f"exact E||{q}||² under {who} (rsw moments)")
    if res["psi"] is not None and res["threshold"] > 0:
        label = "psi (designed)" if res["psi"] > 0 else "convergence threshold (psi = 0)"
        ax.axhline(res["threshold"], color="#2e7d32", ls="--", label=label)
    ax.set_xlabel(time_label(c["sample_time"]))
    ax.set_ylabel("||x̃||², x̃ = [x(k); x̄(k-1)]" if res["law"] == "time" else "||x||²")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8.5, loc="best")
    ax.set_title(title or f"{res['scenario']} ({res['law']} law), {res['runs']} runs: {res['model']} "
                 f"{params_text(res['params'])}", fontsize=10.5)
    fig.savefig(path, dpi=130)
    plt.close(fig)


def plot_laws(result: dict[str, Any], sc: Scenario, path: Path) -> None:
    """E||x(k)||^2 and ||chi(k)|| of each switching law over the same seeded runs (`rsw compare`)."""
    plt = _plt()
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.2), constrained_layout=True)
    for law, r in result.items():
        t = np.arange(len(r["ms_x"])) * sc.sample_time
        axes[0].semilogy(t, np.maximum(r["ms_x"], 1e-300), label=f"{law} ({r['mode_switches_mean']:.1f} switches)")
        axes[1].semilogy(t, np.maximum(r["chi"], 1e-300), label=law)
    axes[0].set_title(r"$\mathbb{E}\,\|x(k)\|^2$ over runs")
    axes[1].set_title(r"$\|\chi(k)\| = \|\sum_i x^i(k)\|/R$")
    for ax in axes:
        ax.set_xlabel(time_label(sc.sample_time))
        ax.grid(True, which="both", alpha=0.3)
        ax.legend()
    fig.suptitle(f"{sc.name}: switching laws under deception and DoS "
                 f"(alpha={sc.attack.alpha_bar}, beta={sc.attack.beta_bar}, gamma={sc.attack.gamma})")
    fig.savefig(path, dpi=130)
    plt.close(fig)


MOMENTS_FLOOR = 1e-300


def plot_moments(res: dict[str, Any], path: Path, mc: dict[str, Any] | None = None) -> None:
    """Exact E||x(k)||^2 and E||xtilde(k)||^2, their steady-state supremum and psi (log scale).

    mc: an optional Monte Carlo aggregate ("ms_x", "runs", optionally "ms_x_se") drawn over the exact curve.
    """
    plt = _plt()
    t = np.asarray(res["k"], dtype=float) * res["sample_time"]
    fig, ax = plt.subplots(figsize=(7.5, 4.2), constrained_layout=True)

    def arr(v: list[Any]) -> np.ndarray:
        out: np.ndarray = np.maximum(np.array([np.inf if x is None else x for x in v], dtype=float), MOMENTS_FLOOR)
        return out

    ax.semilogy(t, arr(res["ms_xtilde"]), color="#1f4e9c", lw=1.6, label="exact E||x̃(k)||², x̃ = [x(k); x̄(k-1)]")
    ax.semilogy(t, arr(res["ms_x"]), color="#c0392b", lw=1.3, label="exact E||x(k)||²")
    if mc is not None and mc.get("ms_x"):
        ms = np.asarray(mc["ms_x"], dtype=float)
        ax.semilogy(t[:len(ms)], np.maximum(ms, MOMENTS_FLOOR), color="#333333", lw=0.8, ls=":",
                    label=f"Monte Carlo mean E||x(k)||², {mc.get('runs')} runs")
        if mc.get("ms_x_se"):
            se = np.asarray(mc["ms_x_se"], dtype=float)
            ax.fill_between(t[:len(ms)], np.maximum(ms - 1.96 * se, MOMENTS_FLOOR), ms + 1.96 * se, color="#999999",
                            alpha=0.3, lw=0, label="Monte Carlo 95% band")
    sup = res["steady_state"]["sup_ms_xtilde"]
    if sup is not None:
        ax.axhline(sup, color="#1f4e9c", ls=":", lw=1.0, label=f"steady-state sup E||x̃||² = {sup:.3g}")
    if res.get("psi") is not None:
        ratio = res.get("psi_over_sup")
        extra = f" ({ratio:.3g} x the truth)" if ratio is not None else ""
        ax.axhline(res["psi"], color="#2e7d32", ls="--", label=f"psi = {res['psi']:.3g}{extra}")
    ax.set_xlabel(time_label(res["sample_time"]))
    ax.set_ylabel("mean square")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8.5, loc="best")
    ss = res["steady_state"]
    ax.set_title(f"{res['scenario']}: exact moments ({res['switching']} switching, {res['dos']} DoS; "
                 f"radius per period {ss['ms_radius']:.3g})", fontsize=10.5)
    fig.savefig(path, dpi=130)
    plt.close(fig)


def plot_roc(res: dict[str, Any], path: Path) -> None:
    """ROC of one detector: detection probability against the measured false-alarm rate, one curve per attack."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(6.4, 4.4), constrained_layout=True)
    rows = sorted(res["roc"], key=lambda r: r["false_alarm_rate"])
    fa = [max(r["false_alarm_rate"], 1e-6) for r in rows]
    for name in res["attacks"]:
        pd = [r["detection_probability"][name] for r in rows]
        ax.semilogx(fa, pd, marker="o", ms=3.5, label=name)
    ax.axvline(res["false_alarm_rate"], color="k", ls=":", lw=1.0,
               label=f"nominal threshold (FA {res['false_alarm_rate']:.2g} per step)")
    ax.set_xlabel("false-alarm rate per step (attack-free runs)")
    ax.set_ylabel("detection probability (alarm after onset)")
    ax.set_ylim(-0.02, 1.02)
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8.5, loc="best")
    ax.set_title(f"{res['scenario']}: {res['detector']}, {res['runs']} runs x {res['steps']} steps", fontsize=10.5)
    fig.savefig(path, dpi=130)
    plt.close(fig)
