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
        """Parse the bytes of a partition file; :class:`PartitionFileError` (naming ``label``) if invalid.

        Checks, in order: the zip container, the metadata (format name, then
        format version, before anything else is read), then every array's
        presence, dtype, shape and values, so a damaged file is refused with
        one line saying what is wrong instead of failing later in an exporter.
        """
        try:
            members = _zip_members(data)
            meta = _read_metadata(members)
            arrays = {key: _read_member(members, key) for key in _ARRAYS if f"{key}.npy" in members.names}
            return cls._from_arrays(arrays, meta)
        except PartitionFileError as exc:
            raise PartitionFileError(f"{label}: {exc}") from None
        except Exception as exc:  # anything not foreseen above: still one line naming the file
            raise PartitionFileError(f"{label}: partition file is inconsistent ({type(exc).__name__}: {exc})") from None

    @classmethod
    def _from_arrays(cls, a: dict, meta: dict) -> "Partition":
        names, inputs = _name_list(meta, "parameters"), _name_list(meta, "inputs")
        M, p, nu = meta["n_regions"], len(names), len(inputs)
        for key in _ARRAYS:
            if key not in a and key not in _OPTIONAL:
                raise PartitionFileError(f"array {key!r} ({key}.npy) is missing")
        ro = _index_array(a, "row_offsets", (M + 1,))
        R = _offsets(ro, "row_offsets", "rows of H")
        H = _float_array(a, "H", (R, p))
        h = _float_array(a, "h", (R,))
        F = _float_array(a, "F", (M, nu, p))
        g = _float_array(a, "g", (M, nu))
        gamma = _float_array(a, "gamma", (M, p, p))
        alpha = _float_array(a, "alpha", (M, p))
        beta = _float_array(a, "beta", (M,))
        K_raw = a["K"]
        nz = K_raw.shape[1] if K_raw.ndim == 3 else None
        K = _float_array(a, "K", (M, nz, p))
        k = _float_array(a, "k", (M, nz))
        active = _index_array(a, "active", (None,))
        ao = _index_array(a, "active_offsets", (M + 1,))
        _offsets(ao, "active_offsets", "active rows")
        _check_offsets_end(ao, "active_offsets", active.shape[0])
        if active.size and active.min() < 0:
            raise PartitionFileError("array 'active' holds negative row indices")
        point = _float_array(a, "point", (M, p), finite=False)
        seq = _index_array(a, "sequence", (M, None)) if "sequence" in a else np.zeros((M, 0), dtype=np.int64)
        lb = _float_array(a, "theta_lb", (p,))
        ub = _float_array(a, "theta_ub", (p,))
        if np.any(lb > ub):
            raise PartitionFileError("parameter box is empty (theta_lb > theta_ub)")
        regions = []
        for i in range(M):
            regions.append(
                Region(
                    H=freeze(H[ro[i]:ro[i + 1]].copy()),
                    h=freeze(h[ro[i]:ro[i + 1]].copy()),
                    F=freeze(F[i].copy()),
                    g=freeze(g[i].copy()),
                    gamma=freeze(gamma[i].copy()),
                    alpha=freeze(alpha[i].copy()),
                    beta=float(beta[i]),
                    K=freeze(K[i].copy()),
                    k=freeze(k[i].copy()),
                    active=tuple(int(x) for x in active[ao[i]:ao[i + 1]]),
                    point=freeze(point[i].copy()),
                    sequence=tuple(int(x) for x in seq[i]),
                )
            )
        return cls(
            name=meta["name"],
            regions=tuple(regions),
            parameter_names=names,
            input_names=inputs,
            theta_lb=freeze(lb.copy()),
            theta_ub=freeze(ub.copy()),
            continuous=bool(meta.get("continuous", False)),
            metadata=meta,
        )


# ------------------------------------------------------------ file reading
_ARRAYS = ("row_offsets", "H", "h", "F", "g", "gamma", "alpha", "beta", "K", "k",
           "active_offsets", "active", "point", "sequence", "theta_lb", "theta_ub")
