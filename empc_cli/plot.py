"""Pictures of an explicit law: its regions in a 2-D slice of θ, coloured by law or input, and its cost.

Conventions
-----------
θ is the partition's parameter vector, in ``partition.parameter_names`` order
(state, ``<input>_prev``, free references; see the README). A picture shows a
**slice**: two parameters are the axes (x = ``axes[0]``, y = ``axes[1]``, by
default the first two parameters), every other parameter is fixed to a value
(``--slice NAME=VALUE``; a parameter not given is fixed to the midpoint of its
box, and the title says so). With two parameters the slice is the whole law.

Region i, ``{θ : H_i θ ≤ h_i}``, cut by the slice is the 2-D polygon
``{(x, y) in the box : H_i[:, axes] (x, y) ≤ h_i − H_i[:, fixed] θ_fixed}``,
computed exactly by clipping the parameter box rectangle with those
half-planes (Sutherland–Hodgman, in box coordinates scaled to the unit square;
no LP). An empty polygon, or one of area below ``AREA_TOL`` of the box, is
not drawn: it is not part of the slice's picture. ``regions_drawn`` counts the
others.

Colours
-------
``law``: regions whose first-step law ``u0 = F θ + g`` (every input) agrees
within ``LAW_TOL`` share a colour; laws are numbered in order of their first
drawn region and take the colours of matplotlib's tab20, tab20b and tab20c in
turn, each with its even entries first (10 distinct hues before their lighter
shades; 60 colours, then repeated). ``input``: the value of one input of u0 at
the polygon's centroid, on the viridis colour map with a colour bar.

Overlapping regions
-------------------
Hybrid laws (e.g. flappy) have overlapping regions; the evaluator applies the
one of least cost (``--tiebreak obj``). The faces are drawn opaque, in
descending order of the region's cost J_i at its polygon's centroid (ties: the
higher region index first, as ``obj`` prefers the lower index), so a region
cheaper at its centroid covers a dearer one. Where the costs of overlapping
regions do not cross inside their overlap, the face on top is the region the
``obj`` tiebreak applies; where they cross it is an approximation (the
``cost`` panel is exact). The outlines of *all* polygons are drawn
afterwards, over every face, so overlaps stay visible as crossing edges.
Grey background: θ in no region (the MPC problem is infeasible there).

Cost
----
``cost=True`` adds a second panel: J*(θ) = min of J_i(θ) over the drawn
regions containing θ (``H_i θ ≤ h_i + TOL``), the ``obj`` tiebreak, at the
centres of a ``grid`` × ``grid`` mesh over the slice, as a pcolormesh
(rasterized inside an SVG; grey where no region contains θ).

Traces
------
:func:`read_trace` / :func:`render_trace` draw a closed-loop run written by
``empc simulate PROBLEM --trace FILE.json`` (the scenario trace format of
:class:`empc_cli.plugin_api.Scenario`): one subplot per panel, shared x.

Images
------
:func:`render` returns PNG or SVG bytes. matplotlib is optional
(``pip install 'empc[plot]'``); figures are drawn on an explicit Agg canvas
(headless; the global pyplot backend is untouched) and saved without dates or
software version (and with a fixed ``svg.hashsalt``), so the same partition
and options give the same bytes.
"""

from __future__ import annotations

import io
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Sequence

import numpy as np

from .errors import EmpcError
from .partition import Partition, region_arrays

INSTALL = "pip install 'empc[plot]'"
FORMATS = {".png": "png", ".svg": "svg"}
COLORINGS = ("law", "input")
LAW_TOL = 1e-9       # laws closer than this (max abs difference of F and g) share a colour
AREA_TOL = 1e-10     # polygons smaller than this fraction of the box are degenerate
CLIP_TOL = 1e-9      # a vertex this far (box units) outside a half-plane still counts as inside
TOL = 1e-8           # containment tolerance of the cost surface (the exporters' default)
SVG_HASHSALT = "empc"


