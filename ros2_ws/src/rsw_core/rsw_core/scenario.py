"""Scenario files: parse, validate and resolve a run's full description.

A scenario is YAML. Every field is checked here, once, with a message that names the field,
says what was wrong and what is allowed; nodes and tools only ever see a valid Scenario.
"""

from __future__ import annotations

import copy
import math
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from rsw_core.bounds import alpha_given_delivery
from rsw_core.linalg import Array
from rsw_core.monitor import MonitorSpec
from rsw_core.supervisor import SupervisorSpec

DECEPTION_GENERATORS = ("ball", "sphere", "worst_case", "constant", "adaptive")
DOS_MODELS = ("bernoulli", "gilbert_elliott", "budgeted")
DECEPTION_MODELS = ("bernoulli", "replay")
PLACEMENTS = ("after_switch", "random")
DOS_PARAMS = {"bernoulli": set(), "gilbert_elliott": {"burst"},
              "budgeted": {"window", "max_intervals", "max_steps", "length", "placement", "start_prob"}}
BOUND_FORMS = ("gamma", "gamma_squared")
SWITCHING_KINDS = ("periodic", "random")
LAWS = ("time", "state", "mixed")
MAX_STEPS = 10_000_000


class ScenarioError(ValueError):
    """A scenario field is wrong; ``field`` is its dotted path."""

    def __init__(self, field_path: str, message: str) -> None:
        super().__init__(f"scenario field '{field_path}': {message}")
        self.field = field_path


@dataclass(frozen=True)
class DosSpec:
    """The DoS process. bernoulli: the paper's, rate beta_bar. gilbert_elliott: a two-state Markov
    channel with mean drop rate beta_bar and mean burst length `burst`. budgeted: at most
    `max_intervals` attack intervals (each at most `length` steps) and `max_steps` attacked steps in
    any `window` consecutive steps, started after each mode switch or at random (`start_prob`)."""

    model: str = "bernoulli"
    burst: float | None = None
    window: int | None = None
    max_intervals: int | None = None
    max_steps: int | None = None
    length: int | None = None
    placement: str = "after_switch"
    start_prob: float | None = None


@dataclass(frozen=True)
class DeceptionSpec:
    """The deception process. bernoulli: the paper's (rate alpha_bar, value from `generator`).
    replay: the true states of steps record_from..record_from+window-1 are recorded and sent,
    cyclically, in place of the true state from step `start` for `duration` steps (None: to the end)."""

    model: str = "bernoulli"
    record_from: int | None = None
    window: int | None = None
    start: int | None = None
    duration: int | None = None


@dataclass(frozen=True)
class AttackSpec:
    alpha_bar: float
    beta_bar: float
    gamma: float
    dependent: bool = False
    generator: str = "ball"
    constant: tuple[float, ...] | None = None
    # The paper prints ||x_a|| <= gamma^2 but its proofs use x_a^T x_a <= gamma^2, i.e.
    # ||x_a|| <= gamma; "gamma" is the default, "gamma_squared" reproduces the print.
    bound_form: str = "gamma"
    dos: DosSpec = field(default_factory=DosSpec)
    deception: DeceptionSpec = field(default_factory=DeceptionSpec)

    @property
    def bound(self) -> float:
        return self.gamma if self.bound_form == "gamma" else self.gamma**2


@dataclass(frozen=True)
class SwitchingSpec:
    law: str = "time"
    kind: str = "periodic"
    dwell: int = 10
    dwell_max: int | None = None
    initial_mode: int = 1


@dataclass(frozen=True)
class SupervisorParams:
    """Q_p (Theorem 3), mu of phi(k), tau_d2 and the strategy threshold (None: deception bound)."""

    Q: Array  # (m, n_x, n_x)
    mu: float
    tau_d2: int = 0
    threshold: float | None = None


@dataclass(frozen=True)
class MonitorParams:
    """The online attack monitor's settings (see rsw_core.monitor)."""

    window: int = 100
    z: float = 1.96
    alarm_z: float = 4.0
    min_samples: int = 30
    tol: float = 1e-9


