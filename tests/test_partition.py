"""Partition data model and file format: round trip, determinism, bad files."""

import io
import json
import zipfile

import numpy as np
import pytest

from empc_cli.errors import PartitionFileError
from empc_cli.partition import FORMAT_VERSION, Partition, assemble_partition
from empc_cli.program import MPQP, CriticalRegion


def one_d_partition():
    """min ½z² − θz s.t. z ≤ 1, θ ∈ [−2, 2]: z = θ for θ ≤ 1, z = 1 for θ ≥ 1."""
    prog = MPQP.create([[1.0]], [[-1.0]], None, [[1.0]], [1.0], None, [-2.0], [2.0], theta_names=["th"], input_names=["u"])
    crs = [
        CriticalRegion(np.array([[1.0], [-1.0]]), np.array([1.0, 2.0]), np.array([[1.0]]), np.array([0.0]), (), np.array([-0.5]), 1.5),
        CriticalRegion(np.array([[-1.0], [1.0]]), np.array([-1.0, 2.0]), np.array([[0.0]]), np.array([1.0]), (0,), np.array([1.5]), 0.5),
    ]
    return assemble_partition("oned", prog, crs, metadata={"backend": "hand", "problem_sha256": "abc"})


def test_law_and_cost_by_hand():
    part = one_d_partition()
    for th in np.linspace(-2, 2, 41):
        z = min(th, 1.0)
        assert part.evaluate([th])[0] == pytest.approx(z)
        assert part.cost([th]) == pytest.approx(0.5 * z * z - th * z)
    assert np.isnan(part.evaluate([2.5])).all()
    assert np.isnan(part.cost([-3.0]))
    assert list(part.containing([1.0])) == [0, 1]


def test_round_trip_and_determinism(tmp_path):
    part = one_d_partition()
    data = part.to_bytes()
    assert data == one_d_partition().to_bytes()
    path = part.save(tmp_path / "oned.partition.npz")
    back = Partition.load(path)
    assert back.n_regions == 2 and back.parameter_names == ("th",) and back.input_names == ("u",)
    assert back.metadata["format_version"] == FORMAT_VERSION
    assert back.metadata["problem_sha256"] == "abc"
    for a, b in zip(part.regions, back.regions):
        for f in ("H", "h", "F", "g", "gamma", "alpha", "K", "k", "point"):
            np.testing.assert_array_equal(getattr(a, f), getattr(b, f))
        assert a.beta == b.beta and a.active == b.active
    assert back.to_bytes() == data


def test_numpy_alone_reads_it(tmp_path):
    path = one_d_partition().save(tmp_path / "p.npz")
    with np.load(path, allow_pickle=False) as z:
        meta = json.loads(str(z["metadata"]))
        assert meta["parameters"] == ["th"]
        assert z["row_offsets"].tolist() == [0, 2, 4]


@pytest.mark.parametrize("cut", [0, 10, 200, -20])
def test_truncated_or_garbage_file(tmp_path, cut):
    data = one_d_partition().to_bytes()
    bad = tmp_path / "bad.npz"
    bad.write_bytes(data[:cut] if cut else b"not a zip at all")
    with pytest.raises(PartitionFileError) as info:
        Partition.load(bad)
    assert "bad.npz" in str(info.value)


def test_newer_format_refused(tmp_path):
    data = one_d_partition().to_bytes()
    src = zipfile.ZipFile(io.BytesIO(data))
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w") as dst:
        for item in src.infolist():
            payload = src.read(item)
            if item.filename == "metadata.npy":
                meta = json.loads(str(np.load(io.BytesIO(payload))))
                meta["format_version"] = FORMAT_VERSION + 1
                out = io.BytesIO()
                np.save(out, np.array(json.dumps(meta)))
                payload = out.getvalue()
            dst.writestr(item.filename, payload)
    path = tmp_path / "new.npz"
    path.write_bytes(buf.getvalue())
    with pytest.raises(PartitionFileError, match=f"version {FORMAT_VERSION + 1}"):
        Partition.load(path)


def test_missing_file(tmp_path):
    with pytest.raises(PartitionFileError, match="cannot read"):
        Partition.load(tmp_path / "nope.npz")
