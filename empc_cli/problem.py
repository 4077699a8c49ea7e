"""The MPC problem as typed, immutable data (what a YAML file means).

Everything here is resolved: no expressions, no defaults left open, the
terminal weight already computed when it was given as ``lqr``. Built by
:func:`empc_cli.loader.load_problem` from YAML, or directly from Python.

The MPC problem (LTI, 2-norm) a :class:`Problem` denotes is::

    min   Σ_{k=0}^{N-1} [ ‖x_k − r_x‖²_Q + ‖y_k − r_y‖²_Qy + ‖u_k − r_u‖²_R + ‖Δu_k‖²_RΔ ]
          + ‖x_N − r_x‖²_P                      (‖v‖²_W = v'Wv, no ½ factor)
    s.t.  x_{k+1} = A x_k + B u_k + f,   y_k = C x_k + D u_k,   Δu_k = u_k − u_{k−1}
          bounds on x_k, u_k, y_k, Δu_k and rows Ex x_k + Eu u_k ≤ e, each for
          its own step range k ∈ [first, last]
          x_0 = x (measured), u_{−1} = u_prev (a parameter in Δu formulations)

With ``objective.norm`` 1 or ∞ every squared term ‖v‖²_W becomes ‖W v‖_1
or ‖W v‖_∞ (W any m×n matrix, as in MPT). A :class:`PWAModel` replaces the
dynamics by the mode whose domain contains (x_k, u_k); binary and integer
inputs (:attr:`Problem.input_kinds`) restrict u_k to {0, 1} or to integers.
Each penalty term applies at the steps of its own :class:`Penalty` (default
0..N−1). θ = [x_0, u_prev (Δu formulations only), free references...] in
:attr:`Problem.parameters` order.
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass, field

import numpy as np

from .arrays import as_matrix, as_vector, freeze
from .errors import DimensionError


@dataclass(frozen=True)
class StepRange:
    """Inclusive range of prediction steps ``first..last`` (resolved integers)."""

    first: int
    last: int

    def steps(self) -> range:
        return range(self.first, self.last + 1)


@dataclass(frozen=True)
class LTIModel:
    """``x⁺ = A x + B u + f``, ``y = C x + D u``, sampled every ``Ts`` seconds."""

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray
    f: np.ndarray
    Ts: float | None
    state_names: tuple
    input_names: tuple
    output_names: tuple

    @classmethod
    def create(cls, A, B, C=None, D=None, f=None, Ts=None, state_names=None, input_names=None, output_names=None):
        A = as_matrix(A, name="model.A")
        nx = A.shape[0]
        A = as_matrix(A, nx, nx, name="model.A")
        B = as_matrix(B, nx, None, name="model.B")
        nu = B.shape[1]
        C = np.eye(nx) if C is None else as_matrix(C, None, nx, name="model.C")
        ny = C.shape[0]
        D = np.zeros((ny, nu)) if D is None else as_matrix(D, ny, nu, name="model.D")
        f = np.zeros(nx) if f is None else as_vector(f, nx, name="model.f")
        sn = tuple(state_names) if state_names is not None else tuple(f"x{i + 1}" for i in range(nx))
        un = tuple(input_names) if input_names is not None else tuple(f"u{i + 1}" for i in range(nu))
        yn = tuple(output_names) if output_names is not None else tuple(f"y{i + 1}" for i in range(ny))
        for label, names, n in (("states", sn, nx), ("inputs", un, nu), ("outputs", yn, ny)):
            if len(names) != n:
                raise DimensionError(f"model.{label}: expected {n} names, got {len(names)}")
        return cls(freeze(A), freeze(B), freeze(C), freeze(D), freeze(f), Ts, sn, un, yn)

    @property
    def n_x(self) -> int:
        return self.A.shape[0]

    @property
    def n_u(self) -> int:
        return self.B.shape[1]

    @property
    def n_y(self) -> int:
        return self.C.shape[0]


@dataclass(frozen=True)
class Mode:
    """One mode of a PWA model: ``x⁺ = A x + B u + f``, ``y = C x + D u``,
    valid on its domain ``Ex x + Eu u ≤ e`` (in the state-input space)."""

    A: np.ndarray
    B: np.ndarray
    f: np.ndarray
    C: np.ndarray
    D: np.ndarray
    Ex: np.ndarray
    Eu: np.ndarray
    e: np.ndarray
    name: str = ""

    def contains(self, x: np.ndarray, u: np.ndarray, tol: float = 1e-9) -> bool:
        """Whether (x, u) lies in this mode's domain."""
        return bool(np.all(self.Ex @ x + self.Eu @ u <= self.e + tol))


