"""Speed of the offline tools, in one run: the vectorized simulator against a naive loop, and `rsw inspect`.

What is measured:

- simulator: `rsw_core.simulate.simulate` on example3 for 100 runs x 1000 steps and for
  10,000 runs x 1000 steps, in run-steps per second (runs * steps / wall seconds, the run's own
  attack draws and switching schedule included). Goal: at least 3e6 run-steps/s at the larger size.
  Also per CPU second of this process: on a loaded machine wall time counts the waits for a core.
- simulator with the monitor: simulate + simulate.monitor_run (every monitor field) at 1,000 x 1000.
- monitor step: the controller node's `monitor.step` on one run, us per slot (goal: at most 15 us).
- baseline: the same loop written plainly, one run at a time, one step at a time, with numpy
  1-D arrays and `@` (the naive way), on the same draws; run-steps/s and the simulator's speed-up
  over it. Its final states are checked against the simulator's (to rounding: `@` sums in BLAS order).
- inspect: `rsw_analysis.inspect_run.inspect` on a 100,000-step example3 file recorded through the
  node graph (in-process layout) into a temporary directory. Goal: under 5 s.

Every timed figure is the best of REPEATS (load elsewhere on the machine only slows a repeat down);
all repeats are in the JSON. When the simulator misses its goal, it is profiled (cProfile, one
10,000 x 1000 call) and the top functions by own time are reported. Nothing asserts on time.
"""

from __future__ import annotations

import cProfile
import json
import os
import platform
import pstats
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

from rsw_core import attacks, switching
from rsw_core import scenario as scn
from rsw_core.scenario import Scenario
from rsw_core.simulate import simulate

SCENARIO = "example3"
STEPS = 1000
SIZES = (100, 10_000)
BASELINE_RUNS = 20
INSPECT_STEPS = 100_000
SIM_GOAL = 3e6  # run-steps/s at 10,000 x 1000
MONITOR_RUNS = 1000  # simulate + monitor_run, the simulator with the monitor kept
MONITOR_STEP_SLOTS = 5000
MONITOR_STEP_GOAL_US = 15.0
INSPECT_GOAL_S = 5.0
REPEATS = 2


def naive(sc: Scenario, runs: int, steps: int, seed: int | None = None) -> np.ndarray:
    """The plain loop: one run at a time, one step at a time, 1-D numpy arrays. Returns x(N) per run."""
    s = sc.seed if seed is None else seed
    att = sc.attack
    if att.generator != "ball" or sc.switching.law != "time":
        raise ValueError("the naive baseline implements the ball generator under the time law only")
    bound = att.bound
    out = np.empty((runs, sc.n_x))
    for r in range(runs):
        d = attacks.draw(s, r, steps, sc.n_x)
        sigma = switching.time_schedule(sc.switching, sc.n_modes, steps, s, r)
        x = sc.x0.copy()
        xbar = sc.xbar0.copy()
        sbar = int(sigma[0])
        for k in range(steps):
            u0, u1 = d.uniform[k]
            if att.dependent:
                alpha = u0 < att.alpha_bar
                beta = att.alpha_bar <= u0 < att.alpha_bar + att.beta_bar
            else:
                alpha, beta = u0 < att.alpha_bar, u1 < att.beta_bar
            if not beta:
                if alpha:
                    v = d.direction[k]
                    nv = np.linalg.norm(v)
                    xbar = v / nv * (bound * d.radius[k]) if nv > 0 else np.eye(sc.n_x)[0] * bound * d.radius[k]
                else:
                    xbar = x.copy()
                sbar = int(sigma[k])
            u = sc.K[sbar - 1] @ xbar
            p = int(sigma[k]) - 1
            x = sc.A[p] @ x + sc.B[p] @ u
        out[r] = x
    return out


