"""`rsw detect`: chi-square, windowed chi-square and CUSUM at matched false-alarm rates (simulator, no ROS)."""

from __future__ import annotations

import argparse
import math
from pathlib import Path
from typing import Any

from rsw_cli.emit import emit, png_path
from rsw_cli.errors import UsageError
from rsw_core import detect, detection
from rsw_core import scenario as scn
from rsw_tools.figures import fmt_value as _fmt


def _plot_roc(res: dict[str, Any], png: Path) -> None:
    from rsw_tools.plots import plot_roc  # matplotlib only when a figure is asked for

    plot_roc(res, png)


def report(res: dict[str, Any]) -> str:
    lo, hi = res["false_alarm_interval_95"]
    wlo, whi = res["false_alarm_interval_95_with_calibration"]
    lines = [f"{res['scenario']}: {res['detector']} (threshold {res['threshold']:.6g}), {res['runs']} runs x "
             f"{res['steps']} steps, seed {res['seed']}; replay and stealthy start at k = {res['onset_step']}",
             f"  false alarms per step: {_fmt(res['false_alarm_rate'])} over {res['false_alarm_runs']} attack-free "
             f"runs (95% {_fmt(lo)}..{_fmt(hi)}; with the calibration's error {_fmt(wlo)}..{_fmt(whi)}), target "
             f"{_fmt(res['target_false_alarm_rate'])}; ARL0 {_fmt(res['arl0'])} (target {_fmt(res['target_arl0'])})",
             f"  calibration: {res['calibration']['method']} ({res['calibration']['runs']} attack-free runs)",
             f"  {'attack':16} {'P_D':>7} {'chance':>7} {'mean delay':>11} {'worst':>6} {'E||x||^2':>11} "
             f"{'floor':>11} {'x floor':>8}"]
    for name, a in res["attacks"].items():
        lines.append(f"  {name:16} {_fmt(a['detection_probability']):>7} {_fmt(a['chance_detection_probability']):>7} "
                     f"{_fmt(a['mean_delay_steps']):>11} {_fmt(a['worst_delay_steps']):>6} "
                     f"{_fmt(a['ms_x_after_onset']):>11} {_fmt(a['noise_floor_ms_x']):>11} "
                     f"{_fmt(a['damage_ratio']):>8}")
    for name, a in res["attacks"].items():
        lines.append(f"  verdict {name}: {detection.verdict(name, a)}")
    return "\n".join(lines)


def cmd_detect(args: argparse.Namespace) -> int:
    sc = scn.load(args.scenario)
    if args.seed is not None:
        sc = sc.with_overrides(seed=args.seed)
    if args.runs < 2:
        raise UsageError("--runs", f"must be >= 2 (the false-alarm interval is over runs), got {args.runs}")
    if args.steps is not None and args.steps < 20:
        raise UsageError("--steps", f"must be >= 20, got {args.steps}")
    if args.fa_rate is not None and args.arl0 is not None:
        raise UsageError("--fa-rate/--arl0", "give one target: a per-step false-alarm rate or an ARL0, not both")
    if args.fa_rate is not None and not (0.0 < args.fa_rate < 0.5):
        raise UsageError("--fa-rate", f"must be in (0, 0.5), got {args.fa_rate}")
    if args.arl0 is not None and not (2.0 < args.arl0 < 1e6 and math.isfinite(args.arl0)):
        raise UsageError("--arl0", f"must be in (2, 1e6) steps, got {args.arl0}")
    if args.window < 1:
        raise UsageError("--window", f"must be >= 1, got {args.window}")
    if args.bias is not None and not args.bias > 0:
        raise UsageError("--bias", f"must be > 0, got {args.bias}")
    png = png_path(args.plot)
    if sc.noise.process is None and sc.noise.measurement is None:
        raise UsageError("SCENARIO", f"scenario '{sc.name}' has no noise block: a residual detector on the paper's "
                                     f"noise-free loop is the exact test of the online monitor; use a scenario with "
                                     f"noise, e.g. example3-noisy")
    attacks = tuple(dict.fromkeys(args.attack)) if args.attack else detection.DEFAULT_ATTACKS
    res = detection.study(sc, args.detector, fa_rate=args.fa_rate, arl0=args.arl0, attacks=attacks,
                          runs=args.runs, steps=args.steps, window=args.window, bias=args.bias, onset=args.onset)
    return emit(res, as_json=args.json, report=report, png=png, plot=_plot_roc)


def add_parser(sub: Any) -> None:
    s = sub.add_parser("detect", help="chi2, windowed chi2 and CUSUM detectors: detection delay against false alarms",
                       description="Monte Carlo in the reference simulator (no ROS) of a residual detector on a noisy "
                       "scenario: the threshold is calibrated for a target false-alarm rate per step (--fa-rate) or "
                       "mean time to a false alarm (--arl0), the false-alarm rate is measured on attack-free runs, and "
                       "each --attack gives the detection probability, the mean and worst delay, the chance of an "
                       "alarm without it, E||x||^2 against the noise floor, and an ROC over a threshold sweep. "
                       "See docs/DETECTION.md.")
    s.add_argument("scenario", help="built-in name or scenario YAML with a noise block (e.g. example3-noisy)")
    s.add_argument("--detector", required=True, choices=detect.DETECTORS, help="the test on the residual")
    s.add_argument("--fa-rate", type=float, help=f"target false alarms per step (default "
                   f"{detection.DEFAULT_FA_RATE}; CUSUM: ARL0 = 1 / rate)")
    s.add_argument("--arl0", type=float, help="target mean steps to a false alarm (chi2 tests: rate = 1 / ARL0)")
    s.add_argument("--attack", action="append", choices=detection.ATTACKS, metavar="MODEL",
                   help=f"attack to try, repeatable ({', '.join(detection.ATTACKS)}; default: "
                   f"{' '.join(detection.DEFAULT_ATTACKS)})")
    s.add_argument("--runs", type=int, default=200, help="simulator runs per attack (default %(default)s)")
    s.add_argument("--steps", type=int, help="override the scenario's steps")
    s.add_argument("--seed", type=int, help="override the scenario's seed")
    s.add_argument("--onset", type=int, help="first step of the stealthy and replay attacks (default: steps / 2)")
    s.add_argument("--window", type=int, default=detect.DEFAULT_WINDOW,
                   help="window_chi2: window in tests (default %(default)s)")
    s.add_argument("--bias", type=float, help="cusum: drift b (default n_x + sqrt(2 n_x))")
    s.add_argument("--plot", help="write the ROC figure here (.png)")
    s.add_argument("--json", action="store_true", help="print one JSON object")
    s.set_defaults(func=cmd_detect)