class PlotError(EmpcError):
    """A plot option is invalid, or matplotlib is missing (exit 2)."""


# ----------------------------------------------------------------- options
def image_format(path) -> str:
    """``"png"`` or ``"svg"`` from the file suffix; :class:`PlotError` otherwise."""
    fmt = FORMATS.get(Path(path).suffix.lower())
    if fmt is None:
        raise PlotError(f"--output: the file must end in .png or .svg, got {Path(path).name!r}")
    return fmt


def require_matplotlib() -> None:
    """:class:`PlotError` naming the install command when matplotlib cannot be imported."""
    try:
        import matplotlib  # noqa: F401
    except ImportError:
        raise PlotError(f"plotting needs matplotlib: {INSTALL}") from None


@dataclass(frozen=True)
class Slice:
    """Which two parameters are the axes and where the others are fixed.

    ``axes``: indices into θ (x, y). ``theta``: a full θ whose entries at
    ``axes`` are NaN and whose others are the fixed values. ``defaulted``:
    names of the fixed parameters set to their box midpoint.
    """

    axes: tuple
    theta: np.ndarray
    defaulted: tuple = ()

    @property
    def fixed(self) -> tuple:
        """Indices of the fixed parameters, ascending."""
        return tuple(k for k in range(len(self.theta)) if k not in self.axes)

    def point(self, x, y) -> np.ndarray:
        """θ at slice coordinates ``x``, ``y`` (arrays of one shape → shape + (p,))."""
        x, y = np.broadcast_arrays(np.asarray(x, float), np.asarray(y, float))
        theta = np.broadcast_to(self.theta, x.shape + (len(self.theta),)).copy()
        theta[..., self.axes[0]] = x
        theta[..., self.axes[1]] = y
        return theta


def _names(partition) -> str:
    return ", ".join(partition.parameter_names)


def parse_slice(partition: Partition, axes: str | None = None, fixed: Sequence[str] = ()) -> Slice:
    """The :class:`Slice` of ``--axes NAME,NAME`` and ``--slice NAME=VALUE`` options.

    VALUE is a number or an expression over ``pi`` and ``e`` (as in problem
    files) inside the parameter's box. :class:`PlotError` names the option
    and the partition's parameters on any mistake.
    """
    from .expressions import BUILTIN_NAMES, ExpressionError, evaluate

    names = tuple(partition.parameter_names)
    if len(names) < 2:
        raise PlotError(f"{partition.name}: a plot needs at least 2 parameters, θ has {len(names)} ({_names(partition)})")
    index = {n: k for k, n in enumerate(names)}
    if axes is None:
        ax = (0, 1)
    else:
        parts = [s.strip() for s in str(axes).split(",")]
        if len(parts) != 2 or not all(parts):
            raise PlotError(f"--axes: expected two parameter names NAME,NAME, got {axes!r} "
                            f"(parameters of {partition.name}: {_names(partition)})")
        unknown = [s for s in parts if s not in index]
        if unknown:
            raise PlotError(f"--axes: unknown parameter {unknown[0]!r} (parameters of {partition.name}: {_names(partition)})")
        if parts[0] == parts[1]:
            raise PlotError(f"--axes: the two axes must be different parameters, got {axes!r} "
                            f"(parameters of {partition.name}: {_names(partition)})")
        ax = (index[parts[0]], index[parts[1]])
    lb, ub = np.asarray(partition.theta_lb, float), np.asarray(partition.theta_ub, float)
    theta = (lb + ub) / 2.0
    given = {}
    for spec in fixed or ():
        name, sep, text = str(spec).partition("=")
        name = name.strip()
        where = f"--slice {spec!r}"
        if not sep or not name:
            raise PlotError(f"{where}: expected NAME=VALUE (parameters of {partition.name}: {_names(partition)})")
        if name not in index:
            raise PlotError(f"{where}: unknown parameter {name!r} (parameters of {partition.name}: {_names(partition)})")
        if index[name] in ax:
            raise PlotError(f"{where}: {name} is on an axis; fix only the other parameters "
                            f"(axes {names[ax[0]]},{names[ax[1]]}; parameters of {partition.name}: {_names(partition)})")
        if name in given:
            raise PlotError(f"{where}: {name} is fixed twice (parameters of {partition.name}: {_names(partition)})")
        try:
            value = evaluate(text.strip(), BUILTIN_NAMES)
        except ExpressionError as exc:
            raise PlotError(f"{where}: not a number: {exc} (parameters of {partition.name}: {_names(partition)})") from None
        k = index[name]
        if not math.isfinite(value):
            raise PlotError(f"{where}: not a finite number (parameters of {partition.name}: {_names(partition)})")
        if not lb[k] <= value <= ub[k]:
            raise PlotError(f"{where}: {value:.6g} is outside the parameter box [{lb[k]:.6g}, {ub[k]:.6g}] of {name} "
                            f"(parameters of {partition.name}: {_names(partition)})")
        given[name] = value
        theta[k] = value
    theta[list(ax)] = np.nan
    defaulted = tuple(n for k, n in enumerate(names) if k not in ax and n not in given)
    return Slice(axes=ax, theta=theta, defaulted=defaulted)


