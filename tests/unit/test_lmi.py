"""Unit tests of the LMI design (rsw_core.lmi) and its CLI (rsw_cli.design_cli)."""

from __future__ import annotations

import argparse
import itertools
import json
import math

import numpy as np
import pytest
from conftest import scenario_with

from rsw_cli import design_cli
from rsw_cli.cli import dispatch
from rsw_core import control, lmi, plant, scenario


def example(name: str = "example3", **over: object) -> scenario.Scenario:
    return scenario_with(name, **over)


def run(argv: list[str], capsys: pytest.CaptureFixture[str]) -> tuple[int, str, str]:
    p = argparse.ArgumentParser(prog="rsw")
    sub = p.add_subparsers(dest="cmd", required=True)
    design_cli.add_parsers(sub)
    args = p.parse_args(argv)
    rc = dispatch(args.cmd, args)  # the CLI's one path from errors to exit codes
    out = capsys.readouterr()
    return rc, out.out, out.err


def _next_state(sc: scenario.Scenario, mode: int, K: np.ndarray, xt: np.ndarray, xa: np.ndarray,
                alpha: bool, beta: bool) -> np.ndarray:
    """xtilde(k+1) from the simulator's own channel/hold/feedback/plant functions (not from lmi)."""
    n = sc.n_x
    x, xbar_prev = xt[:n], xt[n:]
    measured = xa if alpha else x
    xbar, sbar = control.hold(np.array(not beta), measured, np.array(mode), xbar_prev, np.array(mode))
    u = control.feedback(K, sbar, xbar)
    x1 = plant.step(sc.A, sc.B, np.array(mode), x, u)
    return np.concatenate([x1, xbar])


def _spd(rng: np.random.Generator, k: int) -> np.ndarray:
    m = rng.standard_normal((k, k))
    return m @ m.T + k * np.eye(k)


@pytest.mark.parametrize("dependent", [False, True])
def test_expectation_equals_quadratic_form(dependent: bool) -> None:
    """E{xtilde(k+1)^T P xtilde(k+1) | xi}, enumerated over (alpha, beta), equals xi^T M xi."""
    sc = example("example1")
    rng = np.random.default_rng(3)
    a, b = 0.21, 0.34
    for mode in (1, 2):
        P = _spd(rng, 4)
        M = lmi.expected_next(P, sc.A[mode - 1], sc.B[mode - 1], sc.K[mode - 1], a, b, dependent)
        for _ in range(5):
            xt, xa = rng.standard_normal(4), rng.standard_normal(2)
            xi = np.concatenate([xt, xa])
            total = 0.0
            for al, be in itertools.product((False, True), repeat=2):
                if dependent:
                    prob = {(False, False): 1 - a - b, (True, False): a, (False, True): b, (True, True): 0.0}[(al, be)]
                else:
                    prob = (a if al else 1 - a) * (b if be else 1 - b)
                nxt = _next_state(sc, mode, sc.K, xt, xa, al, be)
                total += prob * float(nxt @ P @ nxt)
            assert xi @ M @ xi == pytest.approx(total, rel=1e-12, abs=1e-12)


def test_printed_pi_differs_only_by_the_cross_term_sign() -> None:
    """The printed Theorem 1 Pi_p has +2 beta~(1-alpha) A2'PA3; the expectation has minus."""
    sc = example("example1")
    rng = np.random.default_rng(5)
    P = [_spd(rng, 4), _spd(rng, 4)]
    a, b = 0.13, 0.2
    w = lmi._weights(a, b, False)
    kw = dict(rho_s=0.15, rho_u=0.3, mu=1.1)
    der, _ = lmi._t1_blocks(sc.A, sc.B, sc.K, [0, 1], "thm1", "derived", **kw)
    pri, _ = lmi._t1_blocks(sc.A, sc.B, sc.K, [0, 1], "thm1", "printed", **kw)
    bd, bp = der(P, 0.7, w), pri(P, 0.7, w)
    n = 2
    for p in range(2):
        BK = sc.B[p] @ sc.K[p]
        A2 = np.block([[np.zeros((n, n)), BK], [np.zeros((n, n)), np.eye(n)]])
        A3 = np.block([[BK, np.zeros((n, n))], [np.eye(n), np.zeros((n, n))]])
        cross = A2.T @ P[p] @ A3 + A3.T @ P[p] @ A2
        diff = bp["pi"][p] - bd["pi"][p]
        assert np.allclose(diff[:4, :4], 2 * b * (1 - b) * (1 - a) * cross, atol=1e-12)
        assert np.allclose(diff[:, 4:], 0, atol=1e-12)
        assert np.allclose(bp["psi"][p], bd["psi"][p], atol=1e-12)  # Psi_p was printed right
    # the derived Pi_p really is E{V(k+1)} - (1 - rho_s) V - eps x_a'x_a
    M = lmi.expected_next(P[0], sc.A[0], sc.B[0], sc.K[0], a, b)
    rhs = np.diag([0.85] * 4 + [0.7] * 2) @ np.eye(6)
    rhs[:4, :4] = 0.85 * P[0]
    assert np.allclose(bd["pi"][0], M - rhs, atol=1e-12)