@dataclass(frozen=True)
class DesignSpec:
    rho_s: float | None = None
    rho_u: float | None = None
    mu: float | None = None
    # The attack rates the gains were designed for (None: the attack's own alpha_bar, beta_bar).
    alpha_bar: float | None = None
    beta_bar: float | None = None


@dataclass(frozen=True)
class Scenario:
    name: str
    A: Array  # (m, n_x, n_x)
    B: Array  # (m, n_x, n_u)
    K: Array  # (m, n_u, n_x)
    x0: Array  # (n_x,)
    xbar0: Array  # (n_x,): what the controller holds before its first packet
    attack: AttackSpec
    switching: SwitchingSpec
    steps: int
    seed: int
    sample_time: float = 1.0
    description: str = ""
    design: DesignSpec = field(default_factory=DesignSpec)
    stated: dict[str, float] = field(default_factory=dict)
    supervisor: SupervisorParams | None = None
    warnings: tuple[str, ...] = ()
    # The controller's Lyapunov matrices P_p (design certificate); the adaptive deception targets them.
    P: Array | None = None
    monitor: MonitorParams = field(default_factory=lambda: MonitorParams())

    @property
    def design_rates(self) -> tuple[float, float]:
        """(alpha_bar, beta_bar) the controller was designed for: design.* if set, else the attack's."""
        a = self.attack.alpha_bar if self.design.alpha_bar is None else self.design.alpha_bar
        b = self.attack.beta_bar if self.design.beta_bar is None else self.design.beta_bar
        return a, b

    def monitor_spec(self) -> MonitorSpec:
        """The online monitor's reference: the design rates (deception among delivered packets)."""
        a, b = self.design_rates
        mp = self.monitor
        a_deliv = alpha_given_delivery(a, b, self.attack.dependent)
        return MonitorSpec(design_alpha=a_deliv, design_beta=b, bound=self.attack.bound,
                           window=mp.window, z=mp.z, alarm_z=mp.alarm_z, min_samples=mp.min_samples, tol=mp.tol)

    def supervisor_spec(self) -> SupervisorSpec | None:
        """The supervisor of the state/mixed laws, or None under the time-dependent law."""
        if self.switching.law == "time" or self.supervisor is None:
            return None
        sp = self.supervisor
        thr = self.attack.bound if sp.threshold is None else sp.threshold
        return SupervisorSpec(law=self.switching.law, Q=sp.Q, mu=sp.mu, tau_d1=self.switching.dwell,
                              tau_d2=sp.tau_d2, threshold=thr)

    @property
    def n_modes(self) -> int:
        return int(self.A.shape[0])

    @property
    def n_x(self) -> int:
        return int(self.A.shape[1])

    @property
    def n_u(self) -> int:
        return int(self.B.shape[2])

    def with_overrides(self, steps: int | None = None, seed: int | None = None, law: str | None = None) -> Scenario:
        data = self.to_dict()
        if law is not None:
            data["switching"]["law"] = law
        if steps is not None:
            data["steps"] = steps
        if seed is not None:
            data["seed"] = seed
        return from_dict(data)

    def to_dict(self) -> dict[str, Any]:
        attack: dict[str, Any] = {
            "alpha_bar": self.attack.alpha_bar,
            "beta_bar": self.attack.beta_bar,
            "gamma": self.attack.gamma,
            "dependent": self.attack.dependent,
            "generator": self.attack.generator,
            "bound_form": self.attack.bound_form,
        }
        if self.attack.constant is not None:
            attack["constant"] = list(self.attack.constant)
        if self.attack.dos != DosSpec():
            dos = self.attack.dos
            attack["dos"] = {"model": dos.model, **{k: v for k, v in vars(dos).items()
                                                    if k in DOS_PARAMS[dos.model] and v is not None}}
        if self.attack.deception != DeceptionSpec():
            attack["deception"] = {k: v for k, v in vars(self.attack.deception).items() if v is not None}
        switching: dict[str, Any] = {
            "law": self.switching.law,
            "kind": self.switching.kind,
            "dwell": self.switching.dwell,
            "initial_mode": self.switching.initial_mode,
        }
        if self.switching.dwell_max is not None:
            switching["dwell_max"] = self.switching.dwell_max
        out: dict[str, Any] = {
            "name": self.name,
            "description": self.description,
            "sample_time": self.sample_time,
            "system": {"A": self.A.tolist(), "B": self.B.tolist()},
            "controller": {"K": self.K.tolist(), "xbar0": self.xbar0.tolist(),
                           **({"P": self.P.tolist()} if self.P is not None else {})},
            "attack": attack,
            "switching": switching,
            "x0": self.x0.tolist(),
            "steps": self.steps,
            "seed": self.seed,
        }
        design = {k: v for k, v in vars(self.design).items() if v is not None}
        if design:
            out["design"] = design
        if self.stated:
            out["stated"] = dict(self.stated)
        if self.supervisor is not None:
            sup: dict[str, Any] = {"Q": self.supervisor.Q.tolist(), "mu": self.supervisor.mu,
                                   "tau_d2": self.supervisor.tau_d2}
            if self.supervisor.threshold is not None:
                sup["threshold"] = self.supervisor.threshold
            out["supervisor"] = sup
        if self.monitor != MonitorParams():
            out["monitor"] = dict(vars(self.monitor))
        if self.warnings:
            out["warnings"] = list(self.warnings)
        return out

    def to_yaml(self) -> str:
        return yaml.safe_dump(self.to_dict(), sort_keys=False, default_flow_style=None)


