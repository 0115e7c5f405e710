"""The tail every analysis command shares: draw the figure if asked, then print JSON or the report.

`rsw moments`, `rsw stress` and `rsw detect` all take `--plot F.png` and `--json`; one place
decides that the figure is written before anything is printed (so `--json | jq` never sees a
half-written file named), that the report names the figure last, and that JSON names none.
"""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path
from typing import Any, TypeVar

from rsw_cli.errors import EXIT_OK, UsageError

R = TypeVar("R")


def png_path(value: str | None) -> Path | None:
    """The `--plot` flag's file, checked before any work starts."""
    if not value:
        return None
    png = Path(value)
    if png.suffix != ".png":
        raise UsageError("--plot", f"must name a .png file, got '{png}'")
    return png


def emit(res: R, *, as_json: bool, report: Callable[[R], str], png: Path | None = None,
         plot: Callable[[R, Path], object] | None = None,
         public: Callable[[R], Any] = lambda r: r) -> int:
    """Write `png` with `plot` (when given), then print `public(res)` as JSON or `report(res)`."""
    if png is not None and plot is not None:
        png.parent.mkdir(parents=True, exist_ok=True)
        plot(res, png)
    if as_json:
        print(json.dumps(public(res)))
    else:
        print(report(res))
        if png is not None:
            print(f"plot: {png}")
    return EXIT_OK
