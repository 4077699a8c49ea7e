"""Faults, each through a real ``python -m empc_cli`` (or Python) child process.

* SIGKILL during ``empc solve`` leaves out/ byte for byte and mtime for mtime as it was.
* Ctrl-C (SIGINT) during ``empc solve``, ``verify`` and ``simulate``: exit 130, the single
  stderr line ``error: interrupted``, no traceback, out/ unchanged.
* A SIGKILL between the temp-file write and the rename of ``atomic_write_many`` /
  ``atomic_write_bytes``: every destination file is either its old or its new version,
  never a partial one; the temp files left behind are hidden ``.<name>.<host>-<pid>.*.tmp``
  files that no glob of real files picks up, and the next write of the same file removes
  them (not while their writer is still alive).
* Damaged partition files (truncated, flipped bytes, missing members, wrong dtypes or
  shapes, bad metadata, a newer format version, another format): ``empc export`` and
  ``empc verify`` exit 2 with one ``error: <file>: <what>`` line, never a traceback.
"""

from __future__ import annotations

import io
import json
import os
import shutil
import signal
import subprocess
import sys
import textwrap
import time
import zipfile
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np
import pytest

from empc_cli import fileio
from empc_cli.errors import PartitionFileError
from empc_cli.partition import FORMAT_VERSION, Partition

ROOT = Path(__file__).resolve().parents[1]
PROBLEMS = ROOT / "problems"
ENV = {**os.environ, "PYTHONPATH": os.pathsep.join(filter(None, [str(ROOT), os.environ.get("PYTHONPATH")]))}

pytestmark = pytest.mark.skipif(os.name != "posix", reason="POSIX signals (SIGKILL, SIGINT) are needed")