@dataclass(frozen=True)
class PWAModel:
    """Piecewise-affine model: the :class:`Mode` whose domain contains (x_k, u_k) applies.

    Domains must not overlap (except on boundaries) and together cover the
    state-input set the constraints allow; the loader checks both. With
    ``partial`` (``model.domains: partial``) they need not cover it: the
    domains are then also constraints, (x_k, u_k) must lie in one of them at
    every step k = 0..N−1, and outside all of them the problem is infeasible.
    """

    modes: tuple
    Ts: float | None
    state_names: tuple
    input_names: tuple
    output_names: tuple
    partial: bool = False

    @property
    def n_x(self) -> int:
        return self.modes[0].A.shape[0]

    @property
    def n_u(self) -> int:
        return self.modes[0].B.shape[1]

    @property
    def n_y(self) -> int:
        return self.modes[0].C.shape[0]


def model_modes(model) -> tuple:
    """The model as a tuple of :class:`Mode`: a PWA model's modes, or an LTI model as one mode without domain rows."""
    if isinstance(model, LTIModel):
        nx, nu = model.n_x, model.n_u
        return (Mode(model.A, model.B, model.f, model.C, model.D, np.zeros((0, nx)), np.zeros((0, nu)),
                     np.zeros(0), name="lti"),)
    return tuple(model.modes)


@dataclass(frozen=True)
class Bounds:
    """``lb ≤ v_k ≤ ub`` for k in ``steps`` (±inf where a side is unbounded)."""

    lb: np.ndarray
    ub: np.ndarray
    steps: StepRange


@dataclass(frozen=True)
class Polytope:
    """General constraint ``Ex x_k + Eu u_k ≤ e`` for k in ``steps``."""

    Ex: np.ndarray
    Eu: np.ndarray
    e: np.ndarray
    steps: StepRange


@dataclass(frozen=True)
class Constraints:
    """All constraints; ``None`` where a signal is unconstrained."""

    states: Bounds | None = None
    inputs: Bounds | None = None
    outputs: Bounds | None = None
    delta_u: Bounds | None = None
    polytopes: tuple = ()


@dataclass(frozen=True)
class Penalty:
    """``Σ_{k ∈ steps} (v_k − r)' W (v_k − r)`` (norm 2) or ``Σ ‖W (v_k − r)‖_p`` (norm 1, ∞).

    ``reference`` is a fixed vector (zeros when none was given) unless
    ``free`` is true, in which case r is part of θ (constant over the horizon).
    """

    weight: np.ndarray
    steps: StepRange
    reference: np.ndarray
    free: bool = False


@dataclass(frozen=True)
class Objective:
    """Stage penalties on states, outputs, inputs and Δu, and the terminal weight.

    ``norm`` is 2 (quadratic terms v'Wv), 1 or ``math.inf`` (terms ‖Wv‖_1,
    ‖Wv‖_∞ with W of shape m×n). ``terminal`` weighs ``x_N − r_x`` (r_x the state reference); ``terminal_source``
    records whether it was ``"given"`` or computed as ``"lqr"`` (discrete Riccati).
    """

    norm: int = 2
    states: Penalty | None = None
    outputs: Penalty | None = None
    inputs: Penalty | None = None
    delta_u: Penalty | None = None
    terminal: np.ndarray | None = None
    terminal_source: str | None = None


@dataclass(frozen=True)
class Parameter:
    """One entry of θ.

    ``kind`` is ``"state"`` (index into x), ``"input_prev"`` (index into u),
    ``"reference"`` with ``signal`` one of ``"states"``, ``"outputs"``,
    ``"inputs"`` and ``index`` into that signal, or ``"signal"``: a measured
    quantity that enters the problem only through
    :attr:`Problem.initial_state` (``index`` is then its position in θ).
    ``integer`` parameters take integer values only (``type: integer``).
    """

    name: str
    lb: float
    ub: float
    kind: str
    index: int
    signal: str = ""
    unit: str = ""
    integer: bool = False


