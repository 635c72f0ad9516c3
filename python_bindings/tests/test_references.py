"""The core against independent implementations: the arm's dynamics against MuJoCo, the fuzzy
systems against pyfuzzylite and scikit-fuzzy, and the FLL export against pyfuzzylite.

Each reference is built from the model's documented parameters (the arm's ``params``, the
genome's JSON document), never from our own evaluation code, so a mistake in the core shows up
as a mismatch.
"""

from __future__ import annotations

import importlib.util
import json
import pathlib
import subprocess

import numpy as np
import pytest

from gfsclik import Arm, Genome

LABELS = ("VS", "S", "M", "L", "VL")
HERE = pathlib.Path(__file__).resolve().parent


def random_genome(seed: int) -> Genome:
    return Genome.from_normalized(np.random.default_rng(seed).uniform(-1, 1, 62))


# ---------------------------------------------------------------------------------------------
# Dynamics against MuJoCo
# ---------------------------------------------------------------------------------------------

# MuJoCo refuses bodies with joints whose inertia is below mjMINVAL (1e-15); our links are point
# masses (zero inertia about the centre of mass). Each link gets this rotational inertia about
# every axis, and its (exactly known) contribution is added to our M before comparing: link k
# adds EPS to M[i, j] for all i, j <= k. It does not enter the bias forces (planar rotation
# about a principal axis has no gyroscopic term).
EPS_INERTIA = 1e-12


def arm_mjcf(params: dict) -> str:
    """The MJCF of the arm: three hinges about z in the x-y plane, gravity along -y, a point
    mass at each link's far end, and a site at the end effector."""
    lengths, m, g = params["link_lengths_m"], params["masses_kg"], params["gravity_mps2"]
    eps = f"{EPS_INERTIA!r} {EPS_INERTIA!r} {EPS_INERTIA!r}"

    def link(i: int, inner: str) -> str:
        pos = "0 0 0" if i == 0 else f"{lengths[i - 1]!r} 0 0"
        return (
            f'<body name="link{i + 1}" pos="{pos}">'
            f'<joint name="q{i + 1}" type="hinge" axis="0 0 1" damping="0" armature="0"/>'
            f'<inertial pos="{lengths[i]!r} 0 0" mass="{m[i]!r}" diaginertia="{eps}"/>'
            f"{inner}</body>"
        )

    site = f'<site name="ee" pos="{lengths[2]!r} 0 0"/>'
    body = link(0, link(1, link(2, site)))
    return (
        '<mujoco model="gfsclik_arm"><compiler angle="radian"/>'
        f'<option gravity="0 {-g!r} 0" timestep="0.001"/>'
        f"<worldbody>{body}</worldbody></mujoco>"
    )


EPS_M = EPS_INERTIA * np.array([[3.0, 2.0, 1.0], [2.0, 2.0, 1.0], [1.0, 1.0, 1.0]])


@pytest.mark.parametrize(
    "config",
    [None, {"arm": {"link_lengths_m": [0.45, 0.3, 0.15], "masses_kg": [1.2, 0.5, 0.35], "gravity_mps2": 9.80665}}],
    ids=["paper", "other"],
)
def test_dynamics_match_mujoco(config):
    mujoco = pytest.importorskip("mujoco")
    arm = Arm(config)
    model = mujoco.MjModel.from_xml_string(arm_mjcf(arm.params))
    data = mujoco.MjData(model)
    assert model.nv == 3
    rng = np.random.default_rng(11)
    m_full = np.zeros((3, 3))
    jacp = np.zeros((3, 3))
    for _ in range(200):
        q = rng.uniform(-np.pi, np.pi, 3)
        dq = rng.uniform(-6.0, 6.0, 3)
        data.qpos[:] = q
        data.qvel[:] = dq
        mujoco.mj_forward(model, data)
        mujoco.mj_fullM(model, data, m_full)
        m_ours = arm.mass_matrix(q)
        scale = np.abs(m_ours).max()
        np.testing.assert_allclose(m_ours + EPS_M, m_full, rtol=0, atol=1e-9 * scale)
        # qfrc_bias = C(q, dq) dq + G(q).
        bias_ours = arm.coriolis_matrix(q, dq) @ dq + arm.gravity(q)
        bias_scale = np.abs(data.qfrc_bias).max() + 1.0
        np.testing.assert_allclose(bias_ours, data.qfrc_bias, rtol=0, atol=1e-9 * bias_scale)
        np.testing.assert_allclose(
            arm.inverse_dynamics(q, dq, np.zeros(3)), data.qfrc_bias, rtol=0, atol=1e-9 * bias_scale
        )
        # Kinematics too: link ends (the masses' positions) and the end-effector Jacobian.
        np.testing.assert_allclose(arm.forward_kinematics(q)[1:], data.xipos[1:, :2], rtol=0, atol=1e-14)
        mujoco.mj_jacSite(model, data, jacp, None, 0)
        np.testing.assert_allclose(arm.jacobian(q), jacp[:2], rtol=0, atol=1e-14)


