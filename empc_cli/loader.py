"""Read a YAML problem file into a resolved :class:`~empc_cli.problem.Problem`.

Entry points: :func:`load_problem` (a path), :func:`load_problem_text` (YAML
text) and :func:`problem_from_dict` (plain Python data, no YAML). Whatever the
input, the only exception that escapes is :class:`ProblemFileError`, rendered
on one line as ``<file>:<line>: <field path>: <message>``.

The format is documented by ``problems/drone.yaml``,
``problems/double_integrator.yaml``, ``problems/double_integrator_inf.yaml``
(∞-norm) and ``problems/flappy.yaml`` (PWA model, binary input). Summary::

    name: drone              # optional, [A-Za-z_][A-Za-z0-9_]*; default: the file stem
    description: "..."       # optional
    constants: {K1: 92.88}   # optional; usable in every numeric entry
    model:     {sampling_time, A*, B*, C, D, f, states, inputs, outputs}
           or {sampling_time, modes*: [{name, A*, B*, f, C, D,
                  domain*: {states: {min, max}, inputs: {min, max},
                            polytopes: [{states, inputs, rhs}]}}, ...],
                domains: cover | partial, states, inputs, outputs}
               inputs items: u | {name: u, type: continuous | binary | integer, unit: ...}
               states items: x | {name: x, type: continuous | integer, unit: ...}
    constraints: {states, inputs, outputs, delta_u: {min, max, steps}, polytopes: [{states, inputs, rhs, steps}]}
    objective*: {norm: 2 | 1 | inf, states|outputs|inputs: {weight*, reference, steps}, delta_u: {weight*, steps},
                 terminal: lqr | none | {weight*}}
    horizon*: 5              # integer 1..200
    parameters*: {<θ name>: [lo, hi] | {min: lo, max: hi, type: continuous | integer}, ...}
    initial_state: {<state>: "<affine expression of the parameters>", ...}
                             # optional: θ is then the parameters in file order and x_0 = M θ + m
    backend: reach           # optional: the backend `empc solve` uses unless --backend says otherwise
                                                       (* = required)

Rules (see the issue for the full text): numbers are int/float or a string
expression (``"1 - K2*Ts"``) evaluated safely by :mod:`empc_cli.expressions`
with the names ``pi``, ``e``, ``inf``, ``N`` and the constants. NaN is never
accepted, ``inf`` only in ``min``/``max``. Unknown keys, duplicate keys,
anchors/aliases, files over 1 MB (or not regular files), more than 100 000
YAML values, nesting deeper than 64 levels, matrices over 10⁶ entries (also
the implicit zero ``D`` and polytope blocks), finite numbers beyond ±1e15
(constants exempt), a state matrix whose powers A^k, k ≤ N, exceed 1e50, and
problems whose condensed program would exceed 10⁷ matrix entries are rejected.
θ = [states, ``<input>_prev`` (Δu form), ``<state>_ref``, ``<output>_ref``,
``<input>_ref`` (free references only)], in that order.

Conveniences beyond the issue's format (each deliberate):

1. A scalar where a vector is expected in ``min``/``max``/``reference`` is
   broadcast to every component (``min: -1``).
2. When ``model.C`` is omitted (C = I) and ``model.outputs`` too, the outputs
   are named after the states (y = x); otherwise the default is ``y1, y2, ...``.
3. The default ``name`` is the file stem with characters outside
   ``[A-Za-z0-9_]`` replaced by ``_`` (``my-plant.yaml`` → ``my_plant``;
   a leading digit gets a ``_`` prefix, a Python keyword a ``_`` suffix
   (``class_``), a ``__dunder__`` stem a ``problem`` prefix; ``problem``
   when there is no file). A ``name`` given explicitly must not be a Python
   keyword or a ``__dunder__`` name (it becomes a function name in generated code).
4. ``constants`` are evaluated in order: each may use the earlier ones and
   ``pi``, ``e``, ``N``; a constant must be finite (write ``inf`` directly in
   ``min``/``max``). Reserved, so not usable as constant names:
   ``pi e inf N free lqr none`` and Python keywords.
5. ``objective.terminal`` omitted, ``null`` or ``none`` all mean no terminal
   cost. ``lqr`` is rejected in Δu formulations (give a weight).
6. ``min``/``max`` may be given alone (the other side is unbounded).
7. A polytope may omit ``states`` or ``inputs`` (zero block); its default
   steps are 0..N−1 and its last step may be N only when its ``inputs``
   block is zero. Output bounds/penalties may reach step N only when D = 0.
8. Strict convexity is checked soundly rather than only "the weight on the
   optimisation variable is PD": every u_k, k = 0..N−1, must be reached by a
   positive definite ``inputs`` weight at step k or by a chain of positive
   definite ``delta_u`` weights from u_{-1} (a parameter) or from such a u_j.
   A Δu problem with only a Δu *constraint* and a PD input weight passes.
9. ``problem_from_dict`` also accepts tuples, numpy arrays and numpy scalars.
   A UTF-8 byte-order mark at the start of a file is ignored.
10. Units: ``{name: psi, unit: rad}`` items; a unit is at most 40 printable
    characters without quotes or backslashes. Units end up in
    ``Parameter.unit`` and in ``Problem.extra["units"]``
    (``{"states": (...), "inputs": (...), "outputs": (...)}``).
11. ``Parameter.signal`` is filled for every kind (``"states"`` for x_0
    entries, ``"inputs"`` for ``*_prev``), not only for references.
12. Names (problem, states, inputs, outputs, constants) are at most 64
    characters. YAML mapping keys are taken as their raw text; YAML scalars
    tagged as timestamps are read as text; every other non-core tag
    (``!!python/...``, ``!!binary``, ``!!set`` ...) is rejected.

Norms and hybrid problems:

13. ``norm`` is 2 (default), 1, or ∞ written ``inf``, ``"inf"``,
    ``infinity`` or ``.inf`` (stored as ``math.inf``). For 1/∞ each term is
    ‖W (v_k − r)‖_p of its own signal and step (the stage cost is a *sum* of
    norms, e.g. ‖x_k‖∞ + ‖u_k‖∞); W is any m×n matrix (a flat list: diagonal,
    a scalar: × I), no symmetry/definiteness required; the terminal weight
    is m×n_x; ``terminal: lqr`` needs norm 2 (and an LTI model); the
    strict-convexity check (note 8) applies to norm 2 only, and there only
    to the continuous inputs (binary/integer inputs are fixed per sequence).
14. ``Problem.input_kinds`` is always filled (``"continuous"`` by default).
    Binary inputs take values in {0, 1} (their bounds are implicitly [0, 1];
    ``Constraints.inputs`` is left as written); explicit input bounds must
    admit 0 or 1. Integer inputs need finite ``constraints.inputs`` bounds
    covering steps 0..N−1 that contain an integer.
15. ``model.modes`` (≥ 2, at most 64, with at most 1000 domain rows in all) gives a :class:`~empc_cli.problem.PWAModel`;
    ``A``/``B``/``C``/``D``/``f`` at model level are then rejected. All modes
    share n_x, n_u, n_y; C is given in every mode or in none (then C = I and
    the outputs default to the states); D and f default to zeros; names
    default to ``mode1, mode2, ...``. A domain becomes rows
    ``Ex x + Eu u ≤ e`` (see :mod:`empc_cli.pwa` for the row order); domains
    must be non-empty, must not overlap (only share boundaries) and must
    cover the reachable state/input box, per combination of the discrete
    input values (details in :mod:`empc_cli.pwa`).
"""

