"""The model from Python: Arm physics identities, Genome views, simulate == the CLI, evaluate_batch."""

from __future__ import annotations

import json
import os
import pickle
import subprocess
import sys

import numpy as np
import pytest

import gfsclik
from gfsclik import Arm, Genome

RNG_SEED = 20240607


def random_states(n: int, seed: int = RNG_SEED):
    rng = np.random.default_rng(seed)
    for _ in range(n):
        yield rng.uniform(-np.pi, np.pi, 3), rng.uniform(-4.0, 4.0, 3)


def near_neutral_genome(seed: int, spread: float = 0.3) -> Genome:
    """A realistic GFS controller: the neutral genome with its normalized genes perturbed."""
    rng = np.random.default_rng(seed)
    x = Genome.neutral().to_normalized() + rng.uniform(-spread, spread, 62)
    return Genome.from_normalized(np.clip(x, -1.0, 1.0))


OTHER_ARM = {"arm": {"link_lengths_m": [0.4, 0.3, 0.2], "masses_kg": [0.6, 0.35, 0.15]}}

# ---------------------------------------------------------------------------------------------
# Arm
# ---------------------------------------------------------------------------------------------


@pytest.mark.parametrize("config", [None, OTHER_ARM], ids=["paper", "other"])
def test_mass_matrix_is_symmetric_positive_definite(config):
    arm = Arm(config)
    for q, _ in random_states(50):
        m = arm.mass_matrix(q)
        assert m.shape == (3, 3) and m.dtype == np.float64
        np.testing.assert_array_equal(m, m.T)
        assert np.linalg.eigvalsh(m).min() > 0


@pytest.mark.parametrize("config", [None, OTHER_ARM], ids=["paper", "other"])
def test_mdot_minus_2c_is_skew_symmetric(config):
    arm = Arm(config)
    h = 1e-6
    for q, dq in random_states(30):
        # dM/dt along the motion, by central differences.
        mdot = (arm.mass_matrix(q + h * dq) - arm.mass_matrix(q - h * dq)) / (2 * h)
        n = mdot - 2 * arm.coriolis_matrix(q, dq)
        scale = np.abs(mdot).max() + 1e-3
        assert np.abs(n + n.T).max() <= 1e-7 * scale


def test_coriolis_matrix_gives_the_dynamics_bias_and_gravity_is_the_potential_gradient():
    arm = Arm()
    h = 1e-6
    for q, dq in random_states(30):
        c_dq = arm.coriolis_matrix(q, dq) @ dq
        bias = arm.inverse_dynamics(q, dq, np.zeros(3))
        np.testing.assert_allclose(bias, c_dq + arm.gravity(q), rtol=0, atol=1e-12)
        # G = dU/dq.
        grad = np.array(
            [
                (arm.energy(q + h * e, dq)[1] - arm.energy(q - h * e, dq)[1]) / (2 * h)
                for e in np.eye(3)
            ]
        )
        np.testing.assert_allclose(arm.gravity(q), grad, rtol=0, atol=1e-7)
        # T = dq'M dq / 2, and forward dynamics inverts inverse dynamics.
        assert arm.energy(q, dq)[0] == pytest.approx(0.5 * dq @ arm.mass_matrix(q) @ dq, rel=1e-12)
        tau = np.array([0.3, -0.2, 0.1])
        ddq = arm.forward_dynamics(q, dq, tau)
        np.testing.assert_allclose(arm.inverse_dynamics(q, dq, ddq), tau, rtol=0, atol=1e-10)


