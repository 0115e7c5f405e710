"""Scenario files: parse, validate and resolve a run's full description.

A scenario is YAML. Every field is checked here, once, with a message that names the field,
says what was wrong and what is allowed; nodes and tools only ever see a valid Scenario.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from rsw_core import attack_models, detect
from rsw_core.attack_models import Params, ParseContext
from rsw_core.bounds import alpha_given_delivery
from rsw_core.fields import ScenarioError as ScenarioError  # re-exported: every caller catches it from here
from rsw_core.fields import boolean as _bool
from rsw_core.fields import choice as _choice
from rsw_core.fields import integer as _integer
from rsw_core.fields import keys as _keys
from rsw_core.fields import number as _number
from rsw_core.fields import per_mode as _per_mode
from rsw_core.fields import vector as _vector
from rsw_core.linalg import Array
from rsw_core.monitor import MonitorSpec
from rsw_core.noise import NoiseSpec
from rsw_core.supervisor import SupervisorSpec

DECEPTION_GENERATORS = ("ball", "sphere", "worst_case", "constant", "adaptive")
BOUND_FORMS = ("gamma", "gamma_squared")
SWITCHING_KINDS = ("periodic", "random")
LAWS = ("time", "state", "mixed")
MAX_STEPS = 10_000_000


@dataclass(frozen=True)
class AttackSpec:
    """The attack section: Bernoulli rates (probabilities per step), the deception bound, the models."""

    alpha_bar: float
    beta_bar: float
    gamma: float
    dependent: bool = False
    generator: str = "ball"
    constant: tuple[float, ...] | None = None
    # The paper prints ||x_a|| <= gamma^2 but its proofs use x_a^T x_a <= gamma^2, i.e.
    # ||x_a|| <= gamma; "gamma" is the default, "gamma_squared" reproduces the print.
    bound_form: str = "gamma"
    # The DoS and deception models' typed parameters (see rsw_core.attack_models); .model is the name.
    dos: Params = field(default_factory=lambda: attack_models.default_params("dos"))
    deception: Params = field(default_factory=lambda: attack_models.default_params("deception"))

    @property
    def bound(self) -> float:
        """The deception bound on ||x_a|| in force: gamma, or gamma^2 under bound_form gamma_squared."""
        return self.gamma if self.bound_form == "gamma" else self.gamma**2


@dataclass(frozen=True)
class SwitchingSpec:
    """The switching section: law (time, state, mixed), kind, dwell [steps], 1-based initial mode."""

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
class DetectorParams:
    """The residual detector the controller node hosts (rsw_core.detect); `rsw detect` calibrates threshold."""

    kind: str
    threshold: float
    window: int = detect.DEFAULT_WINDOW
    bias: float | None = None


@dataclass(frozen=True)
class DesignSpec:
    """The design section: decay rate rho_s, growth rate rho_u (per step), jump bound mu, design rates."""

    rho_s: float | None = None
    rho_u: float | None = None
    mu: float | None = None
    # The attack rates the gains were designed for (None: the attack's own alpha_bar, beta_bar).
    alpha_bar: float | None = None
    beta_bar: float | None = None


@dataclass(frozen=True)
class Scenario:
    """One validated scenario: system, gains, attack, switching and run length (steps, sample_time [s])."""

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
    # Process and measurement noise (rsw_core.noise); the default is the paper's noise-free loop.
    noise: NoiseSpec = field(default_factory=NoiseSpec)
    # A residual detector hosted in the controller node (needs noise); None: none, as before.
    detector: DetectorParams | None = None

    def detector_spec(self) -> detect.Detector | None:
        """The hosted detector, or None."""
        d = self.detector
        return None if d is None else detect.make(d.kind, d.threshold, self.n_x, d.window, d.bias)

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

    @property
    def strategy_law(self) -> bool:
        """Whether the controller follows the packet's strategy (state and mixed laws) or u = K x̄ (time law)."""
        return self.supervisor_spec() is not None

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
        """m, the number of modes."""
        return int(self.A.shape[0])

    @property
    def n_x(self) -> int:
        """n_x, the state dimension."""
        return int(self.A.shape[1])

    @property
    def n_u(self) -> int:
        """n_u, the input dimension."""
        return int(self.B.shape[2])

    def with_overrides(self, steps: int | None = None, seed: int | None = None, law: str | None = None) -> Scenario:
        """A copy with steps, seed or switching law replaced, validated again."""
        data = self.to_dict()
        if law is not None:
            data["switching"]["law"] = law
        if steps is not None:
            data["steps"] = steps
        if seed is not None:
            data["seed"] = seed
        return from_dict(data)

    def to_dict(self) -> dict[str, Any]:
        """The scenario as its YAML file would hold it (from_dict(to_dict()) gives it back)."""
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
        blocks: tuple[tuple[attack_models.Kind, Params], ...] = (("dos", self.attack.dos),
                                                                 ("deception", self.attack.deception))
        for kind, params in blocks:
            block = attack_models.block_to_dict(kind, params)
            if block is not None:
                attack[kind] = block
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
        if self.noise.active:
            out["noise"] = {k: v.tolist() for k, v in (("process", self.noise.process),
                                                       ("measurement", self.noise.measurement)) if v is not None}
        if self.detector is not None:
            out["detector"] = {k: v for k, v in vars(self.detector).items() if v is not None}
        if self.warnings:
            out["warnings"] = list(self.warnings)
        return out

    def to_yaml(self) -> str:
        """``to_dict`` as YAML, in the file's key order."""
        return yaml.safe_dump(self.to_dict(), sort_keys=False, default_flow_style=None)