# ------------------------------------------------------------------ helpers
def empc(*args, cwd) -> subprocess.Popen:
    """Start ``python -m empc_cli ARGS`` in ``cwd`` (stdout and stderr captured as text)."""
    return subprocess.Popen([sys.executable, "-m", "empc_cli", *map(str, args)], cwd=cwd, env=ENV,
                            stdin=subprocess.DEVNULL, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def run(*args, cwd, timeout=600) -> subprocess.CompletedProcess:
    p = empc(*args, cwd=cwd)
    out, err = p.communicate(timeout=timeout)
    return subprocess.CompletedProcess(p.args, p.returncode, out, err)


def out_state(directory: Path) -> dict:
    """{name: (bytes, mtime_ns)} of every file in ``directory``, hidden ones included."""
    return {p.name: (p.read_bytes(), p.stat().st_mtime_ns) for p in sorted(directory.iterdir()) if p.is_file()}


def temp_files(directory: Path) -> list:
    return sorted(p.name for p in directory.iterdir() if p.name.endswith(fileio.TEMP_SUFFIX))


def copy_workdir(src: Path, dst: Path) -> Path:
    shutil.copytree(src, dst, copy_function=shutil.copy2)
    return dst


@pytest.fixture(scope="module")
def solved(tmp_path_factory):
    """A working directory with problems/ and an out/ from an earlier solve and export of
    drone_xN (timed: it sets the kill delays), flappy and double_integrator."""
    base = tmp_path_factory.mktemp("faults") / "base"
    shutil.copytree(PROBLEMS, base / "problems")
    t0 = time.perf_counter()
    res = run("solve", "problems/drone_xN.yaml", "-q", cwd=base)
    solve_s = time.perf_counter() - t0
    assert res.returncode == 0, res.stderr
    res = run("solve", "problems/flappy.yaml", "problems/double_integrator.yaml", "-q", cwd=base)
    assert res.returncode == 0, res.stderr
    res = run("export", "--search", "sequential", "-q", cwd=base)  # sequential: the fastest to generate
    assert res.returncode == 0, res.stderr
    names = sorted(p.name for p in (base / "out").iterdir())
    assert names == ["double_integrator.partition.npz", "double_integrator.py", "drone_xN.partition.npz",
                     "drone_xN.py", "flappy.partition.npz", "flappy.py"], names
    return base, solve_s


# ------------------------------------------------------------------ SIGKILL during solve
def test_sigkill_during_solve_leaves_out_unchanged(solved, tmp_path):
    base, solve_s = solved
    work = copy_workdir(base, tmp_path / "w")
    out = work / "out"
    before = out_state(out)
    # the solve writes its partition only at its very end: kill well before that
    delays = [d for d in (0.3, 1.0, 2.0) if d < 0.5 * solve_s] or [0.1 * solve_s, 0.3 * solve_s]
    for delay in delays:
        p = empc("solve", "problems/drone_xN.yaml", "-q", cwd=work)
        time.sleep(delay)
        assert p.poll() is None, f"the solve ended within {delay} s; the kill came too late to test anything"
        p.kill()
        p.communicate(timeout=60)
        assert p.returncode == -signal.SIGKILL
        assert out_state(out) == before, f"out/ changed after a SIGKILL at {delay} s"
        assert temp_files(out) == []
    # (left alone, the same command replaces out/drone_xN.partition.npz: the fixture's run wrote it)
    Partition.load(out / "drone_xN.partition.npz")


# ------------------------------------------------------------------ Ctrl-C
SIGINT_CASES = [
    # (command, delays in seconds; the first solve delay lands while the CLI is still importing,
    # "half": half the solve's time, at most 3 s)
    (("solve", "problems/drone_xN.yaml"), (0.4, 1.0, "half")),
    (("verify", "problems/flappy.yaml"), (1.5, 4.0)),           # 2000 MILP solves: ~a minute
    (("simulate", "problems/flappy.yaml", "--games", "1000"), (1.5, 4.0)),
]


@pytest.mark.parametrize("command,delays", SIGINT_CASES, ids=[c[0][0] for c in SIGINT_CASES])
def test_ctrl_c_exits_130_with_one_line(solved, tmp_path, command, delays):
    base, solve_s = solved
    work = copy_workdir(base, tmp_path / "w")
    out = work / "out"
    before = out_state(out)
    for delay in delays:
        delay = min(0.5 * solve_s, 3.0) if delay == "half" else delay
        p = empc(*command, cwd=work)  # not --quiet: the progress display is running
        time.sleep(delay)
        assert p.poll() is None, f"{command[0]} ended within {delay} s; nothing to interrupt"
        p.send_signal(signal.SIGINT)
        stdout, stderr = p.communicate(timeout=60)
        assert (p.returncode, stderr) == (130, "error: interrupted\n"), (delay, p.returncode, stderr)
        assert stdout == ""
        assert out_state(out) == before, f"out/ changed after Ctrl-C at {delay} s"


# ------------------------------------------------------------------ SIGKILL between temp write and rename
CHILD = textwrap.dedent("""
    import os, sys
    from pathlib import Path
    from empc_cli import fileio

    mode, stop_before, out = sys.argv[1], int(sys.argv[2]), Path(sys.argv[3])
    names = sys.argv[4:]
    real_replace, renames = os.replace, [0]

    def replace(src, dst):
        # every temp file is complete by now; block before rename number `stop_before`
        if renames[0] == stop_before:
            print("ready", flush=True)
            sys.stdin.readline()  # the parent SIGKILLs us here
        renames[0] += 1
        real_replace(src, dst)

    if stop_before >= 0:
        os.replace = replace
    data = {out / n: (n + ":new:").encode() * 20000 for n in names}
    if mode == "many":
        fileio.atomic_write_many(data)
    else:
        for path, blob in data.items():
            fileio.atomic_write_bytes(path, blob)
    print("done", flush=True)
""")

TARGETS = ["a.partition.npz", "a.py", "b.py"]


def start_writer(mode, stop_before, out, names):
    return subprocess.Popen([sys.executable, "-c", CHILD, mode, str(stop_before), str(out), *names], env=ENV,
                            stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


@pytest.mark.parametrize("mode,stop_before", [("many", 0), ("many", 1), ("many", 2), ("bytes", 0), ("bytes", 2)])
def test_sigkill_between_temp_write_and_rename(tmp_path, mode, stop_before):
    out = tmp_path / "out"
    out.mkdir()
    old = {n: (n + ":old:").encode() * 5000 for n in TARGETS}
    new = {n: (n + ":new:").encode() * 20000 for n in TARGETS}
    for n, blob in old.items():
        (out / n).write_bytes(blob)
    p = start_writer(mode, stop_before, out, TARGETS)
    assert p.stdout.readline().strip() == "ready", p.stderr.read()
    # blocked before rename number `stop_before`: its temp files exist, and their writer is alive
    temps = temp_files(out)
    left = len(TARGETS) - stop_before if mode == "many" else 1
    assert len(temps) == left, temps
    assert all(fileio.remove_stale_temp_files(out / n) == [] for n in TARGETS), "removed a live writer's temp file"
    p.kill()
    p.communicate(timeout=60)
    assert p.returncode == -signal.SIGKILL
    # each destination is wholly old or wholly new: new for those renamed before the kill
    for i, n in enumerate(TARGETS):
        assert (out / n).read_bytes() == (new[n] if i < stop_before else old[n]), n
    # what a SIGKILL leaves: complete, hidden temp files named after their target and owner
    assert temp_files(out) == temps
    for t in temps:
        target = next(n for n in TARGETS if t.startswith(f".{n}.{fileio._host()}-{p.pid}."))
        assert (out / t).read_bytes() == new[target]
    assert sorted(q.name for q in out.glob("*.partition.npz")) == ["a.partition.npz"]
    assert sorted(q.name for q in out.glob("*.py")) == ["a.py", "b.py"]
    assert sum(len(fileio.stale_temp_files(out / n)) for n in TARGETS) == len(temps)
    # the next successful write of the same files removes them
    q = start_writer(mode, -1, out, TARGETS)
    stdout, stderr = q.communicate(timeout=60)
    assert (q.returncode, stdout.strip()) == (0, "done"), stderr
    assert temp_files(out) == []
    assert {n: (out / n).read_bytes() for n in TARGETS} == new


def test_partition_save_cleans_up_after_a_killed_save(tmp_path):
    """Partition.save is atomic_write_bytes: a stale temp of a killed save goes with the next save."""
    from test_partition import one_d_partition

    out = tmp_path / "out"
    out.mkdir()
    dead = subprocess.Popen([sys.executable, "-c", "pass"])
    dead.wait()
    stale = out / f".oned.partition.npz.{fileio._host()}-{dead.pid}.abcd1234.tmp"
    stale.write_bytes(b"half a partit")
    other_host = out / ".oned.partition.npz.otherhost-1.abcd1234.tmp"
    other_host.write_bytes(b"someone else's")
    one_d_partition().save(out / "oned.partition.npz")
    assert not stale.exists() and other_host.exists()
    assert Partition.load(out / "oned.partition.npz").n_regions == 2


# ------------------------------------------------------------------ damaged partition files
def _members(data: bytes) -> dict:
    with np.load(io.BytesIO(data), allow_pickle=False) as z:
        return {k: z[k] for k in z.files}


def _pack(arrays: dict) -> bytes:
    buf = io.BytesIO()
    np.savez(buf, **arrays)
    return buf.getvalue()


_DROP = object()


def _with_meta(data: bytes, **changes) -> bytes:
    a = _members(data)
    meta = json.loads(str(a["metadata"]))
    for k, v in changes.items():
        if v is _DROP:
            meta.pop(k, None)
        else:
            meta[k] = v
    a["metadata"] = np.array(json.dumps(meta))
    return _pack(a)


def _with_arrays(data: bytes, drop=(), **changes) -> bytes:
    a = _members(data)
    for k in drop:
        a.pop(k)
    a.update(changes)
    return _pack(a)


def _member_offsets(data: bytes, name: str):
    """(offset of the member's data, its compressed size, offset of its local header)."""
    info = zipfile.ZipFile(io.BytesIO(data)).getinfo(name)
    head = data[info.header_offset:info.header_offset + 30]
    extra = int.from_bytes(head[26:28], "little") + int.from_bytes(head[28:30], "little")
    return info.header_offset + 30 + extra, info.compress_size, info.header_offset


def _flip(data: bytes, offset: int) -> bytes:
    b = bytearray(data)
    b[offset] ^= 0xFF
    return bytes(b)


def _npy(arr) -> bytes:
    buf = io.BytesIO()
    np.save(buf, arr)
    return buf.getvalue()


def _zip(files: dict) -> bytes:
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w") as z:
        for name, blob in files.items():
            z.writestr(name, blob)
    return buf.getvalue()


def damaged_variants(data: bytes) -> dict:
    """{case: (bytes, fragment the one-line error must contain)} from a good partition file."""
    a = _members(data)
    M = a["F"].shape[0]
    v = {}
    for cut in (0, 1, 4, 64, len(data) // 2, len(data) - 22, len(data) - 1):
        v[f"truncated_at_{cut}"] = (data[:cut], "corrupt or truncated")
    for name in ("metadata.npy", "H.npy", "F.npy"):
        off, size, _ = _member_offsets(data, name)
        v[f"flipped_byte_in_{name}"] = (_flip(data, off + size // 2), f"member {name}")
    _, _, header = _member_offsets(data, "H.npy")
    v["flipped_byte_in_local_header"] = (_flip(data, header + 30), "corrupt or truncated")
    v["flipped_byte_in_end_record"] = (_flip(data, len(data) - 22), "corrupt or truncated")
    v["not_a_zip"] = (b"garbage, not a zip archive\n" * 10, "not a zip archive")
    v["plain_npy"] = (_npy(np.zeros(3)), "not a zip archive")
    v["zip_without_arrays"] = (_zip({"readme.txt": b"hello"}), "without .npy arrays")
    v["missing_member_H"] = (_with_arrays(data, drop=("H",)), "array 'H' (H.npy) is missing")
    v["missing_member_metadata"] = (_with_arrays(data, drop=("metadata",)), "metadata (metadata.npy) is missing")
    v["H_as_strings"] = (_with_arrays(data, H=a["H"].astype(str)), "array 'H' has dtype <U")
    v["H_complex"] = (_with_arrays(data, H=a["H"].astype(complex)), "array 'H' has dtype complex128")
    v["row_offsets_float"] = (_with_arrays(data, row_offsets=a["row_offsets"].astype(float)),
                              "array 'row_offsets' has dtype float64, expected int64")
    v["beta_bool"] = (_with_arrays(data, beta=np.ones(M, dtype=bool)), "array 'beta' has dtype bool")
    v["g_wrong_shape"] = (_with_arrays(data, g=np.zeros((M, 2))), f"array 'g' has shape ({M}, 2), expected ({M}, 1)")
    v["H_wrong_columns"] = (_with_arrays(data, H=np.zeros((a["H"].shape[0], 3))), "array 'H' has shape")
    v["row_offsets_short"] = (_with_arrays(data, row_offsets=a["row_offsets"][:-1]), "array 'row_offsets' has shape")
    ro = a["row_offsets"].copy()
    ro[2], ro[3] = ro[3], ro[2]
    v["row_offsets_decreasing"] = (_with_arrays(data, row_offsets=ro), "'row_offsets' does not count")
    v["theta_lb_scalar"] = (_with_arrays(data, theta_lb=np.array(1.0)), "array 'theta_lb' has shape ()")
    H = a["H"].copy()
    H[0, 0] = np.nan
    v["H_nan"] = (_with_arrays(data, H=H), "array 'H' holds NaN")
    v["metadata_not_json"] = (_with_arrays(data, metadata=np.array("{not json")), "metadata is not valid JSON")
    v["metadata_json_list"] = (_with_arrays(data, metadata=np.array("[1, 2]")), "metadata is a JSON list")
    v["metadata_int"] = (_with_arrays(data, metadata=np.array(7)), "metadata is not a JSON string")
    v["format_version_next"] = (_with_meta(data, format_version=FORMAT_VERSION + 1),
                                f"format version {FORMAT_VERSION + 1} is newer than this empc supports")
    v["format_version_far_future"] = (_with_meta(data, format_version=1000), "format version 1000 is newer")
    v["format_version_missing"] = (_with_meta(data, format_version=_DROP), "has no format_version")
    v["format_version_string"] = (_with_meta(data, format_version="1"), "format_version '1' is not an integer")
    v["format_version_zero"] = (_with_meta(data, format_version=0), "format version 0 does not exist")
    v["format_name_wrong"] = (_with_meta(data, format="other-partition"), "not an empc partition file (format 'other")
    v["format_name_missing"] = (_with_meta(data, format=_DROP), "not an empc partition file (has no format name")
    v["name_path_traversal"] = (_with_meta(data, name="../../evil"), "'../../evil' is not a valid problem name")
    v["n_regions_wrong"] = (_with_meta(data, n_regions=M + 1), "array 'row_offsets' has shape")
    v["parameters_not_a_list"] = (_with_meta(data, parameters="x1"), "parameters is not a list of names")
    v["units_not_an_object"] = (_with_meta(data, units=[1]), "units is not a JSON object")
    return v


# Every case goes through the loader in-process; through the CLI (a process each, ~1 s) go
# these: `empc export FILE` on one or more of every kind, `empc verify` on a few of those.
EXPORT_CASES = ["truncated_at_0", "truncated_at_4", "truncated_at_64", "flipped_byte_in_H.npy",
                "flipped_byte_in_local_header", "not_a_zip", "missing_member_H", "missing_member_metadata",
                "H_as_strings", "g_wrong_shape", "row_offsets_decreasing", "metadata_not_json", "metadata_json_list",
                "format_version_next", "format_version_missing", "format_name_wrong", "name_path_traversal",
                "units_not_an_object"]
VERIFY_CASES = ["truncated_at_64", "flipped_byte_in_H.npy", "missing_member_H", "H_as_strings", "metadata_not_json",
                "format_version_next", "format_name_wrong", "name_path_traversal"]


def _one_error_line(res, label: str, fragment: str) -> str:
    lines = res.stderr.splitlines()
    assert res.returncode == 2, (res.returncode, res.stderr)
    assert len(lines) == 1 and lines[0].startswith(f"error: {label}: "), res.stderr
    assert fragment in lines[0], (fragment, lines[0])
    assert "Traceback" not in res.stderr and res.stdout == ""
    return lines[0]


@pytest.fixture(scope="module")
def damaged(solved):
    base, _ = solved
    good = (base / "out" / "double_integrator.partition.npz").read_bytes()
    return damaged_variants(good)


def test_damaged_partition_one_line_from_the_loader(damaged):
    for case, (blob, fragment) in damaged.items():
        with pytest.raises(PartitionFileError) as info:
            Partition.from_bytes(blob, "out/x.partition.npz")
        message = str(info.value)
        assert message.startswith("out/x.partition.npz: ") and fragment in message, (case, message)
        assert "\n" not in message, case


def test_every_flipped_byte_is_refused_or_harmless(solved):
    """Flip every 5th byte of a real partition file: a clear PartitionFileError, or the same partition."""
    base, _ = solved
    good = (base / "out" / "double_integrator.partition.npz").read_bytes()
    ref = Partition.from_bytes(good).to_bytes()
    for off in range(0, len(good), 5):
        try:
            back = Partition.from_bytes(_flip(good, off), "f.npz")
        except PartitionFileError as exc:
            assert str(exc).startswith("f.npz: ") and "inconsistent" not in str(exc), (off, str(exc))
        else:
            assert back.to_bytes() == ref, off


def test_damaged_partition_cli_export_and_verify(solved, damaged, tmp_path):
    """Through the CLI: `empc export FILE` and `empc verify PROBLEM` (reading out/<name>.partition.npz)."""
    assert set(VERIFY_CASES) <= set(EXPORT_CASES) <= set(damaged)
    jobs = []
    for i, case in enumerate(EXPORT_CASES):
        blob, fragment = damaged[case]
        work = tmp_path / f"c{i:02d}"
        (work / "problems").mkdir(parents=True)
        shutil.copy(PROBLEMS / "double_integrator.yaml", work / "problems")
        (work / "out").mkdir()
        (work / "out" / "double_integrator.partition.npz").write_bytes(blob)
        (work / "bad.partition.npz").write_bytes(blob)
        jobs.append((case, work, ("export", "bad.partition.npz"), "bad.partition.npz", fragment))
        if case in VERIFY_CASES:
            jobs.append((case, work, ("verify", "problems/double_integrator.yaml", "-n", "5"),
                         "out/double_integrator.partition.npz", fragment))

    def check(job):
        case, work, args, label, fragment = job
        res = run(*args, cwd=work, timeout=120)
        try:
            _one_error_line(res, label, fragment)
        except AssertionError as exc:
            raise AssertionError(f"{case}: empc {' '.join(args)}: {exc}") from None
        assert sorted(p.name for p in (work / "out").iterdir()) == ["double_integrator.partition.npz"], case

    with ThreadPoolExecutor(max_workers=4) as pool:
        list(pool.map(check, jobs))