@pytest.mark.parametrize("config", [None, OTHER_ARM], ids=["paper", "other"])
def test_jacobian_matches_finite_differences_of_forward_kinematics(config):
    arm = Arm(config)
    lengths = arm.params["link_lengths_m"]
    h = 1e-6
    for q, _ in random_states(30):
        fk = arm.forward_kinematics(q)
        assert fk.shape == (4, 2)
        np.testing.assert_array_equal(fk[0], [0.0, 0.0])
        np.testing.assert_allclose(np.linalg.norm(np.diff(fk, axis=0), axis=1), lengths, atol=1e-15)
        np.testing.assert_array_equal(arm.end_effector(q), fk[3])
        jac = arm.jacobian(q)
        assert jac.shape == (2, 3)
        fd = np.column_stack(
            [(arm.end_effector(q + h * e) - arm.end_effector(q - h * e)) / (2 * h) for e in np.eye(3)]
        )
        np.testing.assert_allclose(jac, fd, rtol=0, atol=1e-9)


def test_arm_params_pickle_and_inputs():
    arm = Arm()
    p = arm.params
    assert p["link_lengths_m"] == [0.3, 0.3, 0.3]
    assert p["masses_kg"] == [0.25, 0.25, 0.25]
    assert p["gravity_mps2"] == 9.81
    assert p["inertias_kgm2"] == [0.0, 0.0, 0.0]
    assert len(p["joint_limits_rad"]) == 3
    other = pickle.loads(pickle.dumps(Arm(OTHER_ARM)))
    assert other.params == Arm(OTHER_ARM).params
    q = [0.1, 0.2, 0.3]
    # Lists, float32 and integer arrays are accepted; results are float64.
    np.testing.assert_array_equal(arm.mass_matrix(q), arm.mass_matrix(np.array(q)))
    assert arm.mass_matrix(np.array(q, dtype=np.float32)).dtype == np.float64
    np.testing.assert_array_equal(arm.gravity(np.array([0, 1, 0])), arm.gravity([0.0, 1.0, 0.0]))
    assert "Arm(" in repr(arm)


@pytest.mark.parametrize(
    "call, match",
    [
        (lambda a: a.mass_matrix([0.1, 0.2]), r"`q`: has 2 values"),
        (lambda a: a.mass_matrix(np.zeros((3, 1))), r"`q`: has shape \(3, 1\)"),
        (lambda a: a.mass_matrix([0.1, np.nan, 0.2]), r"`q\[1\]`: is NaN"),
        (lambda a: a.gravity([0.1, np.inf, 0.2]), r"`q\[1\]`: is inf"),
        (lambda a: a.coriolis_matrix([0, 0, 0], [0, 0]), r"`dq`: has 2 values"),
        (lambda a: a.jacobian("abc"), r"`q`: is a str"),
        (lambda a: a.forward_kinematics(np.zeros(3, dtype=complex)), r"`q`: has dtype complex128"),
        (lambda a: a.forward_dynamics([0, 0, 0], [0, 0, 0], [1, 2, 3, 4]), r"`tau`: has 4 values"),
    ],
)
def test_arm_bad_inputs_raise_config_error_naming_the_argument(call, match):
    with pytest.raises(gfsclik.ConfigError, match=match):
        call(Arm())


@pytest.mark.parametrize(
    "call, name, value",
    [
        (lambda a: a.forward_dynamics([0, 0, 0], [0, 1e160, 0], [0, 0, 0]), "dq[1]", "1e160"),
        (lambda a: a.energy([0, 0, 0], [1e160, 0, 0]), "dq[0]", "1e160"),
        (lambda a: a.coriolis_matrix([0, 0, 0], [0, 0, -1e13]), "dq[2]", "-1e13"),
        (lambda a: a.inverse_dynamics([0, 0, 0], [0, 0, 0], [0, 1e300, 0]), "ddq[1]", "1e300"),
        (lambda a: a.forward_dynamics([0, 0, 0], [0, 0, 0], [1e200, 0, 0]), "tau[0]", "1e200"),
        (lambda a: a.mass_matrix([1e20, 0, 0]), "q[0]", "1e20"),
    ],
)
def test_arm_refuses_magnitudes_whose_squares_overflow(call, name, value):
    # The core's bound (docs/LIMITS.md): |x| <= 1e12 for every component; never NaN or inf out.
    with pytest.raises(gfsclik.ConfigError) as e:
        call(Arm())
    assert f"`{name}` = {value}: expected a finite number in [-1e12, 1e12]" in str(e.value)