# ---------------------------------------------------------------- field checkers


def _keys(data: Any, where: str, allowed: set[str], required: set[str]) -> dict[str, Any]:
    if not isinstance(data, dict):
        raise ScenarioError(where or "<top>", f"must be a mapping, got {type(data).__name__}")
    for key in data:
        if key not in allowed:
            hint = ", ".join(sorted(allowed))
            raise ScenarioError(_join(where, str(key)), f"unknown key; allowed keys here: {hint}")
    for key in sorted(required):
        if key not in data:
            raise ScenarioError(_join(where, key), "is required but missing")
    return data


def _join(where: str, key: str) -> str:
    return f"{where}.{key}" if where else key


def _number(value: Any, where: str, lo: float | None = None, hi: float | None = None,
            lo_open: bool = False) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ScenarioError(where, f"must be a number, got {value!r}")
    v = float(value)
    if not math.isfinite(v):
        raise ScenarioError(where, f"must be finite, got {value!r}")
    if lo is not None and (v < lo or (lo_open and v == lo)):
        rng = f"({lo}, {hi if hi is not None else 'inf'}]" if lo_open else f"[{lo}, {hi if hi is not None else 'inf'}]"
        raise ScenarioError(where, f"must be in {rng}, got {value!r}")
    if hi is not None and v > hi:
        raise ScenarioError(where, f"must be in [{lo}, {hi}], got {value!r}")
    return v


def _integer(value: Any, where: str, lo: int, hi: int | None = None) -> int:
    if isinstance(value, bool) or not isinstance(value, int):
        raise ScenarioError(where, f"must be an integer, got {value!r}")
    if value < lo or (hi is not None and value > hi):
        raise ScenarioError(where, f"must be an integer in [{lo}, {hi if hi is not None else 'inf'}], got {value}")
    return int(value)


def _bool(value: Any, where: str) -> bool:
    if not isinstance(value, bool):
        raise ScenarioError(where, f"must be true or false, got {value!r}")
    return value


def _choice(value: Any, where: str, allowed: tuple[str, ...]) -> str:
    if value not in allowed:
        raise ScenarioError(where, f"must be one of {', '.join(allowed)}; got {value!r}")
    return str(value)


def _vector(value: Any, where: str, n: int | None = None) -> Array:
    if not isinstance(value, list) or not value:
        raise ScenarioError(where, f"must be a non-empty list of numbers, got {value!r}")
    arr = np.array([_number(v, f"{where}[{i}]") for i, v in enumerate(value)], dtype=np.float64)
    if n is not None and arr.shape[0] != n:
        raise ScenarioError(where, f"must have length n_x = {n}, got {arr.shape[0]}")
    return arr