def _best(fn: Any, repeats: int = REPEATS, cpu: list[float] | None = None) -> tuple[float, list[float], Any]:
    """Best wall seconds of `repeats` calls; with `cpu`, the process CPU seconds of each call go there."""
    secs, last = [], None
    for _ in range(repeats):
        # The previous result is let go first: kept alive, a 10,000 x 1,000 simulation's 0.7 GB made the
        # next call fault in fresh pages, 5.3 s instead of 3.2-3.7 s here (issue 15).
        last = None
        t0, c0 = time.perf_counter(), time.process_time()
        last = fn()
        secs.append(time.perf_counter() - t0)
        if cpu is not None:
            cpu.append(time.process_time() - c0)
    return min(secs), [round(s, 4) for s in secs], last


def monitor_step_bench(slots: int = MONITOR_STEP_SLOTS, repeats: int = 3) -> dict[str, Any]:
    """The controller node's monitor step: `monitor.step` on one run's slots, called as the node calls it.

    Inputs are a simulated example1 run's packets (what the controller saw, its u), given as the node
    gives them (Python bool, lists, int, A and B as nested lists); message building and publishing are
    not included (they are the node's, see the loop suite). us per slot, wall and CPU, best of repeats.
    """
    from rsw_core import monitor
    from rsw_core.simulate import simulate

    sc = scn.load("example1").with_overrides(steps=slots)
    t = simulate(sc, runs=1)
    delivered = (~t.beta[0]).tolist()
    y = np.where(t.alpha[0][:, None], t.x_a[0], t.x[0, :-1]).tolist()
    mode, u = t.sigma[0, :-1].tolist(), t.u[0].tolist()
    spec, A, B = sc.monitor_spec(), sc.A.tolist(), sc.B.tolist()
    args = list(zip(delivered, y, mode, u, strict=True))

    def once() -> None:
        st = monitor.initial(spec, sc.n_x)
        for d, yk, mk, uk in args:
            st, _ = monitor.step(spec, st, A, B, d, yk, mk, uk)

    cpu: list[float] = []
    best, all_s, _ = _best(once, repeats, cpu)
    return {"slots": slots, "us_per_slot": 1e6 * best / slots, "cpu_us_per_slot": 1e6 * min(cpu) / slots,
            "repeats_s": all_s, "goal_us": MONITOR_STEP_GOAL_US}


def _profile(sc: Scenario, runs: int, steps: int, top: int = 12) -> dict[str, Any]:
    prof = cProfile.Profile()
    t0 = time.perf_counter()
    prof.enable()
    simulate(sc, runs=runs, steps=steps)
    prof.disable()
    wall = time.perf_counter() - t0
    st = pstats.Stats(prof)
    rows = []
    total = sum(v[2] for v in st.stats.values())  # type: ignore[attr-defined]
    for (file, line, func), (_cc, nc, tt, ct, _callers) in st.stats.items():  # type: ignore[attr-defined]
        rows.append({"function": f"{Path(file).name}:{line}({func})", "calls": nc, "tottime_s": round(tt, 4),
                     "cumtime_s": round(ct, 4), "share_of_total": round(tt / total, 3) if total else None})
    rows.sort(key=lambda r: -r["tottime_s"])
    return {"runs": runs, "steps": steps, "wall_s_under_profiler": round(wall, 3),
            "profiled_total_s": round(total, 3), "top_by_tottime": rows[:top]}


