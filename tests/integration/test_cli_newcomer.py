"""The command line as a newcomer meets it (issue 20): every finding as a user would call it, through scripts/rsw.

No flag is silently ignored, errors say what to type, help matches what the commands do, output piped
into `head` ends quietly, and every command of the README's table runs with small sizes.
"""

from __future__ import annotations

import re
import subprocess
from pathlib import Path

import pytest
from conftest import ROOT, RSW, rsw


@pytest.mark.parametrize(("args", "wants"), [
    (["--runs", "2", "--mode", "realtime"], ["--mode realtime: a Monte Carlo (--runs) runs in lockstep only"]),
    (["--period-ms", "5"], ["--period-ms: applies only with --mode realtime"]),
    (["--on-miss", "zero"], ["--on-miss: applies only with --mode realtime"]),
    (["--parallel", "3"], ["--parallel: applies only with --runs"]),
    (["--runs", "2", "--law", "time", "--domain-id", "7"], ["--law: with --runs", "--domain-id: with --runs"]),
    (["--mode", "realtime", "--period-ms", "0"], ["--period-ms: must be > 0"]),
])
def test_a_flag_that_does_not_apply_is_an_error(args: list[str], wants: list[str], tmp_path: Path) -> None:
    out = tmp_path / "o"
    res = rsw("run", "example1", "--steps", "20", "--out", str(out), *args, timeout=120)
    assert res.returncode == 2, res.stderr
    assert res.stderr.startswith("rsw run: error: ") and "Traceback" not in res.stderr
    for w in wants:  # every problem of the command at once
        assert w in res.stderr
    assert not out.exists()


def test_realtime_run_is_recorded_and_inspected_as_such(tmp_path: Path) -> None:
    out = tmp_path / "rt.mcap"
    res = rsw("run", "example1", "--steps", "40", "--mode", "realtime", "--period-ms", "20", "--out", str(out))
    assert res.returncode == 0, res.stderr
    text = rsw("inspect", str(out))
    assert text.returncode == 0, text.stderr
    assert "real time, one step per 20 ms of wall clock" in text.stdout and "s/step" not in text.stdout
    line = next(x for x in text.stdout.splitlines() if x.strip().startswith("real time:"))
    assert re.search(r"\d+ deadline misses \(\d+ without DoS", line) and "jitter p50" in line


def test_simulated_study_draws_psi_against_what_it_bounds(tmp_path: Path) -> None:
    import json

    out = tmp_path / "mc"
    res = rsw("mc", "example3", "--runs", "20", "--steps", "60", "--simulate-only", "--out", str(out))
    assert res.returncode == 0, res.stderr
    agg = json.loads((out / "aggregate.json").read_text())
    assert agg["psi"] == pytest.approx(0.06502, rel=1e-3) and "Theorem 1" in agg["psi_source"]
    assert len(agg["ms_xtilde"]) == 61 and all(a >= b for a, b in zip(agg["ms_xtilde"], agg["ms_x"], strict=True))


def test_compare_says_what_to_type_when_the_default_laws_cannot_run() -> None:
    res = rsw("compare", "example1", "--runs", "2", "--steps", "20")
    assert res.returncode == 2 and "use --laws time" in res.stderr and "default --laws" in res.stderr
    ok = rsw("compare", "example1", "--laws", "time", "--runs", "3", "--steps", "40")
    assert ok.returncode == 0, ok.stderr
    assert re.search(r"time .* \d+ of 3 ", ok.stdout), ok.stdout  # runs reaching the norm, of all runs


def test_flags_are_named_as_flags() -> None:
    res = rsw("beyond", "--steps", "200", "--out", "/tmp/never-written.md")
    assert res.returncode == 2 and "--runs/--steps: need" in res.stderr and "scenario field" not in res.stderr
    res = rsw("stress", "example3", "--attack", "bernoulli", "--steps", "0")
    assert res.returncode == 2 and "--steps: must be >= 1" in res.stderr and "scenario field" not in res.stderr


def test_bench_refuses_a_size_flag_of_a_suite_it_does_not_run() -> None:
    res = rsw("bench", "--only", "lmi", "--steps", "50", "--period-ms", "5")
    assert res.returncode == 2, res.stderr
    assert "--steps: applies only to the loop, parallel and cluster suites, not run by --only lmi" in res.stderr
    assert "--period-ms: applies only to the realtime suite" in res.stderr
    assert "measuring" not in res.stderr  # refused before anything ran


def test_scenarios_list_whole_first_sentences() -> None:
    res = rsw("scenarios")
    assert res.returncode == 0 and "attack rates 0.13 and deception bound 0.13." in res.stdout