def test_theorem1_certificate_checked_independently() -> None:
    sc = example("example3")
    r = lmi.theorem1(sc)
    assert r.feasible and r.certified and r.P is not None and r.eps is not None
    rho_s, rho_u, mu = 0.1, 0.4, 1.1
    a, b = sc.attack.alpha_bar, sc.attack.beta_bar
    tol = 1e-7 * max(1.0, max(np.linalg.norm(p, 2) for p in r.P))
    n = sc.n_x
    worst = -np.inf
    for p in range(2):
        P = r.P[p]
        assert np.linalg.eigvalsh(P).min() >= 1 - 1e-6  # normalisation P_p >= I
        D = np.zeros((3 * n, 3 * n))
        D[:2 * n, :2 * n] = (1 - rho_s) * P
        D[2 * n:, 2 * n:] = r.eps * np.eye(n)
        pi = lmi.expected_next(P, sc.A[p], sc.B[p], sc.K[p], a, b) - D
        # Psi_p: first delivered packet after a switch, i.e. beta = 0, enumerated by the simulator maps
        basis = np.eye(3 * n)
        cols = {al: np.stack([_next_state(sc, p + 1, sc.K, e[:2 * n], e[2 * n:], al, False) for e in basis], 1)
                for al in (False, True)}
        psi = (1 - a) * cols[False].T @ P @ cols[False] + a * cols[True].T @ P @ cols[True] - D
        q = 1 - p
        Ab = np.block([[sc.A[p], sc.B[p] @ sc.K[q]], [np.zeros((n, n)), np.eye(n)]])
        om = Ab.T @ P @ Ab - (1 + rho_u) * P
        jump = P - mu * r.P[q]
        for M in (pi, psi, om, jump):
            worst = max(worst, np.linalg.eigvalsh((M + M.T) / 2).max())
    assert worst <= tol
    assert min(v for k, v in r.margins.items()) >= -r.tol_abs
    assert r.figures["tau_d_star"] == pytest.approx(7.9036, abs=1e-4)  # the paper's printed value
    mb = r.figures["mu_bar"]
    lam = min(np.linalg.eigvalsh(p).min() for p in r.P)
    assert r.figures["psi"] == pytest.approx(mb * r.eps * 0.13**2 / (rho_s * lam), rel=1e-9)


def test_theorem2_example3_feasible_and_passes_theorem1() -> None:
    sc = example("example3")
    r = lmi.theorem2(sc)
    assert r.feasible and r.synthesis is not None and r.synthesis.certified
    assert r.K is not None
    K = np.stack(r.K)
    assert max(lmi.spectral_radii(sc.A, sc.B, K)) < 1.0
    chk = lmi.theorem1(sc, K=K)
    assert chk.feasible and chk.certified
    assert r.figures["psi"] == pytest.approx(chk.figures["psi"], rel=1e-6)


def test_example1_published_gain_not_schur_and_infeasible(capsys: pytest.CaptureFixture[str]) -> None:
    rc, out, _ = run(["design", "example1", "--json"], capsys)
    obj = json.loads(out)
    assert rc == 3 and obj["feasible"] is False and obj["K"] is None
    assert obj["spectral_radius"][1] == pytest.approx(1.1844, abs=1e-3)
    assert obj["best_margin"] < 0  # even the relaxed problem cannot make every block NSD


def test_unstabilisable_system_infeasible_exit3(tmp_path, capsys: pytest.CaptureFixture[str]) -> None:
    data = scenario.load("example3").to_dict()
    data["system"] = {"A": [[[1.5, 0.0], [0.0, 1.2]], [[1.5, 0.0], [0.0, 1.3]]], "B": [[[1.0], [0.0]], [[1.0], [0.0]]]}
    path = tmp_path / "bad.yaml"
    path.write_text(scenario.from_dict(data).to_yaml())
    rc, out, _ = run(["design", str(path), "--theorem", "2", "--json"], capsys)
    obj = json.loads(out)
    assert rc == 3 and obj["feasible"] is False and obj["K"] is None
    assert obj["synthesis"]["K"] is None


