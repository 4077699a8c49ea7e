"""The explicit law: regions, laws and costs — the one object between parts.

Every backend's output becomes a :class:`Partition`; every exporter and the
verifier consume one. Region ``i`` means::

    R_i = {θ : H_i θ ≤ h_i}          (rows of unit 2-norm, no redundant rows)
    u0  = F_i θ + g_i                (the input to apply; u_prev + Δu_0 in Δu form)
    J_i = θ'γ_i θ + α_i'θ + β_i       (the optimal MPC cost on R_i)
    z*  = K_i θ + k_i                (the whole optimiser of the canonical program)

File format (``out/<name>.partition.npz``, format version 1)
-----------------------------------------------------------
A zip of ``.npy`` arrays readable with ``numpy.load(path)`` alone
(``allow_pickle=False``). M regions, p parameters, n_u inputs, n_z variables::

    metadata      0-d str    JSON: format, format_version, name, parameters, inputs,
                             units, continuous, backend, backend_version, empc_version,
                             problem_sha256, source, tolerances, timing, stats
    row_offsets   (M+1,)     int64: region i's rows are H[row_offsets[i]:row_offsets[i+1]]
    H, h          (R, p), (R,)
    F, g          (M, n_u, p), (M, n_u)
    gamma, alpha, beta   (M, p, p), (M, p), (M,)
    K, k          (M, n_z, p), (M, n_z)
    active_offsets (M+1,), active (A,)   int64 active-set row indices
    point         (M, p)     an interior point (Chebyshev centre) of each region
    sequence      (M, L)     int64 choice indices per step of each region's sequence
                             (hybrid problems; L = 0 otherwise)
    theta_lb, theta_ub (p,)  the parameter box

Zip entries are written in a fixed order with a fixed timestamp, so the same
partition gives the same bytes.
"""

from __future__ import annotations

import io
import json
import zipfile
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from . import __version__
from .arrays import freeze
from .errors import PartitionFileError

FORMAT_NAME = "empc-partition"
FORMAT_VERSION = 1
_ZIP_DATE = (2020, 1, 1, 0, 0, 0)


@dataclass(frozen=True)
class Region:
    """``{θ : Hθ ≤ h}``, ``u0 = Fθ + g``, ``J = θ'γθ + α'θ + β``, ``z* = Kθ + k``.

    ``sequence`` is the fixed mode/integer sequence the region belongs to
    (hybrid problems; empty otherwise); ``active`` indexes that program's rows.
    """

    H: np.ndarray
    h: np.ndarray
    F: np.ndarray
    g: np.ndarray
    gamma: np.ndarray
    alpha: np.ndarray
    beta: float
    K: np.ndarray
    k: np.ndarray
    active: tuple = ()
    point: np.ndarray | None = None
    sequence: tuple = ()

    def contains(self, theta: np.ndarray, tol: float = 1e-8) -> bool:
        return bool(np.all(self.H @ theta <= self.h + tol))

    def cost(self, theta: np.ndarray) -> float:
        return float(theta @ self.gamma @ theta + self.alpha @ theta + self.beta)

    def law(self, theta: np.ndarray) -> np.ndarray:
        return self.F @ theta + self.g