def sim_bench(sizes: tuple[int, ...] = SIZES, steps: int = STEPS, baseline_runs: int = BASELINE_RUNS,
              inspect_steps: int = INSPECT_STEPS, profile: bool | None = None) -> dict[str, Any]:
    """Measure the simulator, the naive baseline and `rsw inspect` in one run; returns a JSON-able dict.

    profile: True always profiles, False never, None (default) only when the goal is missed.
    """
    from rsw_analysis.inspect_run import inspect
    from rsw_bringup import launcher

    sc = scn.load(SCENARIO)
    out: dict[str, Any] = {
        "scenario": SCENARIO, "steps": steps, "machine": {"python": platform.python_version(),
                                                          "numpy": np.__version__, "cpus": os.cpu_count(),
                                                          "platform": platform.platform()},
        "repeats": REPEATS, "simulator": {}, "goals": {"sim_run_steps_per_s": SIM_GOAL, "inspect_s": INSPECT_GOAL_S},
    }
    simulate(sc, runs=2, steps=10)  # warm-up (imports, first-call costs)
    naive(sc, 1, 10)
    ref_small = None
    for runs in sizes:
        cpu: list[float] = []
        best, all_s, tr = _best(lambda runs=runs: simulate(sc, runs=runs, steps=steps), cpu=cpu)
        # CPU seconds as well: on a loaded machine wall time also counts the waits for a core.
        out["simulator"][str(runs)] = {"runs": runs, "seconds": round(best, 4), "repeats_s": all_s,
                                       "run_steps_per_s": round(runs * steps / best),
                                       "cpu_s": round(min(cpu), 4),
                                       "run_steps_per_cpu_s": round(runs * steps / min(cpu))}
        if ref_small is None:
            ref_small = tr.x[:baseline_runs, -1].copy()
        del tr
    best, all_s, xn = _best(lambda: naive(sc, baseline_runs, steps))
    base_rate = baseline_runs * steps / best
    big = out["simulator"][str(max(sizes))]
    rel = (float(np.max(np.abs(xn - ref_small)) / max(1e-300, float(np.max(np.abs(ref_small)))))
           if ref_small is not None and ref_small.shape == xn.shape else None)
    out["baseline"] = {"what": "one run at a time, per-step Python loop, numpy 1-D arrays and @",
                       "runs": baseline_runs, "seconds": round(best, 4), "repeats_s": all_s,
                       "run_steps_per_s": round(base_rate),
                       "max_rel_diff_x_N_vs_simulator": rel}
    out["speedup_vs_baseline"] = {k: round(v["run_steps_per_s"] / base_rate, 1) for k, v in out["simulator"].items()}
    out["sim_goal_met"] = big["run_steps_per_s"] >= SIM_GOAL
    from rsw_core.simulate import monitor_run

    cpu = []
    best, all_s, _ = _best(lambda: monitor_run(sc, simulate(sc, runs=MONITOR_RUNS, steps=steps)), 1, cpu)
    out["simulator_with_monitor"] = {"runs": MONITOR_RUNS, "steps": steps, "seconds": round(best, 4),
                                     "run_steps_per_s": round(MONITOR_RUNS * steps / best),
                                     "run_steps_per_cpu_s": round(MONITOR_RUNS * steps / cpu[0]),
                                     "what": "simulate + simulate.monitor_run (every monitor field, batched)"}
    if profile or (profile is None and not out["sim_goal_met"]):
        out["profile"] = _profile(sc, max(sizes), steps)

    with tempfile.TemporaryDirectory(prefix="rsw-bench-sim-") as tmp:
        path = Path(tmp) / f"{SCENARIO}-{inspect_steps}.mcap"
        long_sc = sc.with_overrides(steps=inspect_steps)
        t0 = time.perf_counter()
        launcher.run(long_sc, path, layout="in-process")
        rec_s = time.perf_counter() - t0
        best, all_s, summary = _best(lambda: inspect(path))
        out["inspect"] = {"steps": inspect_steps, "file_bytes": path.stat().st_size, "seconds": round(best, 4),
                          "first_read_s": all_s[0], "repeats_s": all_s, "goal_met": best < INSPECT_GOAL_S,
                          "complete": bool(summary["complete"]), "steps_read": summary["steps"],
                          "recording_seconds": round(rec_s, 2)}
    return out