def input_index(partition: Partition, name: str | None) -> int:
    """Index of the input ``--input NAME`` (default: the first)."""
    if name is None:
        return 0
    if name not in partition.input_names:
        raise PlotError(f"--input: unknown input {name!r} (inputs of {partition.name}: {', '.join(partition.input_names)})")
    return partition.input_names.index(name)


# ---------------------------------------------------------------- geometry
@dataclass(frozen=True)
class Polygon:
    """Region ``region`` cut by a slice: counter-clockwise ``vertices`` (k, 2) in θ units."""

    region: int
    vertices: np.ndarray
    centroid: np.ndarray
    area: float


def _shoelace(v: np.ndarray) -> tuple:
    """Signed area and centroid of the polygon with vertices ``v`` (k, 2)."""
    x, y = v[:, 0], v[:, 1]
    xn, yn = np.roll(x, -1), np.roll(y, -1)
    cross = x * yn - xn * y
    area = cross.sum() / 2.0
    if area == 0.0:
        return 0.0, v.mean(axis=0)
    return area, np.array([((x + xn) * cross).sum(), ((y + yn) * cross).sum()]) / (6.0 * area)


def clip_unit_square(A: np.ndarray, b: np.ndarray, tol: float = CLIP_TOL):
    """The convex polygon ``{s in [0, 1]² : A s ≤ b}`` (rows of ``A`` unit norm), or None if empty.

    Sutherland–Hodgman: the square is cut by one half-plane after the other;
    vertices (k, 2) come out counter-clockwise.
    """
    poly = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]])
    for a, beta in zip(A, b):
        d = poly @ a - beta
        inside = d <= tol
        if inside.all():
            continue
        if not inside.any():
            return None
        kept = []
        n = len(poly)
        for k in range(n):
            j = (k + 1) % n
            if inside[k]:
                kept.append(poly[k])
            if inside[k] != inside[j]:
                t = min(max(d[k] / (d[k] - d[j]), 0.0), 1.0)
                kept.append(poly[k] + t * (poly[j] - poly[k]))
        poly = np.array(kept)
        step = np.linalg.norm(poly - np.roll(poly, -1, axis=0), axis=1)
        poly = poly[step > 1e-14] if np.any(step > 1e-14) else poly[:1]
        if len(poly) < 3:
            return None
    return poly