def test_arm_outputs_are_finite_up_to_the_bound():
    arm = Arm({"arm": {"masses_kg": [100, 0.001, 100], "link_lengths_m": [10, 0.001, 10]}})
    big = [1e12, -1e12, 1e12]
    for out in (
        arm.forward_dynamics(big, big, big),
        arm.inverse_dynamics(big, big, big),
        arm.coriolis_matrix(big, big),
        np.array(arm.energy(big, big)),
    ):
        assert np.isfinite(out).all()


def test_arm_bad_config():
    with pytest.raises(gfsclik.ConfigError, match="arm.masses_kg"):
        Arm({"arm": {"masses_kg": [0.25, -1.0, 0.25]}})
    with pytest.raises(gfsclik.ConfigError, match="malformed config"):
        Arm({"arm": {"no_such_key": 1}})


# ---------------------------------------------------------------------------------------------
# Genome
# ---------------------------------------------------------------------------------------------


def test_genome_views_round_trip():
    rng = np.random.default_rng(1)
    for _ in range(20):
        g = Genome.from_normalized(rng.uniform(-1, 1, 62))
        raw = g.to_vector()
        assert raw.shape == (62,) and raw.dtype == np.float64
        assert Genome.from_vector(raw) == g
        assert Genome(raw) == g
        assert Genome.from_json(g.to_json()) == g
        np.testing.assert_array_equal(Genome.from_json(g.to_json()).to_vector(), raw)
        np.testing.assert_allclose(
            Genome.from_normalized(g.to_normalized()).to_vector(), raw, rtol=0, atol=1e-15
        )
        back = pickle.loads(pickle.dumps(g))
        assert back == g and hash(back) == hash(g)
        assert len(g) == 62 == gfsclik.GENOME_LEN
    assert Genome() == Genome.neutral()
    assert Genome.neutral() != Genome.from_normalized(np.full(62, 0.5))
    assert {Genome.neutral(), Genome()} == {Genome.neutral()}
    assert Genome.neutral() != "not a genome"
    assert repr(Genome.neutral()).startswith("Genome(vertices=[0.25, 0.75, -0.5, 0.5")


def test_normalized_decoder_is_the_cores():
    # Rule genes: five equal bins with edges -0.6, -0.2, 0.2, 0.6; reals affine.
    x = np.zeros(62)
    x[12:17] = [-1.0, -0.6, 0.0, 0.6, 1.0]
    x[0] = -1.0
    x[1] = 1.0
    raw = Genome.from_normalized(x).to_vector()
    assert list(raw[12:17]) == [1.0, 2.0, 3.0, 5.0, 5.0]
    assert raw[0] == 0.0 and raw[1] == 1.0


def test_gene_specs():
    specs = Genome.gene_specs()
    assert len(specs) == 62
    assert specs[0] == {
        "sigma": 1,
        "index": 0,
        "name": "FIS1 (Kp) e vertex a",
        "kind": "real",
        "lo": 0.0,
        "hi": 0.5,
    }
    assert sum(s["kind"] == "integer" for s in specs) == 50
    assert specs[12]["lo"] == 1 and specs[12]["hi"] == 5
    neutral = Genome.neutral().to_vector()
    for s, v in zip(specs, neutral):
        assert s["lo"] <= v <= s["hi"]