# ---------------------------------------------------------------- parsing

_TOP = {"name", "description", "sample_time", "system", "controller", "attack", "switching",
        "x0", "steps", "seed", "design", "stated", "supervisor", "warnings", "monitor", "noise",
        "detector"}
_STATED = {"tau_d_star", "epsilon", "psi", "ell"}


def from_dict(data: Any) -> Scenario:
    """Validate parsed YAML (untyped) into a Scenario; a ScenarioError names the first bad field."""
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
    steps_hint = d.get("steps") if isinstance(d.get("steps"), int) else None
    ctx = ParseContext(alpha_bar=alpha, beta_bar=beta, dependent=dependent, steps=steps_hint)
    dos = attack_models.parse_block("dos", att.get("dos", {}), ctx)
    deception = attack_models.parse_block("deception", att.get("deception", {}), ctx)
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
    noise = _noise(d.get("noise", {}), m, n_x)
    detector = None
    if "detector" in d:
        det = _keys(d["detector"], "detector", {"kind", "threshold", "window", "bias"}, {"kind", "threshold"})
        detector = DetectorParams(
            kind=_choice(det["kind"], "detector.kind", detect.DETECTORS),
            threshold=_number(det["threshold"], "detector.threshold", 0.0, lo_open=True),
            window=_integer(det.get("window", detect.DEFAULT_WINDOW), "detector.window", 1, 100_000),
            bias=_number(det["bias"], "detector.bias", 0.0, lo_open=True) if det.get("bias") is not None else None)
        if not noise.active:
            raise ScenarioError("detector", "needs a noise block (noise.process and/or noise.measurement): on the "
                                            "noise-free loop the online monitor's residual test is exact")
        detect.ResidualModel(A, B, noise.process, noise.measurement)  # a singular residual covariance is refused
    warn = d.get("warnings", [])
    if not isinstance(warn, list) or not all(isinstance(w, str) for w in warn):
        raise ScenarioError("warnings", "must be a list of strings")
    return Scenario(name=name, A=A, B=B, K=K, x0=x0, xbar0=xbar0, attack=attack, switching=switching,
                    steps=steps, seed=seed, sample_time=sample_time, description=description,
                    design=design, stated=stated, supervisor=supervisor, warnings=tuple(warn), P=P,
                    monitor=monitor, noise=noise, detector=detector)


def _noise(data: Any, m: int, n_x: int) -> NoiseSpec:
    """noise: {process: W_p per mode, measurement: V_p per mode}, each symmetric positive semidefinite."""
    nd = _keys(data, "noise", {"process", "measurement"}, set())
    covs: dict[str, Array] = {}
    for key in ("process", "measurement"):
        if key not in nd:
            continue
        where = f"noise.{key}"
        cov = _per_mode(nd[key], where, m, n_x, n_x, "n_x x n_x covariance")
        for i, c in enumerate(cov):
            scale = max(1.0, float(np.abs(c).max()))
            if not np.allclose(c, c.T, rtol=1e-9, atol=1e-12):
                raise ScenarioError(f"{where}[{i}]", "must be symmetric (a covariance matrix)")
            low = float(np.linalg.eigvalsh((c + c.T) / 2).min())
            if low < -1e-12 * scale:
                raise ScenarioError(f"{where}[{i}]", f"must be positive semidefinite (a covariance matrix); its "
                                                     f"smallest eigenvalue is {low:.6g}")
        covs[key] = cov
    return NoiseSpec(process=covs.get("process"), measurement=covs.get("measurement"))


def builtin_names() -> list[str]:
    """The built-in scenarios' names (rsw_core/builtin/*.yaml)."""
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
    """Parse and validate a scenario's YAML text; ``source`` names it in errors."""
    if not text.strip():
        raise ScenarioError("<file>", f"{source} is empty")
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        raise ScenarioError("<file>", f"{source} is not valid YAML: {exc}") from None
    return from_dict(copy.deepcopy(data))