def slice_rows(H: np.ndarray, h: np.ndarray, sl: Slice, lb: np.ndarray, ub: np.ndarray) -> tuple:
    """``H θ ≤ h`` on the slice, in box coordinates s ∈ [0, 1]² (θ_axes = lb + s (ub − lb)).

    Returns ``(A, b, empty)``: unit-norm rows ``A s ≤ b`` and whether a row
    without (x, y) dependence is already violated (the slice misses the region).
    """
    i, j = sl.axes
    fixed = list(sl.fixed)
    w = np.array([ub[i] - lb[i], ub[j] - lb[j]])
    A = H[:, [i, j]] * w
    b = h - H[:, fixed] @ sl.theta[fixed] - H[:, [i, j]] @ np.array([lb[i], lb[j]])
    norm = np.linalg.norm(A, axis=1)
    flat = norm < 1e-12
    empty = bool(np.any(b[flat] < -CLIP_TOL))
    keep = ~flat
    return A[keep] / norm[keep, None], b[keep] / norm[keep], empty


def slice_polygons(partition: Partition, sl: Slice) -> list:
    """The :class:`Polygon` of every region whose slice has positive area, in region order."""
    lb, ub = np.asarray(partition.theta_lb, float), np.asarray(partition.theta_ub, float)
    i, j = sl.axes
    origin, w = np.array([lb[i], lb[j]]), np.array([ub[i] - lb[i], ub[j] - lb[j]])
    polygons = []
    for r, (H, h, *_rest) in enumerate(region_arrays(partition, who="plot")):
        A, b, empty = slice_rows(H, h, sl, lb, ub)
        if empty:
            continue
        poly = clip_unit_square(A, b)
        if poly is None:
            continue
        area, _ = _shoelace(poly)
        if area < AREA_TOL:
            continue
        vertices = origin + poly * w
        area_theta, centroid = _shoelace(vertices)
        polygons.append(Polygon(region=r, vertices=vertices, centroid=centroid, area=float(area_theta)))
    return polygons


# ------------------------------------------------------------------ values
def law_ids(partition: Partition, regions: Sequence[int], tol: float = LAW_TOL) -> list:
    """A law number per region: equal when F and g agree within ``tol``; numbered by first appearance."""
    reps: list = []
    ids = []
    for r in regions:
        reg = partition.regions[r]
        v = np.concatenate([np.asarray(reg.F, float).ravel(), np.asarray(reg.g, float).ravel()])
        if reps:
            hit = np.flatnonzero(np.max(np.abs(np.asarray(reps) - v), axis=1) <= tol)
            if hit.size:
                ids.append(int(hit[0]))
                continue
        reps.append(v)
        ids.append(len(reps) - 1)
    return ids


def cost_grid(partition: Partition, sl: Slice, regions: Sequence[int], n: int = 200) -> tuple:
    """``(x, y, J)``: cell centres (n,), (n,) and J*(θ) (n, n), rows y, the least cost of ``regions`` containing θ.

    NaN where none contains θ.
    """
    lb, ub = np.asarray(partition.theta_lb, float), np.asarray(partition.theta_ub, float)
    i, j = sl.axes
    x = lb[i] + (np.arange(n) + 0.5) * (ub[i] - lb[i]) / n
    y = lb[j] + (np.arange(n) + 0.5) * (ub[j] - lb[j]) / n
    X, Y = np.meshgrid(x, y)
    theta = sl.point(X.ravel(), Y.ravel())
    best = np.full(theta.shape[0], np.inf)
    arrays = region_arrays(partition, who="plot")
    for r in regions:
        H, h, _F, _g, gamma, alpha, beta = arrays[r]
        inside = np.all(theta @ H.T <= h + TOL, axis=1) if H.shape[0] else np.ones(theta.shape[0], bool)
        if not inside.any():
            continue
        t = theta[inside]
        J = np.einsum("np,pq,nq->n", t, gamma, t) + t @ alpha + beta
        best[inside] = np.minimum(best[inside], J)
    best[~np.isfinite(best)] = np.nan
    return x, y, best.reshape(n, n)