def test_fis_outputs():
    g = Genome.neutral()
    for e in np.linspace(0, 1, 7):
        for edot in np.linspace(-1, 1, 7):
            assert g.fis_outputs(e, edot) == (0.5, 0.5)
    rng = np.random.default_rng(2)
    g = Genome.from_normalized(rng.uniform(-1, 1, 62))
    outs = np.array([g.fis_outputs(e, d) for e in np.linspace(0, 1, 11) for d in np.linspace(-1, 1, 11)])
    assert outs.min() >= 0.0 and outs.max() <= 1.0 and outs.std() > 0
    with pytest.raises(gfsclik.ConfigError, match=r"`e`: is 1.5; expected a finite number in \[0, 1\]"):
        g.fis_outputs(1.5, 0.0)
    with pytest.raises(gfsclik.ConfigError, match=r"`edot`: is NaN"):
        g.fis_outputs(0.5, float("nan"))


@pytest.mark.parametrize(
    "make, match",
    [
        (lambda: Genome.from_vector(np.zeros(61)), r"genome has 61 genes, expected 62"),
        (lambda: Genome.from_normalized([0.0] * 63), r"genome has 63 genes, expected 62"),
        (lambda: Genome.from_vector(np.zeros((2, 31))), r"has shape \(2, 31\)"),
        (lambda: Genome.from_vector("x" * 62), r"is a str"),
        (lambda: Genome.from_vector(np.full(62, True)), r"has dtype bool"),
    ],
)
def test_genome_shape_errors(make, match):
    with pytest.raises(gfsclik.GenomeError, match=match):
        make()


def test_genome_gene_errors_name_sigma():
    raw = Genome.neutral().to_vector()
    bad = raw.copy()
    bad[4] = 0.7  # σ5, FIS1 output vertex a in [0, 0.5]
    with pytest.raises(gfsclik.GenomeError, match=r"σ5 .*= 0.7 is invalid: expected a finite number in \[0, 0.5\]"):
        Genome.from_vector(bad)
    bad = raw.copy()
    bad[20] = np.nan
    with pytest.raises(gfsclik.GenomeError, match=r"σ21"):
        Genome.from_vector(bad)
    bad = raw.copy()
    bad[30] = 2.5  # a rule gene must be an integer
    with pytest.raises(gfsclik.GenomeError, match=r"σ31 .*integer in 1..=5"):
        Genome.from_vector(bad)
    x = np.zeros(62)
    x[7] = 1.0000001
    with pytest.raises(gfsclik.GenomeError, match=r"σ8 .*\[-1, 1\] \(normalized\)"):
        Genome.from_normalized(x)
    with pytest.raises(gfsclik.GenomeError, match="malformed genome JSON"):
        Genome.from_json("{not json")
    with pytest.raises(gfsclik.GenomeError, match="malformed genome JSON"):
        Genome.from_json(42)  # type: ignore[arg-type]


# ---------------------------------------------------------------------------------------------
# Genome.plot: the Rust renderer's bytes
# ---------------------------------------------------------------------------------------------

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


def test_genome_plot_is_the_cli_sheet(cli, tmp_path):
    genome = near_neutral_genome(7)
    (tmp_path / "g.json").write_text(genome.to_json())
    out = subprocess.run(
        [str(cli), "export", "--genome", "g.json", "--plot", "cli.png"],
        capture_output=True,
        text=True,
        cwd=tmp_path,
    )
    assert out.returncode == 0, out.stderr
    ours = genome.plot(name="genome `g.json`")
    assert ours.startswith(PNG_MAGIC)
    assert ours == (tmp_path / "cli.png").read_bytes()


def test_genome_plot_formats_paths_and_options(tmp_path):
    g = Genome.neutral()
    svg = g.plot(format="svg", scenarios=())
    assert svg.startswith(b"<svg") and b"flat at 1.000" in svg
    path = tmp_path / "sheet.svg"
    assert g.plot(path, scenarios=["mc:3"]) == path.read_bytes()
    assert b"episode on mc:3" in path.read_bytes()
    assert g.plot(str(tmp_path / "s.png"), scenarios=()).startswith(PNG_MAGIC)