@dataclass(frozen=True)
class Partition:
    """A polyhedral partition of the parameter box with affine laws and PWQ costs."""

    name: str
    regions: tuple
    parameter_names: tuple
    input_names: tuple
    theta_lb: np.ndarray
    theta_ub: np.ndarray
    continuous: bool = True
    metadata: dict = field(default_factory=dict)

    # ------------------------------------------------------------------ sizes
    @property
    def n_regions(self) -> int:
        return len(self.regions)

    @property
    def n_theta(self) -> int:
        return len(self.parameter_names)

    @property
    def n_u(self) -> int:
        return len(self.input_names)

    # ------------------------------------------------------------- evaluation
    def _stacked(self):
        cache = self.__dict__.get("_stack")
        if cache is None:
            p = self.n_theta
            H = np.vstack([r.H for r in self.regions]) if self.regions else np.zeros((0, p))
            h = np.concatenate([r.h for r in self.regions]) if self.regions else np.zeros(0)
            offs = np.cumsum([0] + [len(r.h) for r in self.regions])
            cache = (H, h, offs)
            object.__setattr__(self, "_stack", cache)
        return cache

    def containing(self, theta, tol: float = 1e-8) -> np.ndarray:
        """Indices of every region that contains θ (within ``tol``), ascending."""
        theta = np.asarray(theta, dtype=float).reshape(-1)
        H, h, offs = self._stacked()
        if not self.regions:
            return np.zeros(0, dtype=int)
        inside = np.ones(len(self.regions), dtype=bool)
        rows = offs[1:] > offs[:-1]  # regions without rows contain every θ
        if np.any(rows):
            ok = (H @ theta - h) <= tol
            inside[rows] = np.logical_and.reduceat(ok, offs[:-1][rows])
        return np.flatnonzero(inside)

    def select(self, theta, tiebreak: str = "obj", tol: float = 1e-8) -> int | None:
        """Index of the region whose law applies at θ, or None outside the partition.

        ``first-region``: the first containing region (Alg. 1). ``obj``: the
        containing region of least cost J_i(θ), ties to the lower index (Alg. 2).
        """
        idx = self.containing(theta, tol)
        if idx.size == 0:
            return None
        if tiebreak == "first-region" or idx.size == 1:
            return int(idx[0])
        if tiebreak != "obj":
            raise ValueError(f"unknown tiebreak {tiebreak!r}")
        theta = np.asarray(theta, dtype=float).reshape(-1)
        costs = np.array([self.regions[i].cost(theta) for i in idx])
        return int(idx[int(np.argmin(costs))])

    def evaluate(self, theta, tiebreak: str = "obj", tol: float = 1e-8) -> np.ndarray:
        """u0 at θ; NaN-filled of the input length outside every region."""
        theta = np.asarray(theta, dtype=float).reshape(-1)
        i = self.select(theta, tiebreak, tol)
        if i is None:
            return np.full(self.n_u, np.nan)
        return self.regions[i].law(theta)

    def cost(self, theta, tiebreak: str = "obj", tol: float = 1e-8) -> float:
        """J*(θ) from the selected region; NaN outside."""
        theta = np.asarray(theta, dtype=float).reshape(-1)
        i = self.select(theta, tiebreak, tol)
        return float("nan") if i is None else self.regions[i].cost(theta)

    # -------------------------------------------------------------------- I/O
    def to_bytes(self) -> bytes:
        """Serialise to the documented npz format (deterministic bytes)."""
        M, p, nu = self.n_regions, self.n_theta, self.n_u
        nz = self.regions[0].K.shape[0] if M else 0
        meta = dict(self.metadata)
        meta.update(
            format=FORMAT_NAME,
            format_version=FORMAT_VERSION,
            name=self.name,
            parameters=list(self.parameter_names),
            inputs=list(self.input_names),
            continuous=bool(self.continuous),
            n_regions=M,
        )
        meta.setdefault("empc_version", __version__)
        rows = [r.H for r in self.regions]
        arrays = {
            "metadata": np.array(json.dumps(meta, sort_keys=True, indent=1, default=_json_default)),
            "row_offsets": np.cumsum([0] + [len(r.h) for r in self.regions]).astype(np.int64),
            "H": np.vstack(rows) if M else np.zeros((0, p)),
            "h": np.concatenate([r.h for r in self.regions]) if M else np.zeros(0),
            "F": np.array([r.F for r in self.regions]).reshape(M, nu, p),
            "g": np.array([r.g for r in self.regions]).reshape(M, nu),
            "gamma": np.array([r.gamma for r in self.regions]).reshape(M, p, p),
            "alpha": np.array([r.alpha for r in self.regions]).reshape(M, p),
            "beta": np.array([r.beta for r in self.regions], dtype=float).reshape(M),
            "K": np.array([r.K for r in self.regions]).reshape(M, nz, p),
            "k": np.array([r.k for r in self.regions]).reshape(M, nz),
            "active_offsets": np.cumsum([0] + [len(r.active) for r in self.regions]).astype(np.int64),
            "active": np.array([a for r in self.regions for a in r.active], dtype=np.int64),
            "point": np.array([r.point if r.point is not None else np.full(p, np.nan) for r in self.regions]).reshape(M, p),
            "sequence": _sequences(self.regions),
            "theta_lb": np.asarray(self.theta_lb, float),
            "theta_ub": np.asarray(self.theta_ub, float),
        }
        buf = io.BytesIO()
        with zipfile.ZipFile(buf, "w", compression=zipfile.ZIP_DEFLATED) as zf:
            for key, arr in arrays.items():
                npy = io.BytesIO()
                np.lib.format.write_array(npy, np.asarray(arr, order="C"), allow_pickle=False)
                info = zipfile.ZipInfo(f"{key}.npy", date_time=_ZIP_DATE)
                info.compress_type = zipfile.ZIP_DEFLATED
                info.external_attr = 0o644 << 16
                zf.writestr(info, npy.getvalue())
        return buf.getvalue()

    def save(self, path) -> Path:
        """Write atomically to ``path`` (normally ``out/<name>.partition.npz``)."""
        from .fileio import atomic_write_bytes

        return atomic_write_bytes(path, self.to_bytes())

    @classmethod
    def load(cls, path) -> "Partition":
        """Read a partition file; :class:`PartitionFileError` if it is not a valid one."""
        path = Path(path)
        try:
            data = path.read_bytes()
        except OSError as exc:
            raise PartitionFileError(f"{path}: cannot read partition file ({exc.strerror or exc})") from None
        return cls.from_bytes(data, str(path))

    @classmethod
    def from_bytes(cls, data: bytes, label: str = "<partition>") -> "Partition":
        try:
            with np.load(io.BytesIO(data), allow_pickle=False) as z:
                arrays = {k: z[k] for k in z.files}
        except Exception as exc:  # zipfile.BadZipFile, ValueError, EOFError, ...
            raise PartitionFileError(f"{label}: not a readable partition file (corrupt or truncated: {type(exc).__name__})") from None
        try:
            meta = json.loads(str(arrays["metadata"]))
        except Exception:
            raise PartitionFileError(f"{label}: partition metadata missing or corrupt") from None
        if meta.get("format") != FORMAT_NAME:
            raise PartitionFileError(f"{label}: not an empc partition file")
        version = meta.get("format_version")
        if not isinstance(version, int) or version > FORMAT_VERSION:
            raise PartitionFileError(
                f"{label}: partition format version {version} is newer than this empc supports "
                f"({FORMAT_VERSION}); upgrade empc or solve the problem again"
            )
        try:
            return cls._from_arrays(arrays, meta)
        except PartitionFileError:
            raise
        except Exception as exc:
            raise PartitionFileError(f"{label}: partition file is inconsistent ({type(exc).__name__}: {exc})") from None

    @classmethod
    def _from_arrays(cls, a: dict, meta: dict) -> "Partition":
        names, inputs = tuple(meta["parameters"]), tuple(meta["inputs"])
        M, p = int(meta["n_regions"]), len(names)
        ro, ao = a["row_offsets"], a["active_offsets"]
        if ro.shape != (M + 1,) or ao.shape != (M + 1,) or a["F"].shape[:2] != (M, len(inputs)) or a["H"].shape[1:] != (p,):
            raise PartitionFileError("partition file arrays do not match its metadata")
        seq = a.get("sequence", np.zeros((M, 0), dtype=np.int64))
        regions = []
        for i in range(M):
            regions.append(
                Region(
                    H=freeze(a["H"][ro[i]:ro[i + 1]].copy()),
                    h=freeze(a["h"][ro[i]:ro[i + 1]].copy()),
                    F=freeze(a["F"][i].copy()),
                    g=freeze(a["g"][i].copy()),
                    gamma=freeze(a["gamma"][i].copy()),
                    alpha=freeze(a["alpha"][i].copy()),
                    beta=float(a["beta"][i]),
                    K=freeze(a["K"][i].copy()),
                    k=freeze(a["k"][i].copy()),
                    active=tuple(int(x) for x in a["active"][ao[i]:ao[i + 1]]),
                    point=freeze(a["point"][i].copy()),
                    sequence=tuple(int(x) for x in seq[i]),
                )
            )
        return cls(
            name=meta["name"],
            regions=tuple(regions),
            parameter_names=names,
            input_names=inputs,
            theta_lb=freeze(a["theta_lb"].copy()),
            theta_ub=freeze(a["theta_ub"].copy()),
            continuous=bool(meta.get("continuous", False)),
            metadata=meta,
        )