# ----------------------------------------------------------------- drawing
def _label(partition: Partition, name: str) -> str:
    unit = (partition.metadata.get("units") or {}).get(name, "")
    return f"{name} [{unit}]" if unit else name


def _palette() -> list:
    from matplotlib import colormaps

    return [tuple(c) for name in ("tab20", "tab20b", "tab20c")
            for c in colormaps[name].colors[0::2] + colormaps[name].colors[1::2]]


def _slice_text(partition: Partition, sl: Slice) -> str:
    if not sl.fixed:
        return ""
    units = partition.metadata.get("units") or {}
    parts = []
    for k in sl.fixed:
        name = partition.parameter_names[k]
        unit = units.get(name, "")
        text = f"{name} = {sl.theta[k]:.6g}{' ' + unit if unit else ''}"
        if name in sl.defaulted:
            text += " (box midpoint)"
        parts.append(text)
    return "slice " + ", ".join(parts)


def draw(partition: Partition, sl: Slice, *, color: str = "law", input: int = 0, cost: bool = False,
         grid: int = 200):
    """The figure (an Agg-backed :class:`matplotlib.figure.Figure`) and a summary dict.

    Summary: ``regions`` (in the partition), ``regions_drawn``, ``drawn_regions``
    (their indices, ascending), ``laws`` (distinct laws among them), ``axes``,
    ``slice`` (fixed name → value), ``slice_defaulted``, ``color``, ``input``, ``cost``.
    """
    require_matplotlib()
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.collections import PolyCollection
    from matplotlib.colors import Normalize
    from matplotlib.figure import Figure

    if color not in COLORINGS:
        raise PlotError(f"--color: must be one of {', '.join(COLORINGS)}, got {color!r}")
    if color == "input" and not 0 <= input < partition.n_u:
        raise PlotError(f"--color input: {partition.name} has no input number {input} "
                        f"(inputs: {', '.join(partition.input_names) or 'none'})")
    names = partition.parameter_names
    i, j = sl.axes
    lb, ub = np.asarray(partition.theta_lb, float), np.asarray(partition.theta_ub, float)
    polygons = slice_polygons(partition, sl)
    drawn = [pg.region for pg in polygons]
    ids = law_ids(partition, drawn)
    arrays = region_arrays(partition, who="plot")

    def at_centroid(pg):
        """(J_i, u0_i[input]) at the polygon's centroid."""
        _H, _h, F, g, gamma, alpha, beta = arrays[pg.region]
        t = sl.point(*pg.centroid)
        u = float(F[input] @ t + g[input]) if input < len(g) else float("nan")
        return float(t @ gamma @ t + alpha @ t + beta), u

    values = [at_centroid(pg) for pg in polygons]
    order = sorted(range(len(polygons)), key=lambda k: (-values[k][0], -polygons[k].region))

    fig = Figure(figsize=(12.5, 5.4) if cost else (7.2, 6.0), dpi=100, layout="constrained")
    FigureCanvasAgg(fig)
    axs = fig.subplots(1, 2 if cost else 1, squeeze=False)[0]
    ax = axs[0]
    ax.set_facecolor("0.88")
    verts = [polygons[k].vertices for k in order]
    mappable = None
    if color == "law":
        palette = _palette()
        faces = [palette[ids[k] % len(palette)] for k in order]
        ax.add_collection(PolyCollection(verts, facecolors=faces, edgecolors="face", linewidths=0.2))
        what = f"colour: first-input law ({len(set(ids))} distinct)"
    else:
        u0 = np.array([values[k][1] for k in order])
        lo, hi = (float(u0.min()), float(u0.max())) if u0.size else (0.0, 1.0)
        if hi - lo < 1e-12:
            lo, hi = lo - 0.5, hi + 0.5
        coll = PolyCollection(verts, array=u0, cmap="viridis", norm=Normalize(lo, hi), edgecolors="face",
                              linewidths=0.2)
        ax.add_collection(coll)
        mappable = coll
        what = f"colour: u0 {partition.input_names[input]} at each region's centroid"
    ax.add_collection(PolyCollection(verts, facecolors="none", edgecolors=(0.1, 0.1, 0.1, 0.55), linewidths=0.4))
    if mappable is not None:
        fig.colorbar(mappable, ax=ax, label=f"u0: {_label(partition, partition.input_names[input])}")
    ax.set_title(f"{what}; grey: infeasible", fontsize=9)

    if cost:
        x, y, J = cost_grid(partition, sl, drawn, grid)
        cax = axs[1]
        cax.set_facecolor("0.88")
        mesh = cax.pcolormesh(x, y, np.ma.masked_invalid(J), shading="nearest", cmap="magma", rasterized=True)
        cax.add_collection(PolyCollection(verts, facecolors="none", edgecolors=(1, 1, 1, 0.35), linewidths=0.3))
        fig.colorbar(mesh, ax=cax, label="J*(θ)")
        cax.set_title(f"optimal cost J*, least J_i where regions overlap ({grid}×{grid} grid)", fontsize=9)
    for a in axs:
        a.set_xlim(lb[i], ub[i])
        a.set_ylim(lb[j], ub[j])
        a.set_xlabel(_label(partition, names[i]))
        a.set_ylabel(_label(partition, names[j]))

    where = _slice_text(partition, sl)
    head = (f"{partition.name}: {len(polygons)} of {partition.n_regions} regions in the slice"
            if sl.fixed else f"{partition.name}: {len(polygons)} of {partition.n_regions} regions")
    fig.suptitle(head + (f"\n{where}" if where else ""), fontsize=11)
    summary = {
        "problem": partition.name,
        "regions": partition.n_regions,
        "regions_drawn": len(polygons),
        "drawn_regions": drawn,
        "laws": len(set(ids)),
        "axes": [names[i], names[j]],
        "slice": {names[k]: float(sl.theta[k]) for k in sl.fixed},
        "slice_defaulted": list(sl.defaulted),
        "color": color,
        "input": partition.input_names[input] if partition.input_names else None,
        "cost": bool(cost),
    }
    return fig, summary