def test_large_beta_infeasible(capsys: pytest.CaptureFixture[str]) -> None:
    sc = example("example3", attack__beta_bar=0.7)  # c = 0.7 * 1.4 / 0.9 > 1: Theorem 1 does not apply
    r = lmi.theorem1(sc, diagnose=False)
    assert not r.feasible and r.K is None and "c >= 1" in r.status
    # Example 1 as printed (rho_u = 0.3): the synthesis LMIs are infeasible; Omega is the conflicting group
    rc, out, _ = run(["design", "example1", "--theorem", "2", "--json"], capsys)
    obj = json.loads(out)
    assert rc == 3 and obj["feasible"] is False and obj["K"] is None
    assert obj["conflicts"] == ["omega"]


def test_malformed_inputs_exit2(tmp_path, capsys: pytest.CaptureFixture[str]) -> None:
    data = scenario.load("example3").to_dict()
    del data["design"]["rho_u"]
    p1 = tmp_path / "no_rho_u.yaml"
    p1.write_text(scenario.from_dict(data).to_yaml())
    rc, _, err = run(["design", str(p1)], capsys)
    assert rc == 2 and err.startswith("rsw design: error:") and "design.rho_u" in err and "Traceback" not in err
    data = scenario.load("example3").to_dict()
    data["attack"]["alpha_bar"] = 1.5
    p2 = tmp_path / "bad_alpha.yaml"
    import yaml

    p2.write_text(yaml.safe_dump(data))
    rc, _, err = run(["design", str(p2)], capsys)
    assert rc == 2 and "attack.alpha_bar" in err
    rc, _, err = run(["design", "example3", "--theorem", "3", "--mu", "0.5"], capsys)
    assert rc == 2 and "'mu'" in err
    rc, _, err = run(["design", "no_such_scenario"], capsys)
    assert rc == 2 and "<file>" in err
    rc, _, err = run(["sweep", "example3", "--param", "alpha", "--values", "0.1,x"], capsys)
    assert rc == 2 and "--values" in err


