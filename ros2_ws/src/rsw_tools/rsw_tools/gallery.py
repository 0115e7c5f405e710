"""`rsw gallery`: regenerate the figure gallery in docs/figures (single runs, Monte Carlo, attack sweeps).

attack_sweep: E||x(k)||^2 of the reference simulator over R runs for each value of one attack
parameter (alpha_bar, beta_bar or the deception bound gamma), with the psi the LMIs give for
that value (Theorem 1 with the scenario's gains; Theorem 2's synthesis when Theorem 1 fails).
plot_attack_sweep: four panels like the paper's Figs. 3-5. make_gallery: everything, plus an
index docs/figures/README.md saying what each figure shows and how it was made.

psi bounds the asymptotic E||xtilde(k)||^2 of the augmented state xtilde = [x(k); xbar(k-1)]
(rsw_core.bounds.psi), which is at least E||x(k)||^2; the figures draw it against E||x(k)||^2
and say so.
"""

from __future__ import annotations

import dataclasses
import math
import os
import shutil
import sys
import tempfile
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from rsw_core import scenario as scn
from rsw_core.psi import applicable_bound
from rsw_core.simulate import simulate
from rsw_tools.figures import DPI, STYLE
from rsw_tools.figures import pyplot as _plt

PARAMS = {"alpha": "alpha_bar", "beta": "beta_bar", "gamma": "gamma"}
SYMBOLS = {"alpha": r"$\bar\alpha$", "beta": r"$\bar\beta$", "gamma": r"$\gamma$"}
WORDS = {"alpha": "deception probability", "beta": "DoS probability", "gamma": "deception bound"}
SWEEPS = {"alpha": (0.0, 0.1, 0.2, 0.3), "beta": (0.0, 0.1, 0.2, 0.3), "gamma": (0.05, 0.1, 0.15, 0.2)}
MC_RUNS = 100
SWEEP_RUNS = 100
DEFAULT_OUT = "docs/figures"
C_MS, C_PSI = "#1f4e9c", "#c0392b"
PSI_NOTE = (r"$\psi$ bounds $\limsup_k E\|\tilde x(k)\|^2$ of the augmented state $\tilde x = [x(k);\,\bar x(k-1)]$, "
            r"which is $\geq E\|x(k)\|^2$: the blue curve may sit well below it.")


def _root() -> Path:
    return Path(os.environ.get("RSW_ROOT", Path.cwd()))


def with_attack(sc: scn.Scenario, param: str, value: float) -> scn.Scenario:
    """The scenario with one attack parameter replaced (validated like a scenario field)."""
    if param not in PARAMS:
        raise scn.ScenarioError("param", f"must be one of {', '.join(PARAMS)}, got {param!r}")
    v = float(value)
    if not math.isfinite(v) or v < 0.0 or (param != "gamma" and v > 1.0):
        rng = "[0, inf)" if param == "gamma" else "[0, 1]"
        raise scn.ScenarioError(f"attack.{PARAMS[param]}", f"sweep value {value!r} is not in {rng}")
    changes: dict[str, Any] = {PARAMS[param]: v}
    att = dataclasses.replace(sc.attack, **changes)
    if att.dependent and att.alpha_bar + att.beta_bar > 1.0:
        raise scn.ScenarioError(f"attack.{PARAMS[param]}", f"dependent attacks need alpha_bar + beta_bar <= 1 "
                                                           f"(sweep value {value!r})")
    if att.generator == "constant" and att.constant is not None and np.linalg.norm(att.constant) > att.bound:
        raise scn.ScenarioError("attack.gamma", f"sweep value {value!r} is below the constant x_a's norm")
    return dataclasses.replace(sc, attack=att)


def design_psi(sc: scn.Scenario) -> dict[str, Any]:
    """psi for the scenario's attack rates (rsw_core.psi, with Theorem 2 as fallback), as the gallery's dict."""
    b = applicable_bound(sc, theorem2_fallback=True)
    out: dict[str, Any] = {"psi": b.psi, "theorem": b.theorem, "eps": b.eps, "tau_d_star": b.tau_d_star,
                           "reason": b.source}
    if b.K is not None:
        out["K"] = b.K
    return out