@pytest.mark.parametrize(
    "kwargs, error, match",
    [
        ({"format": "jpg"}, gfsclik.ConfigError, "'png' or 'svg'"),
        ({"path": "x.png", "format": "png"}, gfsclik.ConfigError, "either a path"),
        ({"path": "x.txt"}, gfsclik.StudyError, r"expected `\.svg` or `\.png`"),
        ({"path": "nodir/x.png"}, gfsclik.StudyError, "nodir"),
        ({"scenarios": ["nope"]}, gfsclik.ConfigError, "nope"),
        ({"scenarios": ["train"] * 5}, gfsclik.ConfigError, "at most 4"),
        ({"config": {"scheduler": {"gain_scale": -1.0}}}, gfsclik.ConfigError, "gain_scale"),
    ],
)
def test_genome_plot_errors(tmp_path, monkeypatch, kwargs, error, match):
    monkeypatch.chdir(tmp_path)
    with pytest.raises(error, match=match):
        Genome.neutral().plot(**kwargs)
    assert list(tmp_path.iterdir()) == []


# ---------------------------------------------------------------------------------------------
# simulate vs the CLI
# ---------------------------------------------------------------------------------------------

EXACT_FIELDS = (
    "fitness",
    "effort",
    "rmse",
    "max_position_error",
    "max_velocity_error",
    "steps",
    "duration_s",
    "joint_limit_violated",
    "joint_limit",
    "position_violation_time_s",
    "velocity_violation_time_s",
    "divergence",
    "penalties",
    "scenario",
)