def main(argv: list[str] | None = None) -> int:
    import argparse

    p = argparse.ArgumentParser(prog="rsw bench-sim", description=__doc__.splitlines()[0])
    p.add_argument("--profile", action="store_true", help="profile the simulator even when it meets its goal")
    args = p.parse_args(argv)
    print(json.dumps(sim_bench(profile=True if args.profile else None), indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())


STRESS_RUNS, STRESS_STEPS, STRESS_GOAL_S = 1000, 500, 60.0
STRESS_CASES: dict[str, dict[str, Any]] = {
    "bernoulli": {},
    "gilbert_elliott": {"burst": 10},
    "budgeted": {"window": 20, "max_intervals": 2, "max_steps": 10, "length": 5},
    "replay": {"alpha_bar": 0.0, "record_from": 0, "window": 30, "start": 100},
    "adaptive": {},
}


def stress_bench(name: str = SCENARIO) -> dict[str, Any]:
    """`rsw stress` at 1,000 runs x 500 steps per attack model: wall seconds with and without the monitor."""
    from rsw_core import stress

    sc = scn.load(name)
    out: dict[str, Any] = {"scenario": name, "runs": STRESS_RUNS, "steps": STRESS_STEPS, "goal_s": STRESS_GOAL_S}
    for model, params in STRESS_CASES.items():
        row = {}
        for label, mon in (("with_monitor_s", True), ("without_monitor_s", False)):
            t0 = time.perf_counter()
            stress.stress(sc, model, params, runs=STRESS_RUNS, steps=STRESS_STEPS, with_monitor=mon)
            row[label] = round(time.perf_counter() - t0, 3)
        row["meets_goal"] = row["with_monitor_s"] <= STRESS_GOAL_S
        out[model] = row
    return out


MOMENTS_STEPS, MOMENTS_REPEATS = 10_000, 5
MOMENTS_CURVE_GOAL_S, MOMENTS_STEADY_GOAL_S = 0.1, 0.01


def moments_bench(name: str = SCENARIO, steps: int = MOMENTS_STEPS, repeats: int = MOMENTS_REPEATS) -> dict[str, Any]:
    """Exact moments (rsw_core.moments): wall seconds of `steps` steps and of the periodic steady state.

    Each figure includes building the jump system from the scenario and is the best of `repeats`. For
    scale, the same scenario under random dwell (dwell..2 dwell) and under a Gilbert-Elliott channel.
    """
    from rsw_core import moments

    sc = scn.load(name)
    out: dict[str, Any] = {"scenario": name, "steps": steps, "repeats": repeats,
                           "curve_goal_s": MOMENTS_CURVE_GOAL_S, "steady_goal_s": MOMENTS_STEADY_GOAL_S}
    best, all_s, cv = _best(lambda: moments.curves(sc, steps), repeats)
    out.update(curve_s=round(best, 5), curve_repeats_s=all_s, unknowns=moments.build(sc).size,
               final_ms_xtilde=float(cv.ms_xtilde[-1]))
    best, all_s, ss = _best(lambda: moments.steady_state(sc), repeats)
    out.update(steady_s=round(best, 5), steady_repeats_s=all_s, period=ss.period,
               sup_ms_xtilde=ss.sup_ms_xtilde, ms_radius=ss.ms_radius)
    out["curve_meets_goal"] = out["curve_s"] <= MOMENTS_CURVE_GOAL_S
    out["steady_meets_goal"] = out["steady_s"] <= MOMENTS_STEADY_GOAL_S
    data = sc.to_dict()
    data["switching"].update(kind="random", dwell_max=2 * sc.switching.dwell)
    variants = {"random_dwell": scn.from_dict(data)}
    data = sc.to_dict()
    data["attack"]["dos"] = {"model": "gilbert_elliott", "burst": 4.0}
    variants["gilbert_elliott"] = scn.from_dict(data)
    for label, vsc in variants.items():
        c_best, _, _ = _best(lambda vsc=vsc: moments.curves(vsc, steps), 2)
        s_best, _, _ = _best(lambda vsc=vsc: moments.steady_state(vsc), 2)
        out[label] = {"unknowns": moments.build(vsc).size, "curve_s": round(c_best, 4), "steady_s": round(s_best, 4)}
    return out
