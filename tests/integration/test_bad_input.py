"""Malformed scenarios through the real CLI: one clear message naming the field, exit 2, no file."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest
import yaml
from conftest import rsw

from rsw_core import scenario

Mut = Callable[[dict[str, Any]], None]


def _set(path: str, value: Any) -> Mut:
    def mutate(d: dict[str, Any]) -> None:
        *head, last = path.split(".")
        node = d
        for key in head:
            node = node[key]
        node[last] = value

    return mutate


CASES: list[tuple[str, Mut, str]] = [
    ("A shape", lambda d: d["system"]["A"][0][0].append(1.0), "system.A[0]"),
    ("A not square", lambda d: [r.append(0.0) for m in d["system"]["A"] for r in m], "system.A"),
    ("B modes differ", lambda d: d["system"]["B"].pop(), "system.B"),
    ("B rows", lambda d: d["system"]["B"][1].pop(), "system.B[1]"),
    ("K not n_u x n_x", lambda d: d["controller"]["K"][0][0].pop(), "controller.K[0]"),
    ("K modes differ", lambda d: d["controller"]["K"].pop(), "controller.K"),
    ("non-numeric", lambda d: d["system"]["A"][1][0].__setitem__(1, "zero"), "system.A[1][0][1]"),
    ("NaN", lambda d: d["system"]["B"][0][0].__setitem__(0, float("nan")), "system.B[0][0][0]"),
    ("Inf", _set("x0", [float("inf"), 0.0]), "x0[0]"),
    ("alpha > 1", _set("attack.alpha_bar", 1.2), "attack.alpha_bar"),
    ("beta < 0", _set("attack.beta_bar", -0.01), "attack.beta_bar"),
    ("dependent sum > 1", lambda d: d["attack"].update(dependent=True, alpha_bar=0.7, beta_bar=0.4),
     "attack.alpha_bar"),
    ("negative gamma", _set("attack.gamma", -0.13), "attack.gamma"),
    ("bool as number", _set("attack.gamma", True), "attack.gamma"),
    ("unknown generator", _set("attack.generator", "gaussian"), "attack.generator"),
    ("constant missing", _set("attack.generator", "constant"), "attack.constant"),
    ("constant over bound", lambda d: d["attack"].update(generator="constant", constant=[1.0, 1.0]),
     "attack.constant"),
    ("dwell < tau_d*", _set("switching.dwell", 5), "switching.dwell"),
    ("dwell_max < dwell", lambda d: d["switching"].update(kind="random", dwell=10, dwell_max=9),
     "switching.dwell_max"),
    ("mode 0", _set("switching.initial_mode", 0), "switching.initial_mode"),
    ("unknown law", _set("switching.law", "event"), "switching.law"),
    ("mixed without supervisor", _set("switching.law", "mixed"), "supervisor"),
    ("zero steps", _set("steps", 0), "steps"),
    ("negative steps", _set("steps", -5), "steps"),
    ("fractional steps", _set("steps", 10.5), "steps"),
    ("negative seed", _set("seed", -1), "seed"),
    ("zero sample time", _set("sample_time", 0), "sample_time"),
    ("x0 length", _set("x0", [1.0, 2.0, 3.0]), "x0"),
    ("misspelt top key", _set("stpes", 10), "stpes"),
    ("misspelt nested key", _set("attack.gama", 0.1), "attack.gama"),
    ("missing required", lambda d: d.pop("x0"), "x0"),
    ("rho_s out of range", _set("design.rho_s", 1.5), "design.rho_s"),
]


@pytest.mark.parametrize(("case", "mutate", "field"), CASES, ids=[c[0] for c in CASES])
def test_malformed_scenario(tmp_path: Path, case: str, mutate: Mut, field: str) -> None:
    data = scenario.load("example1").to_dict()
    mutate(data)
    path = tmp_path / "bad.yaml"
    path.write_text(yaml.safe_dump(data))
    out = tmp_path / "out.mcap"
    res = rsw("run", str(path), "--out", str(out))
    assert res.returncode == 2, (case, res.stderr)
    assert f"'{field}'" in res.stderr, (case, res.stderr)
    assert "Traceback" not in res.stderr and len(res.stderr.strip().splitlines()) == 1
    assert not out.exists() and not list(tmp_path.glob("*.mcap"))


@pytest.mark.parametrize(("case", "text"), [
    ("empty", ""), ("yaml syntax", "system: [1, 2\nx0: ]"), ("not a mapping", "- 1\n- 2\n"),
    ("top-level scalar", "42\n"),
])
def test_unparseable_files(tmp_path: Path, case: str, text: str) -> None:
    path = tmp_path / "bad.yaml"
    path.write_text(text)
    res = rsw("run", str(path), "--out", str(tmp_path / "o.mcap"))
    assert res.returncode == 2 and "Traceback" not in res.stderr, (case, res.stderr)
    assert not (tmp_path / "o.mcap").exists()


def test_unreadable_file_and_unknown_builtin(tmp_path: Path) -> None:
    d = tmp_path / "dir.yaml"
    d.mkdir()
    for spec in (str(d), "example9"):
        res = rsw("run", spec, "--out", str(tmp_path / "o.mcap"))
        assert res.returncode == 2 and "Traceback" not in res.stderr, res.stderr
    assert not list(tmp_path.glob("*.mcap"))
