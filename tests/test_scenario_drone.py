"""The drone scenario: exact plant by hand, Kalman filter, period jitter, the real law, `empc simulate`."""

import importlib.util
import json
import math
import shutil
from importlib.metadata import entry_points
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from empc_cli.errors import PluginError
from empc_scenario_drone import Config, KalmanFilter, exact, euler, model_constants, scenario, simulate
from empc_scenario_drone.yaw import exact_expm, periods, reference

ROOT = Path(__file__).resolve().parents[1]
HAVE_MPL = importlib.util.find_spec("matplotlib") is not None
K1, K2, TS = 92.880, 3.717, 0.02
TIMING = ("eval_us_min", "eval_us_median", "eval_us_max")


def _no_timing(result: dict) -> dict:
    """The result without what depends on the machine's speed."""
    return {k: v for k, v in result.items() if k not in TIMING and k != "summary"}


# ------------------------------------------------------------------- models
def test_exact_step_is_the_hand_computed_matrix_exponential():
    h = 0.023
    Phi, Gam = exact(K1, K2, h)
    Pe, Ge = exact_expm(K1, K2, h)               # scipy.linalg.expm of the augmented 3×3 system
    assert Phi == pytest.approx(Pe, abs=1e-14) and Gam == pytest.approx(Ge, abs=1e-13)
    # ψ̇⁺ = e^{−K2 h} ψ̇ + K1 (1 − e^{−K2 h}) / K2 u; ψ⁺ = ψ + ∫₀ʰ ψ̇ dt
    a = math.exp(-K2 * h)
    s = (1 - a) / K2
    assert Phi == pytest.approx(np.array([[a, 0.0], [s, 1.0]]), abs=1e-14)
    assert Gam == pytest.approx(np.array([K1 * s, K1 * (h - s) / K2]), abs=1e-13)
    # one step from x = (0.3, -0.1), u = 0.02, against the closed form
    x = Phi @ np.array([0.3, -0.1]) + Gam * 0.02
    assert x[0] == pytest.approx(a * 0.3 + K1 * s * 0.02, abs=1e-14)
    assert x[1] == pytest.approx(-0.1 + 0.3 * s + K1 * (h - s) / K2 * 0.02, abs=1e-14)


def test_euler_model_is_the_problem_and_first_order_in_h():
    from empc_cli.loader import load_problem

    problem = load_problem(ROOT / "problems" / "drone.yaml")
    c = model_constants(problem)
    assert c == pytest.approx({"K1": K1, "K2": K2, "Ts": TS}, rel=1e-12)
    A, B = euler(K1, K2, TS)
    assert A == pytest.approx(np.asarray(problem.model.A), abs=1e-14)
    assert B == pytest.approx(np.asarray(problem.model.B)[:, 0], abs=1e-14)
    for h in (1e-3, 1e-4):                       # Euler and exact agree to O(h²)
        (Pe, Ge), (Pa, Ga) = euler(K1, K2, h), exact(K1, K2, h)
        assert np.max(np.abs(Pe - Pa)) < 10 * h * h and np.max(np.abs(Ge - Ga)) < 10 * K1 * h * h


def test_model_constants_refuses_another_model():
    bad = SimpleNamespace(name="other", model=SimpleNamespace(A=np.eye(2), B=np.array([[1.0], [1.0]]), Ts=0.1))
    with pytest.raises(PluginError, match="Euler yaw model"):
        model_constants(bad)


def test_periods_seeded_and_within_15_to_27_ms():
    for jitter in ("normal", "uniform"):
        h = periods(np.random.default_rng(3), 5000, Ts=TS, lo=0.015, hi=0.027, jitter=jitter)
        assert h.min() >= 0.015 and h.max() <= 0.027 and h.std() > 1e-3
        assert np.array_equal(h, periods(np.random.default_rng(3), 5000, Ts=TS, lo=0.015, hi=0.027, jitter=jitter))
    h = periods(np.random.default_rng(3), 5000, Ts=TS, lo=0.015, hi=0.027)
    assert abs(h.mean() - TS) < 5e-4                 # normal around Ts
    assert np.all(periods(np.random.default_rng(0), 10, Ts=TS, lo=0.015, hi=0.027, jitter="none") == TS)
    with pytest.raises(ValueError, match="jitter"):
        periods(np.random.default_rng(0), 10, Ts=TS, lo=0.015, hi=0.027, jitter="gamma")


def test_reference_and_its_derivative():
    ref, dref = reference(2.5, 1.0, 10.0)
    assert ref == pytest.approx(1.0) and dref == pytest.approx(0.0, abs=1e-12)
    ref, dref = reference(0.0, 0.7, 4.0)
    assert ref == 0.0 and dref == pytest.approx(0.7 * 2 * math.pi / 4.0)