from __future__ import annotations

import keyword
import os
import re
from collections.abc import Mapping
from pathlib import Path

import numpy as np

from .errors import DimensionError, EmpcError, ProblemFileError
from .problem import Problem, sha256_bytes
from .schema import MAX_MATRIX_ENTRIES, MAX_NAME_LENGTH, _Ctx, _check_keys, _describe, _mapping, _name, _number
from .pwa import _check_hybrid
from .sections import _constraints, _model, _objective, _parameters
from .yamlsource import MAX_FILE_BYTES, compose_text, read_source

__all__ = ["load_problem", "load_problem_text", "problem_from_dict", "MAX_FILE_BYTES", "MAX_MATRIX_ENTRIES", "MAX_HORIZON"]

MAX_HORIZON = 200
#: Largest dense matrix of the condensed program (about: constraint rows × variables, or
#: stacked predictions × variables); beyond it ``empc solve`` would need gigabytes. See
#: :func:`_check_program_size`.
MAX_PROGRAM_ENTRIES = 10_000_000
RESERVED_CONSTANTS = frozenset({"pi", "e", "inf", "N", "free", "lqr", "none"})

_TOP_KEYS = ("name", "description", "constants", "model", "constraints", "objective", "horizon", "parameters",
             "initial_state", "backend")
_TOP_REQUIRED = ("model", "horizon", "objective", "parameters")


# ---------------------------------------------------------------------------
# public API
# ---------------------------------------------------------------------------
def load_problem(path) -> Problem:
    """Load the YAML problem file at ``path``.

    ``Problem.source`` is ``path`` as given and ``Problem.source_sha256`` the
    SHA-256 of the file's bytes. Raises only :class:`ProblemFileError`.
    """
    file = os.fspath(path) if isinstance(path, (str, os.PathLike)) else str(path)
    data, text = read_source(file)
    return _guarded(file, lambda: _from_text(text, file, source=file, sha=sha256_bytes(data)))