def cli_simulate(cli, scenario, controller, genome_path=None, trace_path=None):
    args = [str(cli), "simulate", "--scenario", scenario, "--controller", controller, "--json"]
    if genome_path is not None:
        args += ["--genome", str(genome_path)]
    if trace_path is not None:
        args += ["--trace", str(trace_path)]
    out = subprocess.run(args, capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    return json.loads(out.stdout)


@pytest.mark.parametrize("scenario", ["train", "test", "mc:17"])
@pytest.mark.parametrize("controller", ["clik", "gfs"])
def test_simulate_equals_the_cli(cli, tmp_path, scenario, controller):
    genome = near_neutral_genome(5) if controller == "gfs" else None
    genome_path = None
    if genome is not None:
        genome_path = tmp_path / "genome.json"
        genome_path.write_text(genome.to_json())
    trace_path = tmp_path / "trace.csv"
    theirs = cli_simulate(cli, scenario, controller, genome_path, trace_path)
    ours = gfsclik.simulate(scenario, controller, genome=genome)
    assert ours.scenario == scenario and ours.controller == controller
    # Bit-identical, not approximately equal.
    assert ours.fitness == theirs["fitness"]
    assert ours.effort == theirs["effort"]
    assert ours.rmse == theirs["rmse"]
    mine = ours.to_dict()
    for key in EXACT_FIELDS:
        assert mine[key] == theirs[key], key
    for key in ("controller", "dt_s", "env_version", "fitness_version"):
        assert mine[key] == theirs[key], key
    csv = np.loadtxt(trace_path, delimiter=",", skiprows=1, ndmin=2)
    with open(trace_path) as f:
        assert tuple(f.readline().strip().split(",")) == ours.trace_columns == gfsclik.TRACE_COLUMNS
    assert ours.trace.shape == csv.shape == (ours.steps, 16)
    np.testing.assert_array_equal(ours.trace, csv)


def test_simulation_result_api():
    r = gfsclik.simulate("train", trace=False)
    assert r.trace is None
    assert isinstance(r, gfsclik.SimulationResult)
    assert r.violations == {"joint_limit": False, "position": False, "velocity": False, "divergence": False}
    assert r.joint_limit is None and r.divergence is None
    assert r.position_violation_time_s is None and r.velocity_violation_time_s is None
    assert set(r.penalties) == {"joint_limit", "position", "velocity", "divergence"}
    assert r.fitness == r.effort > 0 and r.steps == 6000 and r.duration_s == 6.0
    assert "SimulationResult(scenario='train', controller='clik'" in repr(r)
    t = gfsclik.simulate("train").trace
    assert t is not None and not t.flags.writeable
    cols = list(gfsclik.TRACE_COLUMNS)
    np.testing.assert_array_equal(t[:, cols.index("kp")], 1.0)
    # The arm's forward kinematics of the traced joints are the traced end-effector positions.
    arm = Arm()
    for row in t[::997]:
        q = row[[cols.index("q1"), cols.index("q2"), cols.index("q3")]]
        np.testing.assert_allclose(arm.end_effector(q), row[[cols.index("x"), cols.index("y")]], atol=1e-15)


def test_neutral_equals_plain_clik_up_to_rounding():
    clik = gfsclik.simulate("test", "clik", trace=False)
    neutral = gfsclik.simulate("test", "neutral", trace=False)
    assert neutral.controller == "neutral"
    assert neutral.fitness == pytest.approx(clik.fitness, rel=1e-9)
    # One rule with `gfsclik simulate`: gfs without a genome is the neutral genome.
    gfs = gfsclik.simulate("test", "gfs", trace=False)
    assert gfs.fitness == neutral.fitness and gfs.effort == neutral.effort


def test_violations_and_penalties_are_reported(cli, tmp_path):
    # A position limit tighter than the start error: violated at t = 0.
    config = {"fitness": {"position_error_limit_m": 0.01}}
    r = gfsclik.simulate("train", config=config, trace=False)
    assert r.violations == {"joint_limit": False, "position": True, "velocity": False, "divergence": False}
    assert r.position_violation_time_s == 0.0
    assert r.penalties["position"] == 1e15
    assert r.fitness == r.effort + 1e15
    path = tmp_path / "cfg.json"
    path.write_text(json.dumps(config))
    out = subprocess.run(
        [str(cli), "simulate", "--scenario", "train", "--controller", "clik", "--json", "--config", str(path)],
        capture_output=True,
        text=True,
    )
    assert out.returncode == 0, out.stderr
    theirs = json.loads(out.stdout)
    for key in EXACT_FIELDS:
        assert r.to_dict()[key] == theirs[key], key


@pytest.mark.parametrize(
    "kwargs, exc, match",
    [
        ({"scenario": "nope"}, gfsclik.ConfigError, "unknown scenario `nope`"),
        ({"scenario": "mc:100000"}, gfsclik.ConfigError, "mc"),
        ({"scenario": 3}, gfsclik.ConfigError, "`scenario`: is a int"),
        ({"scenario": "train", "controller": "pid"}, gfsclik.ConfigError, "`controller`: is \"pid\""),
        ({"scenario": "train", "controller": None}, gfsclik.ConfigError, "`controller`: is a NoneType"),
        (
            {"scenario": "train", "controller": "clik", "genome": Genome.neutral()},
            gfsclik.ConfigError,
            "was given with controller `clik`: a genome only applies to `gfs`",
        ),
        (
            {"scenario": "train", "controller": "neutral", "genome": Genome.neutral()},
            gfsclik.ConfigError,
            "was given with controller `neutral`",
        ),
        ({"scenario": "train", "controller": "gfs", "genome": [3.0] * 62}, gfsclik.GenomeError, "is a list"),
        ({"scenario": "train", "config": {"simulation": {"dt_s": -1}}}, gfsclik.ConfigError, "simulation.dt_s"),
    ],
)
def test_simulate_bad_inputs(kwargs, exc, match):
    with pytest.raises(exc, match=match):
        gfsclik.simulate(**kwargs)


def test_simulate_with_a_config_file(tmp_path):
    path = tmp_path / "cfg.toml"
    path.write_text("[plant]\npayload_kg = 0.1\n")
    heavy = gfsclik.simulate("train", config=path, trace=False)
    nominal = gfsclik.simulate("train", trace=False)
    assert heavy.effort > nominal.effort
    assert gfsclik.simulate("train", config={"plant": {"payload_kg": 0.1}}, trace=False).fitness == heavy.fitness


# ---------------------------------------------------------------------------------------------
# evaluate_batch
# ---------------------------------------------------------------------------------------------


@pytest.mark.parametrize("scenario", ["train", "mc:3"])
def test_evaluate_batch_equals_serial_simulate(scenario):
    genomes = [near_neutral_genome(s, spread=0.6) for s in range(6)] + [Genome.neutral()]
    j = gfsclik.evaluate_batch(genomes, scenario)
    assert j.shape == (7,) and j.dtype == np.float64
    serial = [gfsclik.simulate(scenario, "gfs", genome=g, trace=False).fitness for g in genomes]
    np.testing.assert_array_equal(j, serial)
    raw = np.stack([g.to_vector() for g in genomes])
    np.testing.assert_array_equal(gfsclik.evaluate_batch(raw, scenario), j)
    np.testing.assert_array_equal(gfsclik.evaluate_batch(list(raw), scenario), j)


def test_evaluate_batch_normalized_uses_the_shared_decoder():
    x = np.random.default_rng(9).uniform(-1, 1, (5, 62))
    j = gfsclik.evaluate_batch(x, normalized=True)
    np.testing.assert_array_equal(j, gfsclik.evaluate_batch([Genome.from_normalized(r) for r in x]))
    x32 = x.astype(np.float32)
    np.testing.assert_array_equal(
        gfsclik.evaluate_batch(x32, normalized=True),
        gfsclik.evaluate_batch(x32.astype(np.float64), normalized=True),
    )
    assert np.isfinite(j).all()
    assert gfsclik.evaluate_batch(np.zeros((0, 62))).shape == (0,)
    assert gfsclik.evaluate_batch([]).shape == (0,)


def test_evaluate_batch_is_deterministic_across_thread_counts():
    code = (
        "import numpy as np, gfsclik\n"
        "x = np.random.default_rng(4).uniform(-1, 1, (8, 62))\n"
        "print(gfsclik.evaluate_batch(x, 'train', normalized=True).tobytes().hex())\n"
    )
    outs = []
    for threads in ("1", "2"):
        env = dict(os.environ, RAYON_NUM_THREADS=threads)
        out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env)
        assert out.returncode == 0, out.stderr
        outs.append(out.stdout.strip())
    assert outs[0] == outs[1] and len(outs[0]) == 8 * 16