def _matrix(value: Any, where: str, rows: int | None, cols: int | None) -> Array:
    if not isinstance(value, list) or not value:
        raise ScenarioError(where, f"must be a non-empty list of rows, got {value!r}")
    out = []
    for i, row in enumerate(value):
        if not isinstance(row, list) or not row:
            raise ScenarioError(f"{where}[{i}]", f"must be a non-empty list of numbers, got {row!r}")
        out.append([_number(v, f"{where}[{i}][{j}]") for j, v in enumerate(row)])
    widths = {len(r) for r in out}
    if len(widths) != 1:
        raise ScenarioError(where, f"rows have different lengths {sorted(widths)}")
    arr = np.array(out, dtype=np.float64)
    if rows is not None and arr.shape[0] != rows:
        raise ScenarioError(where, f"must have {rows} rows, got {arr.shape[0]}")
    if cols is not None and arr.shape[1] != cols:
        raise ScenarioError(where, f"must have {cols} columns, got {arr.shape[1]}")
    return arr


def _per_mode(value: Any, where: str, m: int | None, rows: int | None, cols: int | None,
              what: str) -> Array:
    if not isinstance(value, list) or not value:
        raise ScenarioError(where, f"must be a non-empty list with one {what} per mode")
    if m is not None and len(value) != m:
        raise ScenarioError(where, f"must list one {what} per mode ({m} modes, from system.A), got {len(value)}")
    mats = [_matrix(v, f"{where}[{i}]", rows, cols) for i, v in enumerate(value)]
    shapes = {a.shape for a in mats}
    if len(shapes) != 1:
        raise ScenarioError(where, f"all modes must have the same shape, got {sorted(shapes)}")
    return np.stack(mats)


# ---------------------------------------------------------------- parsing

_TOP = {"name", "description", "sample_time", "system", "controller", "attack", "switching",
        "x0", "steps", "seed", "design", "stated", "supervisor", "warnings", "monitor"}
_STATED = {"tau_d_star", "epsilon", "psi", "ell"}