def region_arrays(partition: "Partition", who: str = "exporter") -> list:
    """Validated float64 arrays ``(H, h, F, g, gamma, alpha, beta)`` of every region, for exporters.

    A region with no rows gets ``H`` of shape (0, p). A wrong shape raises
    ``ValueError`` naming ``who``, the region and the array.
    """
    p, nu = partition.n_theta, partition.n_u
    out = []
    for i, r in enumerate(partition.regions):
        H = np.asarray(r.H, dtype=float)
        h = np.asarray(r.h, dtype=float)
        if H.size == 0 and h.size == 0:
            H, h = H.reshape(0, p), h.reshape(0)
        F = np.asarray(r.F, dtype=float)
        g = np.asarray(r.g, dtype=float)
        gamma = np.asarray(r.gamma, dtype=float)
        alpha = np.asarray(r.alpha, dtype=float)
        beta = float(r.beta)
        checks = (("H", H, (h.shape[0] if h.ndim == 1 else -1, p)), ("h", h, (H.shape[0],)), ("F", F, (nu, p)),
                  ("g", g, (nu,)), ("gamma", gamma, (p, p)), ("alpha", alpha, (p,)))
        for label, arr, shape in checks:
            if arr.shape != shape:
                raise ValueError(f"{who}: region {i}: {label} has shape {arr.shape}, expected {shape} "
                                 f"({p} parameters, {nu} inputs)")
        out.append((H, h, F, g, gamma, alpha, beta))
    return out