NAN_LAST_GENE = np.vstack([Genome.neutral().to_vector()] * 2)
NAN_LAST_GENE[1, 61] = np.nan


@pytest.mark.parametrize(
    "genomes, kwargs, match",
    [
        (np.zeros((3, 61)), {}, r"`genomes`: has shape \(3, 61\); expected \(n, 62\)"),
        (np.zeros(62), {}, r"`genomes`: has shape \(62,\)"),
        (np.zeros((2, 62), dtype=complex), {}, r"has dtype complex128"),
        ("train", {}, r"`genomes`: is a str"),
        (42, {}, r"`genomes`: is a int"),
        ([Genome.neutral(), [0.0] * 61], {}, r"genome 1: genome has 61 genes, expected 62"),
        ([Genome.neutral(), "x"], {}, r"genome 1: is a str"),
        (np.full((2, 62), 2.0), {"normalized": True}, r"genome 0: gene σ1 .*normalized"),
        (NAN_LAST_GENE, {}, r"genome 1: gene σ62 .* = NaN"),
    ],
)
def test_evaluate_batch_bad_genomes(genomes, kwargs, match):
    with pytest.raises(gfsclik.GenomeError, match=match):
        gfsclik.evaluate_batch(genomes, **kwargs)


def test_evaluate_batch_bad_scenario_and_config():
    with pytest.raises(gfsclik.ConfigError, match="unknown scenario"):
        gfsclik.evaluate_batch([Genome.neutral()], "mc:")
    with pytest.raises(gfsclik.ConfigError, match="malformed config"):
        gfsclik.evaluate_batch([Genome.neutral()], config={"bogus": {}})