def test_help_matches_what_the_commands_do() -> None:
    bench = rsw("bench", "--help").stdout
    assert all(s in bench for s in ("loop", "realtime", "lmi", "sim", "stress", "parallel", "soak", "cluster"))
    plot = " ".join(rsw("plot", "--help").stdout.split())
    assert all(f"<stem>-{f}.png" in plot for f in ("modes", "norm", "states", "monitor", "detector"))  # what it writes
    readme = (ROOT / "README.md").read_text()
    for cmd in ("mc", "simulate", "compare", "stress", "moments", "inspect", "recover", "plot", "bench", "gallery",
                "beyond"):
        assert f"`rsw {cmd}" in readme, cmd


def test_output_piped_into_head_ends_quietly() -> None:
    res = subprocess.run(f"'{RSW}' design example3 --json | head -c 10; '{RSW}' design example3 | head -n 1",
                         shell=True, capture_output=True, text=True, timeout=300, cwd=ROOT)
    assert "Traceback" not in res.stderr and "BrokenPipe" not in res.stderr, res.stderr


def test_sweep_checks_every_value_first_and_writes_no_control_characters() -> None:
    bad = rsw("sweep", "example3", "--param", "alpha", "--values", "0.1,1.5,-1")
    assert bad.returncode == 2
    assert "1.5 is out of range" in bad.stderr and "-1 is out of range" in bad.stderr
    ok = rsw("sweep", "example3", "--param", "gamma", "--values", "0.05,0.1")
    assert ok.returncode == 0, ok.stderr
    assert "\r" not in ok.stderr and "\r" not in ok.stdout


def test_design_report_reads_well() -> None:
    res = rsw("design", "example3", "--corollary", "2")
    assert res.returncode == 0, res.stderr
    assert "Corollary 2 (derived form)" in res.stdout and "Theorem corollary" not in res.stdout


# One small invocation per command of the README's table: the table and this list name the same commands.
SMALL = {
    "run": ["run", "example3", "--steps", "20", "--out", "{tmp}/r.mcap"],
    "simulate": ["simulate", "example3", "--runs", "5", "--steps", "20"],
    "compare": ["compare", "example2", "--runs", "2", "--steps", "20"],
    "design": ["design", "example3"],
    "sweep": ["sweep", "example3", "--param", "beta", "--values", "0.1,0.13"],
    "stress": ["stress", "example3", "--attack", "gilbert_elliott", "--param", "burst=3", "--runs", "20",
               "--steps", "40"],
    "moments": ["moments", "example3", "--steps", "50", "--json"],
    "inspect": ["inspect", "{tmp}/r.mcap"],
    "recover": ["recover", "{tmp}/r.mcap", "{tmp}/rec.mcap", "--intact"],
    "plot": ["plot", "{tmp}/r.mcap", "--out", "{tmp}/plots"],
    "report": ["report", "{tmp}/r.mcap", "--out", "{tmp}/r.html"],
    "mc": ["mc", "example3", "--runs", "3", "--steps", "20", "--simulate-only", "--out", "{tmp}/mc"],
    "bench": ["bench", "--only", "lmi", "--json"],
    "gallery": ["gallery", "--help"],  # regenerates every figure through the graph: help only here
    "beyond": ["beyond", "--help"],  # a minute of simulation: help only here
    "detect": ["detect", "example3-noisy", "--detector", "window_chi2", "--runs", "10", "--steps", "60",
               "--attack", "bernoulli"],
    "detection": ["detection", "--help"],  # minutes of simulation: help only here
    "scenarios": ["scenarios"],
}


def test_readme_command_table_runs(tmp_path: Path) -> None:
    readme = (ROOT / "README.md").read_text()
    table = readme.split("## Command line", 1)[1].split("\n## ", 1)[0]
    named = set(re.findall(r"^\| `rsw (\w+)", table, flags=re.M)) | set(re.findall(r"`rsw (\w+)`", table))
    assert named == set(SMALL), f"README table {sorted(named)} vs this test {sorted(SMALL)}"
    for name in ("run", "simulate", "compare", "design", "sweep", "stress", "moments", "inspect", "recover", "plot",
                 "report", "mc", "bench", "gallery", "beyond", "detect", "detection",
                 "scenarios"):  # run first: later commands read its file
        args = [a.replace("{tmp}", str(tmp_path)) for a in SMALL[name]]
        res = rsw(*args, timeout=600)
        assert res.returncode == 0, f"rsw {' '.join(args)}: {res.stderr[-2000:]}"
        assert "Traceback" not in res.stderr