def from_dict(data: Any) -> Scenario:
    d = _keys(data, "", _TOP, {"system", "controller", "attack", "x0", "steps"})
    name = d.get("name", "scenario")
    if not isinstance(name, str) or not name or any(c in name for c in "/\\ \t\n"):
        raise ScenarioError("name", f"must be a non-empty string without spaces or slashes, got {name!r}")
    description = d.get("description", "")
    if not isinstance(description, str):
        raise ScenarioError("description", "must be a string")

    sysd = _keys(d["system"], "system", {"A", "B"}, {"A", "B"})
    A = _per_mode(sysd["A"], "system.A", None, None, None, "n_x x n_x matrix")
    if A.shape[1] != A.shape[2]:
        raise ScenarioError("system.A", f"each A_p must be square, got {A.shape[1]}x{A.shape[2]}")
    m, n_x = A.shape[0], A.shape[1]
    if m > 255:
        raise ScenarioError("system.A", "at most 255 modes (modes travel as uint8)")
    B = _per_mode(sysd["B"], "system.B", m, n_x, None, "n_x x n_u matrix")
    n_u = B.shape[2]

    ctl = _keys(d["controller"], "controller", {"K", "xbar0", "P"}, {"K"})
    K = _per_mode(ctl["K"], "controller.K", m, n_u, n_x, "n_u x n_x gain")
    xbar0 = _vector(ctl["xbar0"], "controller.xbar0", n_x) if "xbar0" in ctl else np.zeros(n_x)
    P = None
    if "P" in ctl:
        P = _per_mode(ctl["P"], "controller.P", m, None, None, "square matrix")
        if P.shape[1] != P.shape[2] or P.shape[1] not in (n_x, 2 * n_x):
            raise ScenarioError("controller.P", f"each P_p must be n_x x n_x (V on x) or 2n_x x 2n_x (V on "
                                                f"[x; xbar], Theorem 1), n_x = {n_x}; got {P.shape[1]}x{P.shape[2]}")
        for i, pm in enumerate(P):
            if not np.allclose(pm, pm.T, rtol=1e-9, atol=1e-12) or np.linalg.eigvalsh((pm + pm.T) / 2).min() <= 0:
                raise ScenarioError(f"controller.P[{i}]", "must be symmetric positive definite")

    att = _keys(d["attack"], "attack", {"alpha_bar", "beta_bar", "gamma", "dependent", "generator",
                                        "constant", "bound_form", "dos", "deception"},
                {"alpha_bar", "beta_bar", "gamma"})
    alpha = _number(att["alpha_bar"], "attack.alpha_bar", 0.0, 1.0)
    beta = _number(att["beta_bar"], "attack.beta_bar", 0.0, 1.0)
    gamma = _number(att["gamma"], "attack.gamma", 0.0)
    dependent = _bool(att.get("dependent", False), "attack.dependent")
    if dependent and alpha + beta > 1.0:
        raise ScenarioError("attack.alpha_bar",
                            f"dependent attacks need alpha_bar + beta_bar <= 1, got {alpha} + {beta}")
    generator = _choice(att.get("generator", "ball"), "attack.generator", DECEPTION_GENERATORS)
    bound_form = _choice(att.get("bound_form", "gamma"), "attack.bound_form", BOUND_FORMS)
    constant = None
    if generator == "constant":
        if "constant" not in att:
            raise ScenarioError("attack.constant", "is required when attack.generator is 'constant'")
        cvec = _vector(att["constant"], "attack.constant", n_x)
        bound = gamma if bound_form == "gamma" else gamma**2
        if float(np.linalg.norm(cvec)) > bound * (1 + 1e-12):
            raise ScenarioError("attack.constant",
                                f"norm {np.linalg.norm(cvec):.6g} exceeds the deception bound {bound:.6g}")
        constant = tuple(float(v) for v in cvec)
    elif "constant" in att:
        raise ScenarioError("attack.constant", "is only allowed with attack.generator: constant")
    if generator == "adaptive" and P is None:
        raise ScenarioError("controller.P", "is required with attack.generator: adaptive (the V(x) = x^T P_p x "
                                            "it attacks); `rsw design SCENARIO --write OUT` writes it")
    dos = _dos(att.get("dos", {}), beta, dependent)
    steps_hint = d.get("steps") if isinstance(d.get("steps"), int) else None
    deception = _deception(att.get("deception", {}), dependent, steps_hint)
    attack = AttackSpec(alpha, beta, gamma, dependent, generator, constant, bound_form, dos, deception)

    sw = _keys(d.get("switching", {}), "switching", {"law", "kind", "dwell", "dwell_max", "initial_mode"}, set())
    law = _choice(sw.get("law", "time"), "switching.law", LAWS)
    kind = _choice(sw.get("kind", "periodic"), "switching.kind", SWITCHING_KINDS)
    dwell = _integer(sw.get("dwell", 10), "switching.dwell", 1)
    dwell_max = None
    if kind == "random":
        dwell_max = _integer(sw.get("dwell_max", 2 * dwell), "switching.dwell_max", dwell)
    elif "dwell_max" in sw:
        raise ScenarioError("switching.dwell_max", "is only allowed with switching.kind: random")
    initial_mode = _integer(sw.get("initial_mode", 1), "switching.initial_mode", 1, m)
    switching = SwitchingSpec(law, kind, dwell, dwell_max, initial_mode)

    x0 = _vector(d["x0"], "x0", n_x)
    steps = _integer(d["steps"], "steps", 1, MAX_STEPS)
    seed = _integer(d.get("seed", 0), "seed", 0, 2**63 - 1)
    sample_time = _number(d.get("sample_time", 1.0), "sample_time", 0.0, lo_open=True)

    des = _keys(d.get("design", {}), "design", {"rho_s", "rho_u", "mu", "alpha_bar", "beta_bar"}, set())
    design = DesignSpec(
        rho_s=_number(des["rho_s"], "design.rho_s", 0.0, 1.0, lo_open=True) if "rho_s" in des else None,
        rho_u=_number(des["rho_u"], "design.rho_u", 0.0, lo_open=True) if "rho_u" in des else None,
        mu=_number(des["mu"], "design.mu", 1.0) if "mu" in des else None,
        alpha_bar=_number(des["alpha_bar"], "design.alpha_bar", 0.0, 1.0) if "alpha_bar" in des else None,
        beta_bar=_number(des["beta_bar"], "design.beta_bar", 0.0, 1.0) if "beta_bar" in des else None,
    )
    mon = _keys(d.get("monitor", {}), "monitor", {"window", "z", "alarm_z", "min_samples", "tol"}, set())
    monitor = MonitorParams(
        window=_integer(mon.get("window", 100), "monitor.window", 1, 1_000_000),
        z=_number(mon.get("z", 1.96), "monitor.z", 0.0, lo_open=True),
        alarm_z=_number(mon.get("alarm_z", 4.0), "monitor.alarm_z", 0.0, lo_open=True),
        min_samples=_integer(mon.get("min_samples", 30), "monitor.min_samples", 1),
        tol=_number(mon.get("tol", 1e-9), "monitor.tol", 0.0, lo_open=True))
    st = _keys(d.get("stated", {}), "stated", _STATED, set())
    stated = {k: _number(v, f"stated.{k}", 0.0) for k, v in st.items()}
    if "tau_d_star" in stated and dwell < stated["tau_d_star"]:
        raise ScenarioError("switching.dwell",
                            f"dwell {dwell} is shorter than the scenario's tau_d* = {stated['tau_d_star']}; "
                            f"the guarantee needs dwell >= tau_d*")
    supervisor = None
    if "supervisor" in d:
        sup = _keys(d["supervisor"], "supervisor", {"Q", "mu", "tau_d2", "threshold"}, {"Q", "mu"})
        Q = _per_mode(sup["Q"], "supervisor.Q", m, n_x, n_x, "n_x x n_x matrix")
        for i, q in enumerate(Q):
            if not np.allclose(q, q.T, rtol=1e-9, atol=1e-12) or np.linalg.eigvalsh((q + q.T) / 2).min() <= 0:
                raise ScenarioError(f"supervisor.Q[{i}]", "must be symmetric positive definite")
        supervisor = SupervisorParams(
            Q=Q, mu=_number(sup["mu"], "supervisor.mu", 1.0),
            tau_d2=_integer(sup.get("tau_d2", 0), "supervisor.tau_d2", 0),
            threshold=_number(sup["threshold"], "supervisor.threshold", 0.0) if "threshold" in sup else None)
    if law != "time":
        if supervisor is None:
            raise ScenarioError("supervisor", f"is required with switching.law: {law} (Q_p of Theorem 3, mu)")
        if kind != "periodic":
            raise ScenarioError("switching.kind", f"must be periodic with switching.law: {law}")
    warn = d.get("warnings", [])
    if not isinstance(warn, list) or not all(isinstance(w, str) for w in warn):
        raise ScenarioError("warnings", "must be a list of strings")
    return Scenario(name=name, A=A, B=B, K=K, x0=x0, xbar0=xbar0, attack=attack, switching=switching,
                    steps=steps, seed=seed, sample_time=sample_time, description=description,
                    design=design, stated=stated, supervisor=supervisor, warnings=tuple(warn), P=P,
                    monitor=monitor)


