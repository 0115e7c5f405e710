"""The reproduction report's copy of the paper (rsw_tools.reproduce.PAPER_*) against the paper's own text,
and the Theorem 2 design written by `rsw design --write`."""

from __future__ import annotations

import os
import re
from pathlib import Path

import numpy as np
import pytest

from rsw_cli import design_cli
from rsw_core import bounds, lmi, scenario
from rsw_tools import reproduce

# The paper lives beside the checkout (../shared/paper), not in the repository; RSW_PAPER overrides.
PAPER = Path(os.environ.get("RSW_PAPER", Path(__file__).resolve().parents[2].parent / "shared" / "paper"
                            / "resilient_switched_control.tex"))


@pytest.fixture(scope="module")
def tex() -> str:
    if not PAPER.exists():
        # Only the cross-check of reproduce.py's copied numbers against the .tex needs it; the
        # report generator and the design tests below run without it.
        pytest.skip(f"the paper's .tex is not at {PAPER}: the paper is not distributed with the repository, so this "
                    f"check of reproduce.py's copied numbers against it needs RSW_PAPER (the reproduction runs anyway)")
    return PAPER.read_text()


def _table_rows(tex: str, label: str) -> dict[str, list[float]]:
    """Parse one of the paper's tables (rows '$\\overline{x}$&...', '$\\psi$&...', '$\\ell$&...')."""
    body = tex[tex.index(f"\\label{{{label}}}"):]
    body = body[:body.index("\\end{tabular}")]
    out: dict[str, list[float]] = {"param": [], "psi": [], "ell": []}
    for line in body.splitlines():
        line = line.strip().rstrip("\\").strip()
        if "&" not in line:
            continue
        head, *cells = line.split("&")
        key = "psi" if "psi" in head else "ell" if "ell" in head else "param"
        out[key] += [float(c.replace(" ", "")) for c in cells if c.strip()]
    return out


@pytest.mark.parametrize("param", ["alpha", "beta", "gamma"])
def test_table_data_matches_paper(tex: str, param: str) -> None:
    data = reproduce.PAPER_TABLES[param]
    got = _table_rows(tex, data["label"])
    assert got["param"] == data["values"]
    assert got["psi"] == data["psi"]
    assert got["ell"] == data["ell"]


def _section(tex: str, name: str) -> str:
    start = tex.index(f"\\subsection{{{name}}}")
    nxt = tex.find("\\subsection{", start + 1)
    return tex[start:nxt if nxt > 0 else None]


def _numbers(text: str) -> list[float]:
    return [float(x) for x in re.findall(r"-?\d+\.\d+", text)]


def test_example_data_matches_paper(tex: str) -> None:
    ex1, ex2, ex3 = (_numbers(_section(tex, f"Example {i}")) for i in (1, 2, 3))
    p1 = reproduce.PAPER_EX1
    for val in [*np.ravel(p1["K"]).tolist(), p1["eps"], p1["tau_d_star"]]:
        assert val in ex1
    for key in ("A", "B", "K"):
        for val in np.ravel(reproduce.PAPER_EX2[key]).tolist():
            assert val in ex2, (key, val)
    for val in (np.ravel(reproduce.PAPER_EX3["K"]).tolist() + np.ravel(reproduce.PAPER_EX3_MIXED["K"]).tolist()
                + [reproduce.PAPER_EX3["eps"], reproduce.PAPER_EX3["tau_d_star"]]):
        assert val in ex3
    # the built-in scenarios carry the paper's A, B and (time-dependent) K
    for name, nums, K in (("example1", ex1, reproduce.PAPER_EX1["K"]), ("example3", ex3, reproduce.PAPER_EX3["K"])):
        sc = scenario.load(name)
        assert all(v in nums for v in np.ravel(sc.A).tolist() + np.ravel(sc.B).tolist())
        assert np.array_equal(sc.K, np.asarray(K))


def test_example2_scenario_and_live_figures() -> None:
    sc = reproduce.example2()
    assert np.array_equal(sc.K, np.asarray(reproduce.PAPER_EX2["K"]))
    p3 = reproduce.PAPER_EX3
    assert bounds.tau_d_star(p3["mu"], p3["beta"], p3["rho_s"], p3["rho_u"]) == pytest.approx(p3["tau_d_star"],
                                                                                               abs=5e-5)


def test_design_write_gains_are_schur(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "designed.yaml"
    rc = design_cli.main(["design", "example3", "--theorem", "2", "--write", str(out)])
    capsys.readouterr()
    assert rc == design_cli.EXIT_OK
    sc = scenario.load(str(out))
    assert not np.array_equal(sc.K, scenario.load("example3").K)  # the designed gains, not the published ones
    assert max(lmi.spectral_radii(sc.A, sc.B, sc.K)) < 1.0
    assert sc.switching.dwell >= sc.stated["tau_d_star"]


def test_bench_table_without_the_loop_suite_has_no_loop_header() -> None:
    """`rsw bench --only lmi` prints the LMI rows, not the loop table's header (issue 20)."""
    from rsw_bench.bench import _table

    out = {"suites": ["lmi"], "machine": {"nproc": 2, "python": "3.11", "platform": "Linux"}, "errors": [],
           "lmi_seconds": {"example3_thm1": {"compile_s": 0.2, "solve_s": 0.05, "other_s": 0.25, "wall_s": 0.5,
                                             "feasible": True}}}
    text = _table(out)
    assert "steps/s" not in text and "best of" not in text
    assert "LMI example3_thm1" in text and "wall 0.500 s = compile 0.200 + solve 0.050 + other 0.250" in text