def test_write_output_loads(tmp_path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "designed.yaml"
    data = scenario.load("example3").to_dict()
    data["switching"]["dwell"] = 5
    del data["stated"]
    src = tmp_path / "src.yaml"
    src.write_text(scenario.from_dict(data).to_yaml())
    rc, text, _ = run(["design", str(src), "--theorem", "2", "--write", str(out)], capsys)
    assert rc == 0 and out.exists()
    sc = scenario.load(str(out))
    r = lmi.theorem1(sc)  # the written gains pass Theorem 1 again
    assert r.feasible
    assert sc.stated["tau_d_star"] == pytest.approx(7.9036, abs=1e-4)
    assert sc.switching.dwell >= math.ceil(sc.stated["tau_d_star"])
    assert "raised" in text
    assert set(sc.stated) <= {"tau_d_star", "epsilon", "psi", "ell"}


def test_corollaries_and_theorem3() -> None:
    sc = example("example3")
    c2 = lmi.design(sc, corollary=2)
    assert c2.feasible and c2.eps is None and c2.figures["psi"] == 0.0
    c3 = lmi.design(sc, corollary=3)
    assert c3.feasible and c3.figures["tau_d_star"] == pytest.approx(-math.log(1.1) / math.log(0.9))
    c1 = lmi.design(sc, corollary=1)
    assert c1.feasible and c1.figures["mu_bar"] == 1.0
    t3 = lmi.theorem3(sc, lam=1.0, mu=1.05, mu1=1.1, mu2=1.7)
    assert t3.feasible and t3.Q is not None
    assert t3.figures["tau_d2_star"] == pytest.approx(math.log(1.05) / math.log(2.0))
    for Q in t3.Q:
        assert np.linalg.eigvalsh(Q).min() > 0
    bad = lmi.theorem3(sc, lam=1.0, mu=2.0, mu1=1.1, mu2=1.7, diagnose=False)  # paper Ex. 3: mu2 < mu
    assert not bad.feasible and any("mu2" in n for n in bad.notes)


def test_sweep_gamma_scales_and_alpha_monotone(capsys: pytest.CaptureFixture[str]) -> None:
    sc = example("example3")
    rows = lmi.sweep(sc, "gamma", [0.05, 0.1, 0.2])
    assert all(r["feasible"] for r in rows)
    assert rows[2]["psi"] / rows[0]["psi"] == pytest.approx(16.0, rel=1e-9)  # gamma enters only psi, squared
    rows = lmi.sweep(sc, "alpha", [0.02, 0.1, 0.2])
    psis = [r["psi"] for r in rows]
    assert psis == sorted(psis)
    rc, out, err = run(["sweep", "example3", "--param", "beta", "--values", "0,0.1", "--csv"], capsys)
    # stderr is not a terminal here: no progress bar, so no control characters in a redirected stream
    assert rc == 0 and out.splitlines()[0].startswith("beta,feasible,eps,psi,ell") and "\r" not in err


PAPER_EX3_K = np.array([[[-2.4502, -1.3115]], [[-4.3778, -2.5042]]])


def test_theorem2_printed_form_reproduces_example3_gains(capsys: pytest.CaptureFixture[str]) -> None:
    """The paper's Pi~/Phi~ read literally (conn2's A_q as A_p), min eps with P_p >= I: Example 3's published gains."""
    rc, out, _ = run(["design", "example3", "--theorem", "2", "--form", "printed", "--json"], capsys)
    obj = json.loads(out)
    assert rc == 0 and obj["feasible"] and obj["form"] == "printed" and obj["synthesis"]["form"] == "printed"
    assert obj["synthesis"]["certified"]
    assert min(obj["synthesis"]["margins"].values()) >= -obj["synthesis"]["tol_abs"]
    K = np.array(obj["K"])
    assert np.max(np.abs(K - PAPER_EX3_K)) < 0.02
    assert np.max(np.abs(K - np.array([[[-2.4436, -1.3064]], [[-4.3837, -2.5014]]]))) < 0.02
    assert obj["certified"] and obj["psi"] is not None  # the Theorem 1 (derived) re-check of the printed-form K
    chk = lmi.theorem1(example("example3"), K=K, diagnose=False)
    assert chk.feasible and chk.figures["psi"] == pytest.approx(obj["psi"], rel=1e-6)


def test_theorem2_forms_on_example1_and_the_derived_gap() -> None:
    ex1 = example("example1")
    for form in lmi.FORMS:
        r = lmi.theorem2(ex1, form=form, diagnose=False)
        assert not r.feasible and r.K is None and r.form == form
    der = lmi.theorem2(example("example3"), diagnose=False)
    assert der.feasible and der.form == "derived"
    assert np.max(np.abs(np.stack(der.K) - PAPER_EX3_K)) > 0.3  # our reformulation, not the paper's LMIs
    with pytest.raises(scenario.ScenarioError, match=r"attack\.dependent"):
        lmi.theorem2(example("example3", attack__dependent=True), form="printed")


def test_compile_and_solve_times_are_parts_of_the_same_call() -> None:
    """rsw bench's LMI rows split one call's wall time, so compile + solve never exceeds it (issue 20)."""
    from rsw_tools.reproduce import _case

    for r in (lmi.theorem1(example(), diagnose=False), lmi.theorem2(example(), diagnose=False)):
        assert r.compile_seconds > 0 and r.solve_seconds > 0
        assert r.compile_seconds + r.solve_seconds <= r.seconds
        row = _case(r.seconds, r)
        assert row["compile_s"] + row["solve_s"] + row["other_s"] == pytest.approx(row["wall_s"])
    thm2 = lmi.theorem2(example(), diagnose=False)
    assert thm2.synthesis is not None  # the synthesis solve is counted in the re-checked result too
    assert thm2.compile_seconds > thm2.synthesis.compile_seconds


def test_sweep_checks_every_value_before_solving(monkeypatch: pytest.MonkeyPatch) -> None:
    solved: list[float] = []
    real = lmi.theorem1
    monkeypatch.setattr(lmi, "theorem1", lambda sc, **kw: solved.append(kw["alpha"]) or real(sc, **kw))
    with pytest.raises(scenario.ScenarioError, match=r"1\.5 out of range"):
        lmi.sweep(example(), "alpha", [0.1, 1.5])
    assert solved == []


def test_design_says_what_it_is_solving(capsys: pytest.CaptureFixture[str]) -> None:
    rc, out, err = run(["design", "example3", "--theorem", "2"], capsys)
    assert rc == 0 and "Theorem 2" in out
    assert "rsw design: solving Theorem 2's LMIs for example3 (2 modes, n_x = 2) ..." in err
    assert "\r" not in err