def _dos(data: Any, beta: float, dependent: bool) -> DosSpec:
    where = "attack.dos"
    keys = {"model", "burst", "window", "max_intervals", "max_steps", "length", "placement", "start_prob"}
    ds = _keys(data, where, keys, set())
    model = _choice(ds.get("model", "bernoulli"), f"{where}.model", DOS_MODELS)
    per_model = DOS_PARAMS
    for key in ds:
        if key != "model" and key not in per_model[model]:
            allowed = ", ".join(sorted(per_model[model])) or "none"
            raise ScenarioError(f"{where}.{key}",
                                f"is not a parameter of DoS model {model!r} (its parameters: {allowed})")
    if dependent and model != "bernoulli":
        raise ScenarioError("attack.dependent", f"dependent attacks split one Bernoulli draw; DoS model {model!r} "
                                                "needs attack.dependent: false")
    if model == "bernoulli":
        return DosSpec()
    if model == "gilbert_elliott":
        if "burst" not in ds:
            raise ScenarioError(f"{where}.burst", "is required with model gilbert_elliott (mean burst length, steps)")
        if beta >= 1.0:
            raise ScenarioError("attack.beta_bar", "must be < 1 with DoS model gilbert_elliott (the good state "
                                                   "must be reachable)")
        least = max(1.0, beta / (1.0 - beta))
        burst = _number(ds["burst"], f"{where}.burst", least)
        return DosSpec(model=model, burst=burst)
    for key in ("window", "max_intervals", "max_steps", "length"):
        if key not in ds:
            raise ScenarioError(f"{where}.{key}", "is required with model budgeted")
    window = _integer(ds["window"], f"{where}.window", 1, 1_000_000)
    max_steps = _integer(ds["max_steps"], f"{where}.max_steps", 0, window)
    spec = DosSpec(model=model, window=window,
                   max_intervals=_integer(ds["max_intervals"], f"{where}.max_intervals", 0, window),
                   max_steps=max_steps, length=_integer(ds["length"], f"{where}.length", 1, window),
                   placement=_choice(ds.get("placement", "after_switch"), f"{where}.placement", PLACEMENTS))
    if spec.placement == "random":
        if "start_prob" not in ds:
            raise ScenarioError(f"{where}.start_prob", "is required with placement random")
        return DosSpec(**{**vars(spec), "start_prob": _number(ds["start_prob"], f"{where}.start_prob", 0.0, 1.0)})
    if "start_prob" in ds:
        raise ScenarioError(f"{where}.start_prob", "is only allowed with placement random")
    return spec