def figure_bytes(fig, fmt: str) -> bytes:
    """PNG or SVG bytes of ``fig`` without dates or software versions (same figure → same bytes)."""
    import matplotlib

    buf = io.BytesIO()
    if fmt == "png":
        fig.savefig(buf, format="png", metadata={"Software": None})
    elif fmt == "svg":
        with matplotlib.rc_context({"svg.hashsalt": SVG_HASHSALT}):
            fig.savefig(buf, format="svg", metadata={"Date": None, "Creator": None})
    else:
        raise PlotError(f"--output: unknown image format {fmt!r} (png or svg)")
    return buf.getvalue()


def render(partition: Partition, sl: Slice, *, fmt: str = "png", color: str = "law", input: int = 0,
           cost: bool = False, grid: int = 200) -> tuple:
    """``(image bytes, summary)``: :func:`draw` then :func:`figure_bytes`."""
    fig, summary = draw(partition, sl, color=color, input=input, cost=cost, grid=grid)
    return figure_bytes(fig, fmt), summary


# ------------------------------------------------------------------ traces
MAX_TRACE_BYTES = 50_000_000
MAX_SERIES = 32


def read_trace(path) -> dict:
    """A trace file written by ``empc simulate --trace`` (the format of :class:`empc_cli.plugin_api.Scenario`).

    :class:`PlotError` (one line naming the file and the field) when it is
    missing, not JSON or not of that shape.
    """
    import json

    path = Path(path)
    where = str(path)
    try:
        size = path.stat().st_size
        if size > MAX_TRACE_BYTES:
            raise PlotError(f"{where}: trace file too large ({size} bytes; the limit is {MAX_TRACE_BYTES})")
        data = json.loads(path.read_bytes().decode("utf-8"))
    except PlotError:
        raise
    except FileNotFoundError:
        raise PlotError(f"{where}: no such trace file (write one with `empc simulate PROBLEM --trace {where}`)") from None
    except (OSError, UnicodeDecodeError, ValueError) as exc:
        raise PlotError(f"{where}: not a trace file ({type(exc).__name__}: {exc})") from None

    def bad(field, what):
        raise PlotError(f"{where}: {field}: {what}")

    if not isinstance(data, dict):
        bad("(top level)", "expected an object with x and series")

    def numbers(obj, field):
        if not isinstance(obj, list) or not all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in obj):
            bad(field, "expected a list of numbers")
        return np.asarray(obj, dtype=float)

    x = data.get("x")
    if not isinstance(x, dict):
        bad("x", "expected an object with label and values")
    xv = numbers(x.get("values"), "x.values")
    series = data.get("series")
    if not isinstance(series, list) or not series:
        bad("series", "expected a non-empty list")
    if len(series) > MAX_SERIES:
        bad("series", f"at most {MAX_SERIES} series, got {len(series)}")
    out = []
    for k, item in enumerate(series):
        field = f"series[{k}]"
        if not isinstance(item, dict):
            bad(field, "expected an object with label, values, panel")
        v = numbers(item.get("values"), f"{field}.values")
        if v.size != xv.size:
            bad(f"{field}.values", f"expected {xv.size} values (as x), got {v.size}")
        panel = item.get("panel", 0)
        if not isinstance(panel, int) or isinstance(panel, bool) or not 0 <= panel < MAX_SERIES:
            bad(f"{field}.panel", f"expected an integer 0..{MAX_SERIES - 1}, got {panel!r}")
        out.append({"label": str(item.get("label", f"series {k}"))[:80], "values": v, "panel": panel,
                    "step": bool(item.get("step", False))})
    return {"title": str(data.get("title", ""))[:200], "x": {"label": str(x.get("label", ""))[:80], "values": xv},
            "series": out}