def test_unforced_motion_matches_mujoco():
    """Forward dynamics: with zero torque, q̈ from the core equals MuJoCo's qacc (both inverse the
    same M up to the EPS inertia, whose effect is bounded here)."""
    mujoco = pytest.importorskip("mujoco")
    arm = Arm()
    model = mujoco.MjModel.from_xml_string(arm_mjcf(arm.params))
    data = mujoco.MjData(model)
    rng = np.random.default_rng(12)
    for _ in range(50):
        q = rng.uniform(-np.pi, np.pi, 3)
        dq = rng.uniform(-3.0, 3.0, 3)
        data.qpos[:] = q
        data.qvel[:] = dq
        mujoco.mj_forward(model, data)
        ours = np.linalg.solve(arm.mass_matrix(q) + EPS_M, -(arm.coriolis_matrix(q, dq) @ dq + arm.gravity(q)))
        np.testing.assert_allclose(ours, data.qacc, rtol=1e-9, atol=1e-9)
        # Without the EPS correction the core's own forward dynamics differ only by it.
        np.testing.assert_allclose(arm.forward_dynamics(q, dq, np.zeros(3)), data.qacc, rtol=1e-6, atol=1e-6)


# ---------------------------------------------------------------------------------------------
# Fuzzy systems against pyfuzzylite (built from the genome document, not from our FLL export)
# ---------------------------------------------------------------------------------------------


def fis_documents(genome: Genome) -> tuple[dict, dict]:
    doc = json.loads(genome.to_json())
    return doc["fis_kp"], doc["fis_kd"]


def pyfuzzylite_engine(fis: dict, resolution: int):
    fl = pytest.importorskip("fuzzylite")

    def terms(var: dict):
        return [fl.Triangle(label, *var["mf"][label]) for label in LABELS]

    e = fl.InputVariable("e", minimum=0.0, maximum=1.0, lock_range=True, terms=terms(fis["e"]))
    edot = fl.InputVariable("edot", minimum=-1.0, maximum=1.0, lock_range=True, terms=terms(fis["edot"]))
    u = fl.OutputVariable(
        "u",
        minimum=0.0,
        maximum=1.0,
        aggregation=fl.Maximum(),
        defuzzifier=fl.Centroid(resolution),
        default_value=0.5,
        terms=terms(fis["output"]),
    )
    engine = fl.Engine("reference", input_variables=[e, edot], output_variables=[u])
    block = fl.RuleBlock(
        "rules",
        conjunction=fl.Minimum(),
        disjunction=fl.Maximum(),
        implication=fl.Minimum(),
        activation=fl.General(),
    )
    block.rules = [
        fl.Rule.create(f"if e is {le} and edot is {ld} then u is {fis['rules'][le][j]}", engine)
        for le in LABELS
        for j, ld in enumerate(LABELS)
    ]
    engine.rule_blocks = [block]
    assert engine.is_ready()
    return engine


