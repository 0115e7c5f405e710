"""`rsw gallery`, `rsw beyond`, `rsw detection`: regenerate docs/figures, docs/BEYOND.md and docs/DETECTION.md.

The generators themselves live in rsw_tools (gallery, beyond); this module only parses flags and
reports. `python -m rsw_cli.docs_cli [--out DIR]` regenerates the gallery.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path
from typing import Any

from rsw_cli.errors import EXIT_FAIL, EXIT_OK, UsageError
from rsw_tools import beyond, detection_doc, gallery
from rsw_tools.plots import plot_stress


def checkout_root() -> Path:
    """The checkout the command runs in (scripts/env.sh sets RSW_ROOT), for default output paths."""
    return Path(os.environ.get("RSW_ROOT", Path.cwd()))


def cmd_gallery(args: argparse.Namespace) -> int:
    from rsw_bringup import launcher

    try:
        paths = gallery.make_gallery(args.out or gallery.DEFAULT_OUT, quiet=args.quiet)
    except launcher.RunError as exc:
        print(f"rsw gallery: a graph run failed: {exc}", file=sys.stderr)
        return EXIT_FAIL
    for p in paths:
        print(p)
    return EXIT_OK


def add_gallery_parser(sub: Any) -> None:
    """Register `gallery` on an argparse subparsers object."""
    g = sub.add_parser("gallery", help="regenerate the figure gallery (docs/figures) and its README index",
                       description="Example 1 and 3 single runs through the node graph, Monte Carlo against psi, "
                       "and E||x||^2 against alpha_bar, beta_bar and gamma (the paper's Figs. 3-5).")
    g.add_argument("--out", help="output directory (default: docs/figures in the checkout)")
    g.add_argument("--quiet", action="store_true", help="no progress lines on stderr")
    g.set_defaults(func=cmd_gallery)


def cmd_beyond(args: argparse.Namespace) -> int:
    if args.runs < 1 or args.steps < 400:
        raise UsageError("--runs/--steps", "need --runs >= 1 and --steps >= 400 (the replay starts at k = 300)")
    root = checkout_root()
    md = Path(args.out) if args.out else root / "docs" / "BEYOND.md"
    figdir = Path(args.figures) if args.figures else md.parent / "figures"
    figdir.mkdir(parents=True, exist_ok=True)
    md.parent.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    d = beyond.study(args.runs, args.steps, log=sys.stderr)
    rel = os.path.relpath(figdir, md.parent)
    text = beyond.render(d, figdir, rel)
    tmp = md.with_suffix(".md.tmp")
    tmp.write_text(text)
    tmp.replace(md)
    plot_stress(d["ex3_replay"][0], figdir / "beyond-ex3-replay-stress.png")
    print(f"wrote {md} and {len(list(figdir.glob('beyond-*.png')))} figures in {figdir} "
          f"({time.perf_counter() - t0:.0f} s)")
    return 0


def add_beyond_parser(sub: Any) -> None:
    """Register `beyond` on an argparse subparsers object."""
    b = sub.add_parser("beyond", help="regenerate docs/BEYOND.md (the controllers under attacks beyond the paper)",
                       description="Runs every case of docs/BEYOND.md with rsw stress and writes the document and "
                       "its figures.")
    b.add_argument("--runs", type=int, default=beyond.DEFAULT_RUNS,
                   help="simulator runs per case (default %(default)s)")
    b.add_argument("--steps", type=int, default=beyond.DEFAULT_STEPS,
                   help="steps per run, >= 400 (default %(default)s)")
    b.add_argument("--out", help="markdown path (default docs/BEYOND.md in the checkout)")
    b.add_argument("--figures", help="figure folder (default: figures/ beside --out)")
    b.set_defaults(func=cmd_beyond)


def cmd_detection(args: argparse.Namespace) -> int:
    if args.runs < 2:
        raise UsageError("--runs", f"must be >= 2, got {args.runs}")
    if not 0.0 < args.fa_rate < 0.5:
        raise UsageError("--fa-rate", f"must be in (0, 0.5), got {args.fa_rate}")
    root = checkout_root()
    md = Path(args.out) if args.out else root / "docs" / "DETECTION.md"
    figdir = Path(args.figures) if args.figures else md.parent / "figures"
    figdir.mkdir(parents=True, exist_ok=True)
    md.parent.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    d = detection_doc.study(args.runs, args.fa_rate, log=sys.stderr)
    paths = detection_doc.figures(d, figdir)
    text = detection_doc.render(d, figdir, os.path.relpath(figdir, md.parent))
    tmp = md.with_suffix(".md.tmp")
    tmp.write_text(text)
    tmp.replace(md)
    print(f"wrote {md} and {len(paths)} figures in {figdir} ({time.perf_counter() - t0:.0f} s)")
    return 0


def add_detection_parser(sub: Any) -> None:
    """Register `detection` on an argparse subparsers object."""
    b = sub.add_parser("detection", help="regenerate docs/DETECTION.md (chi2, windowed chi2, CUSUM side by side)",
                       description="Runs rsw detect for the three detectors on example3-noisy under bounded "
                       "deception, stealthy deception, replay and bursty DoS at one matched false-alarm rate, and "
                       "writes the document and its ROC figures.")
    b.add_argument("--runs", type=int, default=detection_doc.DEFAULT_RUNS,
                   help="simulator runs per detector and attack (default %(default)s)")
    b.add_argument("--fa-rate", type=float, default=detection_doc.DEFAULT_FA_RATE,
                   help="matched target false alarms per step (default %(default)s)")
    b.add_argument("--out", help="markdown path (default docs/DETECTION.md in the checkout)")
    b.add_argument("--figures", help="figure folder (default: figures/ beside --out)")
    b.set_defaults(func=cmd_detection)


def add_parsers(sub: Any) -> None:
    """Register gallery, beyond and detection."""
    add_gallery_parser(sub)
    add_beyond_parser(sub)
    add_detection_parser(sub)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="rsw")
    add_gallery_parser(parser.add_subparsers(dest="command", required=True))
    args = parser.parse_args(["gallery", *(sys.argv[1:] if argv is None else argv)])
    from rsw_cli.cli import dispatch

    return dispatch("gallery", args)


if __name__ == "__main__":
    sys.exit(main())