# ------------------------------------------------------------------- filter
def test_kalman_filter_converges_on_a_noiseless_plant():
    rng = np.random.default_rng(1)
    # a filter that trusts its (wrong) initial estimate and distrusts the measurements
    kf = KalmanFilter(K1, K2, TS, q=(0.02, 0.001), r=(0.05, 0.01), x0=(1.0, 0.5), p0=0.01)
    x = np.array([0.0, 0.0])
    errors = []
    u_prev = h_prev = None
    for k in range(400):
        if k:
            kf.predict(u_prev, h_prev)
        errors.append(np.abs(kf.update(x) - x))
        u, h = 0.02 * math.sin(0.05 * k), rng.uniform(0.015, 0.027)
        Phi, Gam = exact(K1, K2, h)
        x = Phi @ x + Gam * u
        u_prev, h_prev = u, h
    errors = np.array(errors)
    assert errors[0].max() > 0.1                  # starts 1 rad/s and 0.5 rad off
    assert errors[100:].max() < 5e-3              # then only the Euler model error (≈ 0.2 % per step) remains
    assert np.allclose(kf.P, kf.P.T) and np.all(np.linalg.eigvalsh(kf.P) > 0)


def test_noiseless_run_estimates_the_state():
    def law(theta):                               # a fixed-gain tracker within the Δu bound
        du = 0.02 * (theta[4] - theta[1]) + 0.005 * (theta[3] - theta[0])
        return np.array([theta[2] + min(max(du, -0.005), 0.005)])

    cfg = Config(K1=K1, K2=K2, Ts=TS, duration=5.0, process_noise=0.0, noise_psi=0.0, noise_psi_dot=0.0,
                 x0_hat=(0.5, -0.2))
    tr = simulate(law, cfg)
    err = np.abs(tr.x_hat - tr.x)
    # P₀ = I: the first update already moves the wrong initial estimate onto the (exact) measurement
    assert err.max() < 5e-3 and np.abs(tr.y - tr.x).max() == 0.0
    assert np.abs(tr.x[:, 1] - tr.psi_ref).max() > 0.01           # the toy law does move the drone
    assert np.all((tr.h >= 0.015) & (tr.h <= 0.027)) and tr.t[-1] + tr.h[-1] >= 5.0


# ------------------------------------------------------ θ, NaN, options
def test_theta_by_name_clipped_and_nan_holds_the_input():
    seen = []

    def law(theta):
        seen.append(theta.copy())
        return np.array([np.nan])

    prob = SimpleNamespace(parameters=("psi_ref", "u_prev"), theta_names=("psi_ref", "u_prev"),
                           theta_lb=np.array([-0.5, -1.0]), theta_ub=np.array([0.5, 1.0]),
                           model=SimpleNamespace(A=np.array([[1 - K2 * TS, 0], [TS, 1]]),
                                                 B=np.array([[K1 * TS], [0]]), Ts=TS), constraints=None)
    out = scenario.run(prob, law, {"duration": 8.0, "seed": 2, "ref_amplitude": 1.0, "ref_period": 8.0})
    seen = np.array(seen)
    assert seen.shape == (out["steps"], 2)
    assert seen[:, 0].max() == 0.5 and seen[:, 0].min() == -0.5    # sin reaches ±1, clipped to ±0.5
    assert np.all(seen[:, 1] == 0.0)                                # the held input stays 0
    assert out["nan_steps"] == out["steps"] and out["clipped_steps"] > 0
    assert out["max_abs_u"] == 0.0 and out["violation_steps"] == 0


def test_unknown_parameter_and_window_are_refused():
    prob = SimpleNamespace(parameters=("psi", "yaw_rate"), theta_names=("psi", "yaw_rate"),
                           theta_lb=np.zeros(2), theta_ub=np.ones(2), constraints=None,
                           model=SimpleNamespace(A=np.array([[1 - K2 * TS, 0], [TS, 1]]),
                                                 B=np.array([[K1 * TS], [0]]), Ts=TS))
    with pytest.raises(PluginError, match="cannot supply 'yaw_rate'"):
        scenario.run(prob, lambda th: np.zeros(1), {"duration": 0.1})
    with pytest.raises(PluginError, match="no live window"):
        scenario.run(None, lambda th: np.zeros(1), {"window": True})
    with pytest.raises(ValueError, match="duration"):
        scenario.run(None, lambda th: np.zeros(1), {"duration": -1})


def test_render_checks_suffix_and_matplotlib(monkeypatch, tmp_path):
    with pytest.raises(PluginError, match="writes a .png figure"):
        scenario.run(None, lambda th: np.zeros(1), {"duration": 0.1, "render": str(tmp_path / "x.gif")})
    import empc_scenario_drone.plot as plot

    real = importlib.util.find_spec
    monkeypatch.setattr(plot.importlib.util, "find_spec", lambda n, *a: None if n == "matplotlib" else real(n, *a))
    with pytest.raises(PluginError, match=r"pip install 'empc\[plot\]'"):
        scenario.run(None, lambda th: np.zeros(1), {"duration": 0.1, "render": str(tmp_path / "x.png")})
    assert not (tmp_path / "x.png").exists()


def test_registered_as_entry_point():
    assert "drone" in {ep.name for ep in entry_points(group="empc.scenarios")}