def grid(n: int) -> tuple[np.ndarray, np.ndarray]:
    e, edot = np.meshgrid(np.linspace(0, 1, n), np.linspace(-1, 1, n), indexing="ij")
    return e.ravel(), edot.ravel()


def ours_on(genome: Genome, e: np.ndarray, edot: np.ndarray) -> np.ndarray:
    return np.array([genome.fis_outputs(a, b) for a, b in zip(e, edot)])


@pytest.mark.parametrize("seed", [1, 2])
def test_fis_outputs_match_pyfuzzylite(seed):
    genome = random_genome(seed)
    e, edot = grid(31)
    ours = ours_on(genome, e, edot)
    resolution = 10_000
    # fuzzylite integrates the centroid with the midpoint rule over `resolution` samples of
    # width h; on a piecewise-linear aggregate the error is O(h^2) (observed ~2e-7 at h = 1e-4).
    tol = 100.0 / resolution**2
    for k, fis in enumerate(fis_documents(genome)):
        engine = pyfuzzylite_engine(fis, resolution)
        theirs = []
        for start in range(0, len(e), 64):  # fuzzylite vectorises over the inputs
            engine.input_variable("e").value = e[start : start + 64]
            engine.input_variable("edot").value = edot[start : start + 64]
            engine.process()
            theirs.append(np.atleast_1d(engine.output_variable("u").value).copy())
        theirs = np.concatenate(theirs)
        assert np.abs(theirs - ours[:, k]).max() <= tol, k


# ---------------------------------------------------------------------------------------------
# Fuzzy systems against scikit-fuzzy
# ---------------------------------------------------------------------------------------------


def skfuzzy():
    # scikit-fuzzy 0.5 imports scipy without declaring it: skip with the reason when absent.
    return pytest.importorskip("skfuzzy", reason="scikit-fuzzy (and scipy, which it imports) not installed")


def test_fis_outputs_match_skfuzzy_mamdani():
    """Memberships by skfuzzy's trimf at the crisp inputs, AND = min, implication = min,
    aggregation = max on a fine output universe, skfuzzy's centroid."""
    fuzz = skfuzzy()
    genome = random_genome(3)
    e, edot = grid(15)
    ours = ours_on(genome, e, edot)
    n = 4001
    universe = np.linspace(0.0, 1.0, n)
    # skfuzzy's centroid integrates the sampled aggregate piecewise-linearly: O(h^2) error near
    # the kinks that fall between samples (observed ~1e-6 at h = 2.5e-4).
    tol = 100.0 / (n - 1) ** 2
    for k, fis in enumerate(fis_documents(genome)):
        out_mf = {label: fuzz.trimf(universe, fis["output"]["mf"][label]) for label in LABELS}
        for i, (xe, xd) in enumerate(zip(e, edot)):
            mu_e = {lab: float(fuzz.trimf(np.array([xe]), fis["e"]["mf"][lab])[0]) for lab in LABELS}
            mu_d = {lab: float(fuzz.trimf(np.array([xd]), fis["edot"]["mf"][lab])[0]) for lab in LABELS}
            aggregate = np.zeros(n)
            for le in LABELS:
                for j, ld in enumerate(LABELS):
                    strength = min(mu_e[le], mu_d[ld])
                    aggregate = np.fmax(aggregate, np.fmin(strength, out_mf[fis["rules"][le][j]]))
            theirs = fuzz.defuzz(universe, aggregate, "centroid")
            assert abs(theirs - ours[i, k]) <= tol, (k, xe, xd, theirs, ours[i, k])