def attack_sweep(sc: scn.Scenario, param: str, values: Sequence[float], runs: int = SWEEP_RUNS,
                 steps: int | None = None, with_psi: bool = True) -> dict[str, Any]:
    """E||x(k)||^2 (reference simulator, `runs` runs) and the designed psi for each value of one attack parameter.

    Returns lists aligned with `values`: ms_x (each k = 0..steps), psi (None when no LMI is feasible),
    theorem ("1", "2" or None), reason, tau_d_star, dwell_ok (switching.dwell >= tau_d*, the guarantee's
    premise), final_ms_x and tail_ms_x (mean over the last quarter).
    """
    if runs < 1:
        raise scn.ScenarioError("runs", f"must be >= 1, got {runs}")
    n = sc.steps if steps is None else int(steps)
    if n < 1:
        raise scn.ScenarioError("steps", f"must be >= 1, got {steps}")
    vals = [float(v) for v in values]
    if not vals:
        raise scn.ScenarioError("values", "needs at least one value")
    res: dict[str, Any] = {
        "scenario": sc.name, "param": param, "field": f"attack.{PARAMS.get(param, param)}", "values": vals,
        "runs": runs, "steps": n, "seed": sc.seed, "sample_time": sc.sample_time, "dwell": sc.switching.dwell,
        "attack": {"alpha_bar": sc.attack.alpha_bar, "beta_bar": sc.attack.beta_bar, "gamma": sc.attack.gamma,
                   "bound_form": sc.attack.bound_form, "generator": sc.attack.generator},
        "with_psi": with_psi, "ms_x": [], "final_ms_x": [], "tail_ms_x": [], "psi": [], "theorem": [],
        "reason": [], "tau_d_star": [], "dwell_ok": [], "seconds": 0.0,
    }
    t0 = time.perf_counter()
    for v in vals:
        s = with_attack(sc, param, v)
        ms = simulate(s, runs=runs, steps=n).ms_x
        res["ms_x"].append(ms.tolist())
        res["final_ms_x"].append(float(ms[-1]))
        res["tail_ms_x"].append(float(ms[len(ms) - max(1, len(ms) // 4):].mean()))
        d = design_psi(s) if with_psi else {"psi": None, "theorem": None, "tau_d_star": None,
                                            "reason": "psi not computed (with_psi=False)"}
        res["psi"].append(d["psi"])
        res["theorem"].append(d["theorem"])
        res["reason"].append(d["reason"])
        res["tau_d_star"].append(d["tau_d_star"])
        tds = d["tau_d_star"]
        res["dwell_ok"].append(None if tds is None else bool(sc.switching.dwell >= float(tds)))
    res["seconds"] = round(time.perf_counter() - t0, 3)
    return res


def _fmt(v: float) -> str:
    return f"{v:g}"


def plot_attack_sweep(result: dict[str, Any], path: str | Path) -> Path:
    """Four panels (one per value; fewer values, fewer panels): E||x(k)||^2 with psi as a red line."""

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    vals = result["values"]
    param = result["param"]
    sym = SYMBOLS.get(param, param)
    dt = float(result["sample_time"])
    nv = len(vals)
    ncols = 1 if nv == 1 else 2
    nrows = math.ceil(nv / ncols)
    # Shared y range: from the smallest value worth showing to the largest of data and psi.
    ms_all = [np.asarray(m, dtype=float) for m in result["ms_x"]]
    top = max([float(np.nanmax(m)) for m in ms_all] + [p for p in result["psi"] if p is not None])
    pos = np.concatenate([m[m > 0] for m in ms_all] + [np.array([p for p in result["psi"] if p])])
    floor = max(float(pos.min()) if pos.size else top * 1e-6, top * 1e-8)  # E||x||^2 -> 0 would span 50 decades
    plt = _plt()
    with plt.rc_context(STYLE):
        fig, axes = plt.subplots(nrows, ncols, figsize=(11.0 if ncols == 2 else 6.5, 2.9 * nrows + 1.3),
                                 sharex=True, sharey=True, squeeze=False)
        for i, ax in enumerate(axes.flat):
            if i >= nv:
                ax.set_visible(False)
                continue
            ms = ms_all[i]
            t = np.arange(len(ms)) * dt
            ax.plot(t, np.where(ms > 0, ms, np.nan), color=C_MS, label=rf"$E\|x(k)\|^2$ ({result['runs']} runs)")
            psi, thm = result["psi"][i], result["theorem"][i]
            ok = result["dwell_ok"][i]
            extra = ("" if ok in (None, True) else r", dwell $<\tau_d^*$!") + (", other K" if thm == "2" else "")
            if psi is not None and psi >= floor / 2:
                ax.axhline(psi, color=C_PSI, linewidth=1.6, label=rf"$\psi$ = {psi:.3g} (Thm {thm}{extra})")
            elif psi is not None:
                ax.plot([], [], color=C_PSI, label=rf"$\psi$ = {psi:.2g} (Thm {thm}{extra}), below the axis")
            else:
                short = ("not computed" if not result.get("with_psi", True) else "no feasible LMI")
                ax.plot([], [], " ", label=rf"no $\psi$: {short}")
            ax.set_yscale("log")
            ax.set_ylim(floor / 2, top * 3)
            ax.set_title(f"{sym} = {_fmt(vals[i])}   (final $E\\|x\\|^2$ = {ms[-1]:.2g})")
            ax.legend(loc="best", framealpha=0.92)
            if i % ncols == 0:
                ax.set_ylabel(r"$E\|x(k)\|^2$")
            if i // ncols == nrows - 1 or i + ncols >= nv:
                ax.set_xlabel(f"time t = k·T  [s]   (T = {dt:g} s)")
                ax.xaxis.set_tick_params(labelbottom=True)
        att = result["attack"]
        fixed = ", ".join(f"{SYMBOLS[p]} = {_fmt(att[PARAMS[p]])}" for p in PARAMS if p != param)
        fig.suptitle(f"{result['scenario']}: $E\\|x(k)\\|^2$ against the {WORDS.get(param, param)} {sym}\n"
                     f"({fixed}; seed {result['seed']}, {result['runs']} runs x {result['steps']} steps, "
                     f"reference simulator)", fontsize=12)
        note = PSI_NOTE if result.get("with_psi", True) else ""
        if result.get("with_psi", True) and all(p is None for p in result["psi"]):
            note = ("No psi: neither Theorem 1 (the scenario's gains) nor Theorem 2 is feasible at any of these "
                    "values; the sweep shows the simulated behaviour only.")
        if note:
            fig.text(0.5, 0.005, note, ha="center", va="bottom", fontsize=9, color="0.25", wrap=True)
            fig.get_layout_engine().set(rect=(0, 0.04, 1, 0.96))
        fig.savefig(path, dpi=DPI)
        plt.close(fig)
    return path


# ---------------------------------------------------------------- the gallery


def _cmd(args: str) -> str:
    return f"`{args}`"


def make_gallery(outdir: str | Path = DEFAULT_OUT, quiet: bool = False) -> list[Path]:
    """Regenerate every gallery figure into outdir and write its README.md index.

    A relative outdir is taken from the checkout root ($RSW_ROOT, else the working directory).
    """
    from rsw_analysis.montecarlo import simulate_aggregate
    from rsw_bringup import launcher
    from rsw_tools.plots import plot_mc, plot_run

    out = Path(outdir) if Path(outdir).is_absolute() else _root() / outdir
    out.mkdir(parents=True, exist_ok=True)
    t_start = time.perf_counter()
    default = Path(outdir) == Path(DEFAULT_OUT)
    regen = "scripts/rsw gallery" if default else f"scripts/rsw gallery --out {outdir}"
    entries: list[tuple[str, str, str]] = []  # (file, what it shows, command)
    paths: list[Path] = []

    def log(msg: str) -> None:
        if not quiet:
            print(f"[{time.perf_counter() - t_start:6.1f} s] {msg}", file=sys.stderr, flush=True)

    scs = {name: scn.load(name) for name in ("example1", "example3")}
    psis = {name: design_psi(sc) for name, sc in scs.items()}

    with tempfile.TemporaryDirectory(prefix="rsw-gallery-") as tmp:
        tmpd = Path(tmp)
        # 1. single runs through the node graph (in-process layout), plotted from the recorded file
        for name, sc in scs.items():
            mcap = tmpd / f"{name}-run.mcap"
            log(f"{name}: one run through the node graph ({sc.steps} steps, in-process)")
            launcher.run(sc, mcap, layout="in-process")
            figs = plot_run(mcap, out)
            paths += figs
            what = {"modes": "switching signal sigma(k), controller mode sigma_bar(k) (asynchronous steps shaded) "
                             "and the deception / DoS steps",
                    "norm": "||x(k)|| of this one run (log axis); no psi drawn: psi bounds the mean square "
                            "E||xtilde||^2 over runs, not one run's norm (see the mc- figures)",
                    "states": "the state trajectories x_i(k)",
                    "monitor": "the controller's online attack monitor: cumulative and windowed estimates of the "
                               "DoS and deception rates with 95% Wilson intervals, against the design rates "
                               "(alarms, if any, marked)"}
            for f in figs:
                kind = f.stem.rsplit("-", 1)[-1]
                entries.append((f.name, f"{name}, seed {sc.seed}, one run of {sc.steps} steps through the ROS 2 "
                                        f"node graph (in-process layout), recorded to MCAP and plotted from the "
                                        f"file: {what.get(kind, kind)}. Time axis k*T, T = {sc.sample_time:g} s.",
                                _cmd(f"rsw run {name} --in-process --out {name}-run.mcap && "
                                     f"rsw plot {name}-run.mcap")))
        # 2. Monte Carlo (reference simulator) against psi
        for name, sc in scs.items():
            log(f"{name}: Monte Carlo, {MC_RUNS} simulator runs")
            agg = simulate_aggregate(sc, MC_RUNS)
            d = psis[name]
            agg["psi"] = d["psi"]
            sub = tmpd / f"mc-{name}"
            src = plot_mc(agg, sub)[0]
            dst = out / f"mc-{name}.png"
            shutil.copyfile(src, dst)
            paths.append(dst)
            if d["psi"] is not None:
                pnote = (f"psi = {d['psi']:.4g} from {d['reason']} (labelled 'stated bound' by plot_mc); psi bounds "
                         f"E||xtilde||^2 of the augmented state, so on the E||x||^2 panel it is an upper bound "
                         f"that need not be tight, and on the ||chi|| panel it is only a reference line "
                         f"(different quantity)")
            else:
                pnote = f"no psi: {d['reason']}"
            entries.append((dst.name, f"{name}: E||x(k)||^2 and ||chi(k)|| over {MC_RUNS} runs of the reference "
                                      f"simulator (seed {sc.seed}, {sc.steps} steps); {pnote}. x axis is the step k "
                                      f"(t = k*T, T = {sc.sample_time:g} s).",
                            _cmd(f"rsw mc {name} --runs {MC_RUNS} --simulate-only") + " (draws psi only if the "
                            "scenario states it) or " + _cmd(regen)))
    # 3. attack sweeps
    for name, sc in scs.items():
        feasible_here = psis[name]["psi"] is not None
        for param, values in SWEEPS.items():
            log(f"{name}: sweep {param} over {list(values)}")
            res = attack_sweep(sc, param, values, runs=SWEEP_RUNS, steps=sc.steps, with_psi=True)
            dst = plot_attack_sweep(res, out / f"sweep-{name}-{param}.png")
            paths.append(dst)
            ps = ", ".join("-" if p is None else f"{p:.3g}" for p in res["psi"])
            thms = sorted({t for t in res["theorem"] if t})
            if any(p is not None for p in res["psi"]):
                pn = (f"psi per value (Theorem {'/'.join(thms)}): {ps}; psi bounds E||xtilde||^2 of the augmented "
                      f"state, drawn against E||x||^2")
                bad = [_fmt(v) for v, ok in zip(res["values"], res["dwell_ok"], strict=True) if ok is False]
                if bad:
                    pn += f"; at {', '.join(bad)} the dwell {sc.switching.dwell} is below tau_d*, so the guarantee's "\
                          f"premise fails there"
            else:
                pn = "no psi at any value (" + res["reason"][0] + ")"
                if not feasible_here:
                    pn += "; swept anyway to show the simulated behaviour"
            entries.append((dst.name, f"{name}: E||x(k)||^2 over {SWEEP_RUNS} simulator runs x {sc.steps} steps for "
                                      f"{PARAMS[param]} in {list(values)}, the other attack parameters at the "
                                      f"scenario's values (the paper's Figs. 3-5); {pn}.",
                            _cmd(f"python -c \"from rsw_tools import gallery as g; from rsw_core import scenario "
                                 f"as s; g.plot_attack_sweep(g.attack_sweep(s.load('{name}'), '{param}', "
                                 f"{list(values)}, runs={SWEEP_RUNS}), 'sweep-{name}-{param}.png')\"")))
    secs = time.perf_counter() - t_start
    _write_index(out, entries, regen, secs, psis)
    log(f"done: {len(paths)} figures and README.md in {out} ({secs:.1f} s)")
    return paths


def _cell(text: str) -> str:
    """A Markdown table cell: pipes escaped (GitHub also unescapes them inside code spans)."""
    return text.replace("|", "\\|")


def _write_index(out: Path, entries: list[tuple[str, str, str]], regen: str, secs: float,
                 psis: dict[str, dict[str, Any]]) -> None:
    mine = {e[0] for e in entries}
    others = sorted(p.name for p in out.glob("*.png") if p.name not in mine)
    lines = [
        "# Figure gallery",
        "",
        f"Regenerated as a whole by `{regen}` (also `rsw gallery`), in {secs:.0f} s on the machine that last ran",
        "it. Each entry below also names the narrower command that makes the same figure. Single runs go through",
        "the ROS 2 node graph (in-process layout) and are plotted from their MCAP file; Monte Carlo and sweeps",
        "use the reference simulator, whose run r equals graph run r exactly.",
        "",
        "psi comes from the LMIs (`rsw_core.lmi.theorem1` with the scenario's gains, else `theorem2`). It bounds",
        "the asymptotic E||xtilde(k)||^2 of the augmented state xtilde = [x(k); xbar(k-1)], not E||x(k)||^2,",
        "so wherever it is drawn against E||x(k)||^2 it is an upper bound that need not be tight.",
        "",
    ]
    for name, d in psis.items():
        said = f"psi = {d['psi']:.4g} ({d['reason']})." if d["psi"] is not None else f"no psi: {d['reason']}."
        lines.append(f"- {name} at its own attack parameters: {said}")
    lines += ["", "| figure | what it shows | command |", "| --- | --- | --- |"]
    for f, what, cmd in entries:
        lines.append(f"| [{f}]({f}) | {_cell(what)} | {_cell(cmd)} |")
    if others:
        lines += ["", "Other figures in this folder, not made by the gallery (left untouched; `beyond-*` come from "
                  "`scripts/rsw beyond`, see ../BEYOND.md, `compare-*` from `scripts/rsw compare SCENARIO --plot`, "
                  "`moments-*` from `python -m rsw_tools.moments_doc`, see ../MOMENTS.md): "
                  + ", ".join(f"[{o}]({o})" for o in others) + "."]
    (out / "README.md").write_text("\n".join(lines) + "\n")