@dataclass(frozen=True, eq=False)
class Problem:
    """A fully resolved MPC problem (see the module docstring for its math).

    ``model`` is an :class:`LTIModel` or a :class:`PWAModel`; ``input_kinds``
    gives ``"continuous"``, ``"binary"`` or ``"integer"`` per input (empty: all
    continuous); ``state_kinds`` ``"continuous"`` or ``"integer"`` per state
    (empty: all continuous; an integer state's update maps integer states and
    inputs to an integer, which the loader checks).

    ``initial_state`` (``None``: x_0 is the state parameters) is ``(M, m)``
    with x_0 = M θ + m, from the file's ``initial_state`` expressions: the
    law is then computed in the model's coordinates but parameterised by the
    measured signals of θ (e.g. x_0 = [p − p_ref, v] with θ = (p, v, p_ref)).

    Compared and hashed by identity (it holds arrays); ``source_sha256`` identifies the file.
    """

    name: str
    model: LTIModel
    constraints: Constraints
    objective: Objective
    horizon: int
    parameters: tuple
    source: str = ""
    source_sha256: str = ""
    description: str = ""
    extra: dict = field(default_factory=dict)
    input_kinds: tuple = ()
    state_kinds: tuple = ()
    initial_state: tuple | None = None
    backend: str = ""

    # -- classification ------------------------------------------------------
    @property
    def hybrid(self) -> bool:
        """PWA dynamics or binary/integer inputs: a mixed-integer problem."""
        return isinstance(self.model, PWAModel) or any(k != "continuous" for k in self.input_kinds)

    @property
    def kind(self) -> str:
        """``"lti-quadratic"``, ``"lti-linear"``, ``"hybrid-quadratic"`` or ``"hybrid-linear"``.

        Plugins declare the kinds they accept in ``Capabilities.problems``.
        """
        linear = self.objective.norm != 2
        return f"{'hybrid' if self.hybrid else 'lti'}-{'linear' if linear else 'quadratic'}"

    # -- derived -------------------------------------------------------------
    @property
    def delta_u_form(self) -> bool:
        """True when Δu is bounded or penalised: u_prev is then a parameter."""
        return any(p.kind == "input_prev" for p in self.parameters)

    @property
    def theta_names(self) -> tuple:
        return tuple(p.name for p in self.parameters)

    @property
    def theta_lb(self) -> np.ndarray:
        return np.array([p.lb for p in self.parameters], dtype=float)

    @property
    def theta_ub(self) -> np.ndarray:
        return np.array([p.ub for p in self.parameters], dtype=float)

    @property
    def theta_integer(self) -> np.ndarray:
        """Per entry of θ, whether it takes integer values only."""
        return np.array([bool(p.integer) for p in self.parameters], dtype=bool)

    @property
    def n_theta(self) -> int:
        return len(self.parameters)

    def split_theta(self, theta) -> dict:
        """Split θ into ``x0``, ``u_prev`` and the references ``r_states``, ``r_outputs``, ``r_inputs``.

        Fixed references come from the objective; free ones from θ.
        """
        theta = as_vector(theta, self.n_theta, name="theta")
        m = self.model
        out = {"x0": np.zeros(m.n_x), "u_prev": np.zeros(m.n_u)}
        for sig, n in (("states", m.n_x), ("outputs", m.n_y), ("inputs", m.n_u)):
            pen = getattr(self.objective, sig)
            out[f"r_{sig}"] = np.array(pen.reference, dtype=float) if pen is not None else np.zeros(n)
        if self.initial_state is not None:
            M, m0 = self.initial_state
            out["x0"] = np.asarray(M, float) @ theta + np.asarray(m0, float)
        for value, p in zip(theta, self.parameters):
            if p.kind == "signal":
                continue
            if p.kind == "state":
                out["x0"][p.index] = value
            elif p.kind == "input_prev":
                out["u_prev"][p.index] = value
            else:
                out[f"r_{p.signal}"][p.index] = value
        return out

    def theta_maps(self) -> dict:
        """Affine maps from θ to ``x0``, ``u_prev``, ``r_states``, ``r_outputs``, ``r_inputs``.

        ``{key: (M, m)}`` with ``split_theta(θ)[key] == M @ θ + m`` for every θ,
        built from :meth:`split_theta` itself (its value at 0 and at each unit
        vector), so every consumer shares exactly the data model's semantics.
        """
        p = self.n_theta
        base = self.split_theta(np.zeros(p))
        maps = {}
        for key, m in base.items():
            M = np.zeros((m.shape[0], p))
            for i in range(p):
                e = np.zeros(p)
                e[i] = 1.0
                M[:, i] = self.split_theta(e)[key] - m
            maps[key] = (M, np.array(m, dtype=float))
        return maps


def penalty_value(e: np.ndarray, W: np.ndarray, norm) -> float:
    """One cost term: ``e'We`` (norm 2), ``‖We‖_1`` or ``‖We‖_∞`` (norm 1, ∞)."""
    if norm == 2:
        return float(e @ W @ e)
    We = W @ e
    if not We.size:
        return 0.0
    return float(np.abs(We).sum()) if norm == 1 else float(np.abs(We).max())


def sha256_bytes(data: bytes) -> str:
    """Hex SHA-256 of a file's bytes (the ``SOURCE_SHA256`` of exports)."""
    return hashlib.sha256(data).hexdigest()