_OPTIONAL = frozenset({"sequence"})
_MAX_UNPACKED = 4 << 30  # refuse files that claim to unpack to more than 4 GiB


class _Members:
    """The ``.npy`` members of a partition zip, by file name."""

    def __init__(self, zf: zipfile.ZipFile):
        self.zf = zf
        self.names = {info.filename: info for info in zf.infolist()}


def _zip_members(data: bytes) -> _Members:
    if not data:
        raise PartitionFileError("not a readable partition file (corrupt or truncated: the file is empty)")
    try:
        zf = zipfile.ZipFile(io.BytesIO(data))
    except zipfile.BadZipFile:
        if not data.startswith(b"PK"):
            raise PartitionFileError("not a readable partition file (corrupt or truncated: not a zip archive)") from None
        raise PartitionFileError("not a readable partition file (corrupt or truncated: "
                                 "its zip directory is missing or damaged)") from None
    except Exception as exc:  # e.g. ValueError or OSError from a damaged directory
        raise PartitionFileError(f"not a readable partition file (corrupt or truncated: {_reason(exc)})") from None
    members = _Members(zf)
    if sum(info.file_size for info in members.names.values()) > _MAX_UNPACKED:
        raise PartitionFileError("partition file claims to unpack to more than 4 GiB; refusing to read it")
    return members


def _read_member(members: _Members, key: str) -> np.ndarray:
    name = f"{key}.npy"
    try:
        payload = members.zf.read(members.names[name])
    except Exception as exc:  # BadZipFile (bad CRC, bad header), zlib.error, EOFError, NotImplementedError, ...
        raise PartitionFileError(f"not a readable partition file (corrupt or truncated: member {name}: "
                                 f"{_reason(exc)})") from None
    try:
        return np.lib.format.read_array(io.BytesIO(payload), allow_pickle=False)
    except Exception as exc:  # ValueError (bad header, object arrays), EOFError, ...
        raise PartitionFileError(f"member {name} is not a valid .npy array ({_reason(exc)})") from None


def _reason(exc: BaseException) -> str:
    kind = type(exc).__name__
    if kind == "error":  # zlib.error, struct.error: name the module too
        kind = f"{type(exc).__module__}.error"
    text = " ".join(str(exc).split())
    return f"{kind}: {text}" if text else kind


def _read_metadata(members: _Members) -> dict:
    if "metadata.npy" not in members.names:
        if not any(n.endswith(".npy") for n in members.names):
            raise PartitionFileError("not a partition file (a zip archive without .npy arrays)")
        raise PartitionFileError("partition metadata (metadata.npy) is missing")
    arr = _read_member(members, "metadata")
    if arr.ndim != 0 or arr.dtype.kind not in "US":
        raise PartitionFileError(f"partition metadata is not a JSON string (a {arr.dtype} array of shape {arr.shape})")
    text = arr.item()
    if isinstance(text, bytes):
        text = text.decode("utf-8", "replace")
    try:
        meta = json.loads(text)
    except ValueError as exc:
        raise PartitionFileError(f"partition metadata is not valid JSON ({_reason(exc)})") from None
    if not isinstance(meta, dict):
        raise PartitionFileError(f"partition metadata is a JSON {type(meta).__name__}, expected an object")
    fmt = meta.get("format")
    if fmt != FORMAT_NAME:
        found = "has no format name" if fmt is None else f"format {_short(fmt)}"
        raise PartitionFileError(f"not an empc partition file ({found}, expected {FORMAT_NAME!r})")
    version = meta.get("format_version")
    if version is None:
        raise PartitionFileError("partition metadata has no format_version")
    if not isinstance(version, int) or isinstance(version, bool):
        raise PartitionFileError(f"partition format_version {_short(version)} is not an integer")
    if version > FORMAT_VERSION:
        raise PartitionFileError(
            f"partition format version {version} is newer than this empc supports "
            f"({FORMAT_VERSION}); upgrade empc or solve the problem again"
        )
    if version < 1:
        readable = "1" if FORMAT_VERSION == 1 else f"1 to {FORMAT_VERSION}"
        raise PartitionFileError(f"partition format version {version} does not exist (this empc reads version {readable})")
    from .schema import MAX_NAME_LENGTH, NAME_RE

    name = meta.get("name")
    if not isinstance(name, str) or len(name) > MAX_NAME_LENGTH or not NAME_RE.match(name):
        raise PartitionFileError(f"partition name {_short(name)} is not a valid problem name "
                                 f"([A-Za-z_][A-Za-z0-9_]*, at most {MAX_NAME_LENGTH} characters)")
    n = meta.get("n_regions")
    if not isinstance(n, int) or isinstance(n, bool) or n < 0:
        raise PartitionFileError(f"partition metadata n_regions {_short(n)} is not a count")
    for key in ("units", "tolerances", "timing", "stats"):
        if key in meta and not isinstance(meta[key], dict):
            raise PartitionFileError(f"partition metadata {key} is not a JSON object")
    for key in ("problem_sha256", "source", "backend", "empc_version"):
        if key in meta and not isinstance(meta[key], str):
            raise PartitionFileError(f"partition metadata {key} is not a string")
    return meta