def draw_trace(trace: dict):
    """The figure of a trace (one subplot per panel, shared x) and a summary dict."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    panels = sorted({s["panel"] for s in trace["series"]})
    fig = Figure(figsize=(9.0, 2.0 + 1.9 * len(panels)), dpi=100, layout="constrained")
    FigureCanvasAgg(fig)
    axs = fig.subplots(len(panels), 1, sharex=True, squeeze=False)[:, 0]
    x = trace["x"]["values"]
    for ax, panel in zip(axs, panels):
        for s in (s for s in trace["series"] if s["panel"] == panel):
            if s["step"]:
                ax.step(x, s["values"], where="post", label=s["label"], linewidth=1.0)
            else:
                ax.plot(x, s["values"], label=s["label"], linewidth=1.2)
        ax.grid(True, alpha=0.3)
        ax.legend(loc="upper right", fontsize=8)
    axs[-1].set_xlabel(trace["x"]["label"])
    if trace["title"]:
        fig.suptitle(trace["title"], fontsize=11)
    summary = {"trace": True, "points": int(x.size), "series": [s["label"] for s in trace["series"]],
               "panels": len(panels)}
    return fig, summary


def render_trace(trace: dict, fmt: str = "png") -> tuple:
    """``(image bytes, summary)`` of a trace read by :func:`read_trace`."""
    fig, summary = draw_trace(trace)
    return figure_bytes(fig, fmt), summary


__all__ = ["PlotError", "Slice", "Polygon", "parse_slice", "input_index", "image_format", "require_matplotlib",
           "clip_unit_square", "slice_rows", "slice_polygons", "law_ids", "cost_grid", "draw", "figure_bytes",
           "render", "read_trace", "draw_trace", "render_trace", "INSTALL", "FORMATS", "COLORINGS"]