def test_simulation_result_summary_is_the_cores_metrics_record():
    for scenario, controller in [("train", "clik"), ("test", "clik"), ("test", "neutral")]:
        r = gfsclik.simulate(scenario, controller=controller)
        s = r.summary()
        assert set(s) == {"fitness", "effort", "rmse", "max_position_error",
                          "max_velocity_error", "joint_limit_violated",
                          "tracking_limit_exceeded"}
        assert (s["fitness"], s["effort"], s["rmse"]) == (r.fitness, r.effort, r.rmse)
        assert s["max_position_error"] == r.max_position_error
        v = r.violations
        assert s["joint_limit_violated"] == v["joint_limit"]
        assert s["tracking_limit_exceeded"] == (v["position"] or v["velocity"] or v["divergence"])


def test_config_files_are_read_by_the_clis_reader(tmp_path):
    good = tmp_path / "c.toml"
    good.write_text("[simulation]\ndt_s = 0.002\n")
    assert gfsclik.simulate("train", config=good).fitness == gfsclik.simulate(
        "train", config={"simulation": {"dt_s": 0.002}}).fitness
    bad = tmp_path / "bad.json"
    bad.write_text('{"simulation": {"dt_z": 1}}')
    with pytest.raises(gfsclik.ConfigError, match=r"invalid config file .*bad.json.*dt_z"):
        gfsclik.simulate("train", config=str(bad))


BAD_CONFIGS = {
    "bad.toml": "[controller]\nkp0 = = 3\n",
    "unknown.toml": "[controller]\nkpp = 3.0\n",
    "negative.toml": "[controller]\nkp0 = -1.0\n",
    "badtype.json": '{\n  "controller": {\n    "kd0": "ten"\n  }\n}\n',
    "cfg.yaml": "controller: {}\n",
    "latin1.json": b'{"controller": {"kp0": "\xe9"}}',
}


@pytest.mark.parametrize("name", [*BAD_CONFIGS, "absent.toml", "z.toml"])
def test_a_bad_config_file_fails_with_the_clis_message(cli, tmp_path, name):
    import gfsclik.vector
    from gfsclik._config import config_json

    path = tmp_path / name
    if name == "z.toml":
        # A file with no end (a device): refused by its type, before anything is read.
        os.symlink("/dev/zero", path)
    elif name in BAD_CONFIGS:
        body = BAD_CONFIGS[name]
        path.write_bytes(body if isinstance(body, bytes) else body.encode())
    out = subprocess.run(
        [str(cli), "simulate", "--scenario", "train", "--controller", "clik", "--config", name],
        cwd=tmp_path, capture_output=True, text=True,
    )
    assert out.returncode != 0
    messages = []
    for call in (
        lambda: gfsclik.simulate("train", config=path),
        lambda: gfsclik.simulate("train", config=str(path)),
        lambda: gfsclik.GfsClikEnv(config=path),
        lambda: gfsclik.GfsClikScheduleEnv(config=path),
        lambda: gfsclik.vector.GfsClikVectorEnv(2, config=path),
        lambda: config_json(path),
    ):
        with pytest.raises(gfsclik.ConfigError) as e:
            call()
        messages.append(str(e.value))
    # The CLI is given the bare name (it runs in tmp_path), Python the full path.
    expected = out.stderr.replace(f"`{name}`", f"`{path}`")
    for msg in messages:
        assert expected == f"error: {msg}\n"
    assert name in messages[0]
    if name == "z.toml":
        assert gfsclik._core.MAX_DOCUMENT_BYTES == 4 << 20
        assert "is a character device: expected a regular file" in messages[0]