def _sequences(regions) -> np.ndarray:
    lengths = {len(r.sequence) for r in regions}
    if len(lengths) > 1:
        raise ValueError("regions carry sequences of different lengths")
    L = lengths.pop() if lengths else 0
    return np.array([r.sequence for r in regions], dtype=np.int64).reshape(len(regions), L)


def _json_default(obj):
    if isinstance(obj, (np.integer,)):
        return int(obj)
    if isinstance(obj, (np.floating,)):
        return float(obj)
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    raise TypeError(f"not JSON serialisable: {type(obj).__name__}")


def assemble_partition(name: str, program, critical_regions, *, continuous: bool = True, metadata: dict | None = None) -> Partition:
    """Build a :class:`Partition` from a backend's critical regions of ``program``.

    Computes each region's applied-input law (through ``program.u0``) and its
    PWQ cost (through ``program.law_cost``), so all backends agree on both.
    A region from a family of programs (hybrid problems) names its own program
    in ``cr.extra["program"]`` and its sequence in ``cr.extra["sequence"]``.
    """
    regions = []
    for cr in critical_regions:
        prog = cr.extra.get("program", program)
        K, k = np.asarray(cr.K, float), np.asarray(cr.k, float)
        F, g = prog.u0_law(K, k)
        gamma, alpha, beta = prog.law_cost(K, k)
        regions.append(
            Region(
                H=freeze(np.array(cr.H, float)), h=freeze(np.array(cr.h, float)),
                F=freeze(np.array(F, float)), g=freeze(np.array(g, float)),
                gamma=freeze(gamma), alpha=freeze(alpha), beta=beta,
                K=freeze(K.copy()), k=freeze(k.copy()),
                active=tuple(int(a) for a in cr.active),
                point=freeze(np.array(cr.point, float)) if cr.point is not None else None,
                sequence=tuple(int(x) for x in cr.extra.get("sequence", ())),
            )
        )
    return Partition(
        name=name,
        regions=tuple(regions),
        parameter_names=tuple(program.theta_names),
        input_names=tuple(program.input_names),
        theta_lb=freeze(np.array(program.theta_lb, float)),
        theta_ub=freeze(np.array(program.theta_ub, float)),
        continuous=continuous,
        metadata=dict(metadata or {}),
    )