def test_fis_outputs_match_skfuzzy_control_system():
    """The same FIS through skfuzzy's own rule engine (skfuzzy.control)."""
    fuzz = skfuzzy()
    from skfuzzy import control as ctrl

    genome = random_genome(4)
    e, edot = grid(7)
    ours = ours_on(genome, e, edot)
    n = 2001
    # skfuzzy.control also interpolates the input memberships on the sampled universes.
    tol = 100.0 / (n - 1) ** 2
    for k, fis in enumerate(fis_documents(genome)):
        ant_e = ctrl.Antecedent(np.linspace(0.0, 1.0, n), "e")
        ant_d = ctrl.Antecedent(np.linspace(-1.0, 1.0, n), "edot")
        out = ctrl.Consequent(np.linspace(0.0, 1.0, n), "u", defuzzify_method="centroid")
        for var, key in ((ant_e, "e"), (ant_d, "edot"), (out, "output")):
            for label in LABELS:
                var[label] = fuzz.trimf(var.universe, fis[key]["mf"][label])
        rules = [
            ctrl.Rule(ant_e[le] & ant_d[ld], out[fis["rules"][le][j]])
            for le in LABELS
            for j, ld in enumerate(LABELS)
        ]
        sim = ctrl.ControlSystemSimulation(ctrl.ControlSystem(rules))
        for i, (xe, xd) in enumerate(zip(e, edot)):
            sim.input["e"] = xe
            sim.input["edot"] = xd
            sim.compute()
            assert abs(sim.output["u"] - ours[i, k]) <= tol, (k, xe, xd)


# ---------------------------------------------------------------------------------------------
# The FLL export against pyfuzzylite (tests/fll_check.py, also usable as a standalone script)
# ---------------------------------------------------------------------------------------------


def load_fll_check():
    pytest.importorskip("fuzzylite")
    spec = importlib.util.spec_from_file_location("fll_check", HERE / "fll_check.py")
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def edge_genome() -> Genome:
    """A genome with coincident vertices and zero-width output triangles (a = lo, b = hi), the
    conventions fll_check.py documents and handles."""
    raw = random_genome(7).to_vector()
    specs = Genome.gene_specs()
    for i in (0, 5, 8, 10, 11):
        raw[i] = specs[i]["lo"] if i % 2 == 0 else specs[i]["hi"]
    return Genome.from_vector(raw)


@pytest.mark.parametrize("which", ["random", "neutral", "edges"])
def test_fll_export_matches_pyfuzzylite(cli, tmp_path, capsys, which):
    fll_check = load_fll_check()
    genome = {"random": random_genome(6), "neutral": Genome.neutral(), "edges": edge_genome()}[which]
    genome_path = tmp_path / "g.json"
    genome_path.write_text(genome.to_json())
    fll_path = tmp_path / "g.fll"
    out = subprocess.run(
        [str(cli), "export", "--genome", str(genome_path), "--fll", str(fll_path), "--samples", "41", "--name", "g"],
        capture_output=True,
        text=True,
    )
    assert out.returncode == 0, out.stderr
    samples = tmp_path / "g.samples.json"
    # The Python export is the CLI's, and the CLI's samples are Genome.fis_outputs.
    assert genome.to_fll(name="g") == fll_path.read_text()
    rows = np.asarray(json.loads(samples.read_text())["rows"])
    np.testing.assert_array_equal(rows[:, 2:], ours_on(genome, rows[:, 0], rows[:, 1]))
    status = fll_check.main([str(fll_path), str(samples)])
    report = capsys.readouterr().out
    assert status == 0, report
    assert "pyfuzzylite: max |fuzzylite - gfsclik|" in report and "OK" in report


def test_fll_check_detects_a_wrong_controller(cli, tmp_path, capsys):
    """The checker is not vacuous: samples of another genome fail."""
    fll_check = load_fll_check()
    paths = {}
    for name, genome in (("a", random_genome(8)), ("b", random_genome(9))):
        path = tmp_path / f"{name}.json"
        path.write_text(genome.to_json())
        out = subprocess.run(
            [str(cli), "export", "--genome", str(path), "--fll", str(tmp_path / f"{name}.fll"), "--samples", "11"],
            capture_output=True,
            text=True,
        )
        assert out.returncode == 0, out.stderr
        paths[name] = tmp_path / f"{name}.fll", tmp_path / f"{name}.samples.json"
    assert fll_check.main([str(paths["a"][0]), str(paths["b"][1])]) == 1
    assert "FAIL" in capsys.readouterr().out