def _deception(data: Any, dependent: bool, steps: int | None) -> DeceptionSpec:
    where = "attack.deception"
    ds = _keys(data, where, {"model", "record_from", "window", "start", "duration"}, set())
    model = _choice(ds.get("model", "bernoulli"), f"{where}.model", DECEPTION_MODELS)
    if model == "bernoulli":
        for key in ds:
            if key != "model":
                raise ScenarioError(f"{where}.{key}", "is only a parameter of deception model 'replay'")
        return DeceptionSpec()
    if dependent:
        raise ScenarioError("attack.dependent", "replay is not a Bernoulli deception; needs attack.dependent: false")
    for key in ("record_from", "window", "start"):
        if key not in ds:
            raise ScenarioError(f"{where}.{key}", "is required with model replay")
    record_from = _integer(ds["record_from"], f"{where}.record_from", 0)
    window = _integer(ds["window"], f"{where}.window", 1)
    start = _integer(ds["start"], f"{where}.start", record_from + window)
    duration = _integer(ds["duration"], f"{where}.duration", 1) if ds.get("duration") is not None else None
    if steps is not None and start >= steps:
        raise ScenarioError(f"{where}.start", f"replay would start at step {start}, after the run's {steps} steps")
    return DeceptionSpec(model=model, record_from=record_from, window=window, start=start, duration=duration)


def builtin_names() -> list[str]:
    root = resources.files("rsw_core") / "builtin"
    return sorted(p.name[:-5] for p in root.iterdir() if p.name.endswith(".yaml"))


def load(spec: str) -> Scenario:
    """Load a built-in scenario by name, or a YAML file by path."""
    if spec in builtin_names():
        text = (resources.files("rsw_core") / "builtin" / f"{spec}.yaml").read_text()
        return from_text(text, source=f"built-in '{spec}'")
    path = Path(spec)
    if not path.exists():
        raise ScenarioError("<file>", f"'{spec}' is neither a built-in scenario "
                                      f"({', '.join(builtin_names())}) nor an existing file")
    try:
        text = path.read_text()
    except (OSError, UnicodeDecodeError) as exc:
        raise ScenarioError("<file>", f"cannot read '{spec}': {exc}") from None
    return from_text(text, source=str(path))


def from_text(text: str, source: str = "<text>") -> Scenario:
    if not text.strip():
        raise ScenarioError("<file>", f"{source} is empty")
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        raise ScenarioError("<file>", f"{source} is not valid YAML: {exc}") from None
    return from_dict(copy.deepcopy(data))