def load_problem_text(text: str, file: str = "<string>") -> Problem:
    """Load a problem from YAML ``text``; ``file`` names it in error messages.

    ``Problem.source`` is ``file`` and ``source_sha256`` the SHA-256 of the
    UTF-8 encoding of ``text``.
    """
    if isinstance(text, bytes):
        raise ProblemFileError(file, "", "expected text (str), got bytes; use load_problem for files")
    if not isinstance(text, str):
        raise ProblemFileError(file, "", f"expected text (str), got {type(text).__name__}")
    raw = text.encode("utf-8", "surrogatepass")
    if len(raw) > MAX_FILE_BYTES:
        raise ProblemFileError(file, "", f"file too large ({len(raw)} bytes; the limit is {MAX_FILE_BYTES})")
    return _guarded(file, lambda: _from_text(text, file, source=file, sha=sha256_bytes(raw)))


def problem_from_dict(data, file: str = "<dict>") -> Problem:
    """Build a problem from plain data shaped like the YAML format.

    Values may be Python numbers, expression strings, lists, tuples or numpy
    arrays. ``file`` only labels error messages (no line numbers here);
    ``Problem.source``/``source_sha256`` are left empty.
    """
    return _guarded(file, lambda: _build(data, _Ctx(file, {}), source="", sha=""))


# ---------------------------------------------------------------------------
# error plumbing
# ---------------------------------------------------------------------------
def _guarded(file, fn):
    """Run ``fn`` and convert every failure into a :class:`ProblemFileError`."""
    try:
        return fn()
    except ProblemFileError:
        raise
    except DimensionError as exc:
        msg = exc.one_line()
        m = re.match(r"([A-Za-z_][\w.\[\]]*): (.*)\Z", msg)
        if m:
            raise ProblemFileError(file, m.group(1), m.group(2)) from None
        raise ProblemFileError(file, "", msg) from None
    except EmpcError as exc:
        raise ProblemFileError(file, "", exc.one_line()) from None
    except RecursionError:
        raise ProblemFileError(file, "", "structure nested too deeply") from None
    except MemoryError:
        raise ProblemFileError(file, "", "problem too large to load") from None
    except Exception as exc:  # noqa: BLE001 - the contract is: nothing but ProblemFileError escapes
        detail = " ".join(f"{type(exc).__name__}: {exc}".split())[:200]
        raise ProblemFileError(file, "", f"internal error while reading the problem ({detail}); please report this") from None


def _from_text(text: str, file: str, source: str, sha: str) -> Problem:
    data, ctx = compose_text(text, file)
    return _build(data, ctx, source=source, sha=sha)


def _default_name(file: str) -> str:
    if not file or file.startswith("<"):
        return "problem"
    stem = Path(file).stem
    stem = re.sub(r"[^A-Za-z0-9_]", "_", stem)[:MAX_NAME_LENGTH] or "problem"
    if stem[0].isdigit():
        stem = "_" + stem[: MAX_NAME_LENGTH - 1]
    if keyword.iskeyword(stem):  # class.yaml → class_
        stem += "_"
    if _is_dunder(stem):  # __init__.yaml → problem__init__
        stem = ("problem" + stem)[:MAX_NAME_LENGTH]
    return stem


def _is_dunder(name: str) -> bool:
    return len(name) >= 2 and name.startswith("__") and name.endswith("__")


def _problem_name(ctx, v) -> str:
    """``name``: a name that is usable as a function name in generated code."""
    path = ("name",)
    name = _name(ctx, v, path)
    if keyword.iskeyword(name):
        raise ctx.err(path, f"{name!r} is a Python keyword (the problem name becomes a function name in generated code)")
    if _is_dunder(name):
        raise ctx.err(path, f"{name!r} is a __dunder__ name, reserved by Python (the problem name becomes a function name in generated code)")
    return name