# ------------------------------------------------------------ the real law
@pytest.fixture(scope="module")
def drone_export(tmp_path_factory):
    """problems/ and out/drone.{partition.npz,py} solved and exported once for this module."""
    from empc_cli.api import export_partition, partition_path, solve_problem
    from empc_cli.loader import load_problem

    root = tmp_path_factory.mktemp("drone")
    shutil.copytree(ROOT / "problems", root / "problems")
    problem = load_problem(root / "problems" / "drone.yaml")
    partition = solve_problem(problem)
    partition.save(partition_path(root / "out", problem.name))
    export_partition(partition, "python", tiebreak="obj", out_dir=root / "out")
    return root, problem


@pytest.fixture(scope="module")
def drone_law(drone_export):
    from empc_cli.api import load_module

    root, problem = drone_export
    return problem, load_module(root / "out" / "drone.py").drone


def test_exported_law_tracks_the_harmonic_reference(drone_law):
    problem, law = drone_law
    out = scenario.run(problem, law, {"duration": 20.0, "seed": 0})
    assert out["steps"] > 700 and out["time"] >= 20.0
    assert math.isfinite(out["rms_psi"]) and math.isfinite(out["rms_psi_dot"])
    assert out["rms_psi"] < 0.1 and out["rms_psi_dot"] < 0.2      # A = 1 rad: tracks within a tenth
    assert out["violation_steps"] == 0 and out["nan_steps"] == 0
    assert out["max_abs_du"] <= 0.005 + 1e-9 and out["max_abs_u"] <= 1
    assert 0 < out["eval_us_min"] <= out["eval_us_median"] <= out["eval_us_max"]
    assert out["limits"] == {"u": [-1.0, 1.0], "du": [-0.005, 0.005], "psi_dot": [-2.0, 2.0]}
    json.dumps(out)                                              # JSON-ready


def test_same_seed_same_run_other_seed_other_run(drone_law):
    problem, law = drone_law
    a = scenario.run(problem, law, {"duration": 5.0, "seed": 7})
    b = scenario.run(problem, law, {"duration": 5.0, "seed": 7})
    c = scenario.run(problem, law, {"duration": 5.0, "seed": 8})
    assert _no_timing(a) == _no_timing(b)
    assert a["rms_psi"] != c["rms_psi"] and a["steps"] > 0


def test_noiseless_fixed_period_run_tracks_closely(drone_law):
    problem, law = drone_law
    out = scenario.run(problem, law, {"duration": 20.0, "jitter": "none", "process_noise": 0,
                                      "noise_psi": 0, "noise_psi_dot": 0})
    assert out["steps"] == 1000 and out["period_ms_min"] == out["period_ms_max"] == pytest.approx(20.0)
    assert out["est_rms_psi"] < 1e-3 and out["rms_psi"] < 0.1 and out["violation_steps"] == 0


# --------------------------------------------------------------------- CLI
@pytest.fixture
def simdir(drone_export, tmp_path, monkeypatch):
    root, _ = drone_export
    shutil.copytree(root / "problems", tmp_path / "problems")
    shutil.copytree(root / "out", tmp_path / "out")
    monkeypatch.chdir(tmp_path)
    return tmp_path


def test_cli_simulate_drone_json_and_table(simdir, cli):
    res = cli("simulate", "problems/drone.yaml", "--duration", "3", "--seed", "1", "--json")
    assert res.exit_code == 0, res.output
    d = json.loads(res.stdout)
    assert d["scenario"] == "drone" and d["seed"] == 1 and d["duration"] == 3.0
    assert 100 <= d["steps"] <= 201 and d["violation_steps"] == 0 and d["nan_steps"] == 0
    assert math.isfinite(d["rms_psi"]) and "RMS error ψ" in d["summary"]
    res = cli("simulate", "problems/drone.yaml", "--duration", "1")
    assert res.exit_code == 0, res.output
    assert "RMS error ψ" in res.stdout and "law evaluation" in res.stdout and "constraint violations" in res.stdout


def test_cli_simulate_drone_errors(simdir, cli):
    res = cli("simulate", "problems/drone.yaml", "--window")
    assert res.exit_code == 2 and "no live window" in res.stderr
    res = cli("simulate", "problems/drone.yaml", "--render", "x.gif")
    assert res.exit_code == 2 and ".png figure" in res.stderr
    prob = simdir / "problems" / "drone.yaml"
    prob.write_text(prob.read_text() + "\n# an edit changes the hash\n")
    res = cli("simulate", "problems/drone.yaml")
    assert res.exit_code == 2 and "stale export" in res.stderr


@pytest.mark.skipif(not HAVE_MPL, reason="matplotlib not installed (pip install 'empc[plot]')")
@pytest.mark.parametrize("flag", ["--render", "--plot"])
def test_cli_simulate_drone_render_png(simdir, cli, flag):
    res = cli("simulate", "problems/drone.yaml", "--duration", "2", flag, "out/drone.png", "--quiet")
    assert res.exit_code == 0, res.output
    data = (simdir / "out" / "drone.png").read_bytes()
    assert data.startswith(b"\x89PNG") and data.endswith(b"IEND\xaeB`\x82") and len(data) > 10_000
    assert not [p for p in (simdir / "out").iterdir() if p.name.startswith(".drone.png")]   # no temp file left
