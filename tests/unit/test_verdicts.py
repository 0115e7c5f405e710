"""The docs' verdict sentences (rsw_tools.verdicts) follow the numbers: change a parameter, the sentence changes."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from conftest import scenario_with

from rsw_core import lmi, scenario
from rsw_tools import reproduce, verdicts


def test_k_readings_sentence_follows_the_system() -> None:
    ex1 = verdicts.example1_readings(scenario.load("example1"), diagnose=False)
    assert [t.label for t in ex1.trials] == ["as printed, u = K_p x̄", "u = −K_{3−p} x̄", "K₂ᵀ in place of K₂"]
    assert ex1.all_infeasible() and "infeasible for example1 (" in ex1.sentence()
    assert "under every case tried" in ex1.sentence()
    assert max(ex1.trials[0].radii) > 1 > max(ex1.trials[1].radii)  # the swapped reading is Schur, still infeasible
    # the same computation on Example 3 (1x2 gains: no transpose reading) finds the printed gains feasible
    ex3 = verdicts.example1_readings(scenario.load("example3"), diagnose=False)
    assert len(ex3.trials) == 2 and ex3.trials[0].result.feasible
    assert ex3.sentence() != ex1.sentence() and "feasible" in ex3.sentence()
    assert not ex3.sentence().startswith("Theorem 1 is infeasible")


def test_theorem1_trials_sentence_changes_with_beta() -> None:
    sc = scenario_with("example3", stated={})
    ok = verdicts.example2_theorem1(sc, rho_us=[0.4], mu=1.1, diagnose=False)
    assert ok.trials[0].result.feasible and "feasible for example3" in ok.sentence()
    bad = verdicts.example2_theorem1(scenario_with("example3", stated={}, attack__beta_bar=0.7), rho_us=[0.4],
                                     mu=1.1, diagnose=False)  # c >= 1: Theorem 1 does not apply
    assert not bad.trials[0].result.feasible and bad.sentence().startswith("Theorem 1 is infeasible")
    assert verdicts.verdict_word(bad.trials[0].result).startswith("not applicable")


def test_beta_edge_brackets_the_edge() -> None:
    sc = scenario.load("example3")
    e = verdicts.beta_edge(sc, "printed", 0.13, tol=0.05)
    assert e.last_feasible is not None and 0.13 <= e.last_feasible < e.first_not <= e.last_feasible + 0.05
    assert f"{e.last_feasible:.3f}" in e.sentence() and "printed form" in e.sentence()
    below = lmi.theorem2(sc, beta=e.last_feasible, form="printed", recheck=False, diagnose=False)
    above = lmi.theorem2(sc, beta=e.first_not, form="printed", recheck=False, diagnose=False, solver="CLARABEL")
    assert below.feasible and not above.feasible


def test_readme_block_is_replaced_only_between_markers(tmp_path: Path) -> None:
    readme = tmp_path / "README.md"
    readme.write_text(f"# x\n\n{reproduce.README_BEGIN}\n- old\n{reproduce.README_END}\n- kept\n")
    assert reproduce.update_readme(readme, ["- new one", "- new two"])
    text = readme.read_text()
    assert "- old" not in text and "- new one\n- new two\n" in text and text.endswith("- kept\n")
    plain = tmp_path / "PLAIN.md"
    plain.write_text("# no block\n")
    assert not reproduce.update_readme(plain, ["- x"]) and plain.read_text() == "# no block\n"


def test_printed_coefficients_and_readings() -> None:
    c = lmi.printed_t2_coefficients(0.13, 0.13)
    bt, at = 0.13 * 0.87, 0.13 * 0.87
    assert np.isclose(c["th4"], np.sqrt(bt * 0.87 * 1.87)) and c["sa3"] == c["sa"] > 0  # as printed
    f = lmi.printed_t2_coefficients(0.13, 0.13, ("conn2_Ap", "theta4", "phi_sign"))
    assert np.isclose(f["th4"], np.sqrt(bt * 0.87 * 1.87 + at * bt)) and f["sa3"] == -f["sa"]
    assert lmi.PRINTED_T2_FIXES == ("conn2_Ap",) and set(lmi.READINGS) == {"conn2_Ap", "phi_sign", "theta4"}