# ---------------------------------------------------------------------------
# the problem
# ---------------------------------------------------------------------------
def _build(data, ctx: _Ctx, source: str, sha: str) -> Problem:
    if not isinstance(data, Mapping):
        raise ctx.err((), f"expected a mapping at the top level (model:, objective:, horizon:, parameters:), got {_describe(data)}")
    _mapping(ctx, data, ())
    _check_keys(ctx, data, (), _TOP_KEYS, _TOP_REQUIRED)

    name = _default_name(ctx.file) if data.get("name") is None else _problem_name(ctx, data["name"])
    description = data.get("description")
    if description is None:
        description = ""
    elif not isinstance(description, str):
        raise ctx.err(("description",), f"expected a string, got {_describe(description)}")

    # horizon (N is usable in expressions from here on)
    h = data["horizon"]
    if isinstance(h, (bool, np.bool_)) or not isinstance(h, (int, np.integer)) or h < 1:
        raise ctx.err(("horizon",), f"expected a positive integer, got {_describe(h)}")
    if h > MAX_HORIZON:
        raise ctx.err(("horizon",), f"at most {MAX_HORIZON}, got {_describe(h)}")
    N = int(h)
    ctx.N = N
    ctx.names["N"] = float(N)

    _constants(ctx, data.get("constants"))
    model, units, kinds, state_kinds = _model(ctx, data["model"])
    nx, nu, ny = model.n_x, model.n_u, model.n_y

    cons_raw = data.get("constraints")
    obj = _mapping(ctx, data["objective"], ("objective",))
    cons = {} if cons_raw is None else _mapping(ctx, cons_raw, ("constraints",))
    delta_u_form = cons.get("delta_u") is not None or obj.get("delta_u") is not None

    constraints = _constraints(ctx, cons, model)
    objective = _objective(ctx, obj, model, delta_u_form, kinds)
    params, initial = _parameters(ctx, data["parameters"], model, units, objective, delta_u_form,
                                  state_kinds, data.get("initial_state"))
    backend = "" if data.get("backend") is None else _name(ctx, data["backend"], ("backend",))
    _check_program_size(ctx, model, constraints, objective, len(params), N)
    _check_hybrid(ctx, model, kinds, constraints, params, N, initial)

    return Problem(
        name=name,
        model=model,
        constraints=constraints,
        objective=objective,
        horizon=N,
        parameters=params,
        source=source,
        source_sha256=sha,
        description=description,
        extra={"units": units},
        input_kinds=kinds,
        state_kinds=state_kinds,
        initial_state=initial,
        backend=backend,
    )


def _check_program_size(ctx, model, constraints, objective, n_theta, N):
    """Refuse a problem whose condensed program (:mod:`empc_cli.compile`) would be huge.

    An upper estimate of its largest dense matrix: the stacked predictions of
    x, y, u ((N+1)·(n_x+n_y+n_u) rows), the constraint rows (bounds, polytopes,
    mode domains, and the slack rows of a 1-/∞-norm cost) and the Hessian,
    each × (N·n_u + slacks + n_θ) columns; at most :data:`MAX_PROGRAM_ENTRIES`.
    """
    nx, nu, ny = model.n_x, model.n_u, model.n_y
    n_steps = lambda steps: steps.last - steps.first + 1  # noqa: E731
    con_rows = 0
    for b, n in ((constraints.states, nx), (constraints.inputs, nu), (constraints.outputs, ny), (constraints.delta_u, nu)):
        if b is not None:
            con_rows += 2 * n * n_steps(b.steps)
    for poly in constraints.polytopes:
        con_rows += len(poly.e) * n_steps(poly.steps)
    for mode in getattr(model, "modes", ()):
        con_rows += len(mode.e) * N
    slacks = slack_rows = 0
    if objective.norm != 2:
        terms = [(pen.weight, n_steps(pen.steps)) for pen in (objective.states, objective.outputs, objective.inputs,
                                                             objective.delta_u) if pen is not None]
        if objective.terminal is not None:
            terms.append((objective.terminal, 1))
        for W, k in terms:
            m = np.shape(W)[0]
            slacks += k * (m if objective.norm == 1 else 1)
            slack_rows += 2 * k * m
    n_z = N * nu + slacks
    cols = n_z + n_theta
    entries = max((N + 1) * (nx + ny + nu) * cols, (con_rows + slack_rows) * cols, n_z * n_z)
    if entries > MAX_PROGRAM_ENTRIES:
        raise ctx.err(("horizon",), f"the condensed program would be too large (about {entries:.2g} matrix entries with N = {N}, "
                                    f"n_x = {nx}, n_u = {nu}, n_y = {ny}, {n_theta} parameters, {slacks} slacks, {con_rows + slack_rows} "
                                    f"constraint rows; the limit is {MAX_PROGRAM_ENTRIES:.2g}): shorten the horizon or shrink the problem")


def _constants(ctx, raw):
    if raw is None:
        return
    path = ("constants",)
    m = _mapping(ctx, raw, path)
    for k, v in m.items():
        p = path + (k,)
        _name(ctx, k, p)
        if k in RESERVED_CONSTANTS:
            raise ctx.err(p, f"{k!r} is reserved (reserved names: {', '.join(sorted(RESERVED_CONSTANTS))})")
        if keyword.iskeyword(k):
            raise ctx.err(p, f"{k!r} is a Python keyword and cannot be used in expressions")
        ctx.names[k] = _number(ctx, v, p, bounded=False)