def _short(value) -> str:
    text = repr(value)
    return text if len(text) <= 40 else text[:37] + "..."


def _name_list(meta: dict, key: str) -> tuple:
    names = meta.get(key)
    if not isinstance(names, list) or not all(isinstance(n, str) and n for n in names):
        raise PartitionFileError(f"partition metadata {key} is not a list of names")
    return tuple(names)


def _check_shape(key: str, arr: np.ndarray, shape: tuple) -> None:
    ok = arr.ndim == len(shape) and all(want is None or want == got for want, got in zip(shape, arr.shape))
    if not ok:
        want = "(" + ", ".join("any" if s is None else str(s) for s in shape) + ("," if len(shape) == 1 else "") + ")"
        raise PartitionFileError(f"array {key!r} has shape {tuple(arr.shape)}, expected {want} "
                                 f"(from the metadata's parameters, inputs and n_regions)")


def _float_array(a: dict, key: str, shape: tuple, finite: bool = True) -> np.ndarray:
    arr = a[key]
    if arr.dtype.kind not in "fiu":
        raise PartitionFileError(f"array {key!r} has dtype {arr.dtype}, expected float64")
    _check_shape(key, arr, shape)
    arr = arr.astype(np.float64, copy=False)
    if finite and not np.all(np.isfinite(arr)):
        raise PartitionFileError(f"array {key!r} holds NaN or infinite values")
    return arr


def _index_array(a: dict, key: str, shape: tuple) -> np.ndarray:
    arr = a[key]
    if arr.dtype.kind not in "iu":
        raise PartitionFileError(f"array {key!r} has dtype {arr.dtype}, expected int64")
    _check_shape(key, arr, shape)
    if arr.dtype.kind == "u" and arr.size and int(arr.max()) > np.iinfo(np.int64).max:
        raise PartitionFileError(f"array {key!r} holds indices out of range")
    return arr.astype(np.int64, copy=False)


def _offsets(offs: np.ndarray, key: str, what: str) -> int:
    """The total that ``offs`` (a cumulative count starting at 0) ends at; checks it never decreases."""
    if offs[0] != 0 or np.any(np.diff(offs) < 0):
        raise PartitionFileError(f"array {key!r} does not count {what} up from 0")
    return int(offs[-1])


def _check_offsets_end(offs: np.ndarray, key: str, total: int) -> None:
    if int(offs[-1]) != total:
        raise PartitionFileError(f"array {key!r} ends at {int(offs[-1])}, but there are {total}")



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
