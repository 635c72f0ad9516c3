//! Physics identities of the arm model and the RK4 plant.
#![allow(clippy::unwrap_used)]

use gfsclik_env::arm::{dynamics_partials, ArmParams, Dynamics, Kinematics, Pose};
use gfsclik_env::plant::{rk4_step, PlantState};
use nalgebra::{Matrix3, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn random_states(n: usize, seed: u64) -> Vec<(Vector3<f64>, Vector3<f64>)> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    (0..n)
        .map(|_| {
            let q = Vector3::from_fn(|_, _| rng.gen_range(-3.1..3.1));
            let dq = Vector3::from_fn(|_, _| rng.gen_range(-3.0..3.0));
            (q, dq)
        })
        .collect()
}

fn arm() -> ArmParams {
    // Unequal links and masses so that no symmetry hides an indexing error.
    ArmParams {
        link_lengths_m: [0.3, 0.25, 0.2],
        masses_kg: [0.3, 0.25, 0.4],
        ..ArmParams::default()
    }
}

#[test]
fn mass_matrix_is_symmetric_positive_definite() {
    for params in [ArmParams::default(), arm()] {
        for (q, _) in random_states(500, 1) {
            let m = params.mass_matrix(&q);
            assert!((m - m.transpose()).amax() < 1e-15);
            let eig = m.symmetric_eigenvalues();
            assert!(eig.min() > 1e-6, "eigenvalues {eig:?} at {q:?}");
        }
    }
}

#[test]
fn mass_matrix_partials_match_finite_differences() {
    let params = arm();
    let h = 1e-6;
    for (q, _) in random_states(100, 2) {
        let partials = dynamics_partials(&params, &Pose::new(&params, &q));
        for (g, partial) in partials.iter().enumerate() {
            let mut e = Vector3::zeros();
            e[g] = h;
            let fd = (params.mass_matrix(&(q + e)) - params.mass_matrix(&(q - e))) / (2.0 * h);
            assert!((fd - partial).amax() < 1e-8, "∂M/∂q{g}");
        }
    }
}

#[test]
fn mdot_minus_two_c_is_skew_symmetric() {
    let params = arm();
    let h = 1e-6;
    for (q, dq) in random_states(200, 3) {
        // Ṁ by finite differences along q̇, independent of the closed-form partials.
        let mdot =
            (params.mass_matrix(&(q + dq * h)) - params.mass_matrix(&(q - dq * h))) / (2.0 * h);
        let c = params.coriolis_matrix(&q, &dq);
        let n: Matrix3<f64> = mdot - c * 2.0;
        assert!(
            (n + n.transpose()).amax() < 1e-8,
            "Ṁ − 2C not skew at {q:?}"
        );
    }
}

#[test]
fn christoffel_coriolis_matrix_gives_the_closed_form_coriolis_vector() {
    let params = arm();
    for (q, dq) in random_states(200, 4) {
        let c = params.coriolis_matrix(&q, &dq);
        let d = Dynamics::new(&params, &Pose::new(&params, &q), &dq);
        assert!((c * dq - d.coriolis).amax() < 1e-12);
    }
}

#[test]
fn gravity_is_the_gradient_of_potential_energy() {
    let params = arm();
    let h = 1e-6;
    let rest = Vector3::zeros();
    for (q, _) in random_states(100, 5) {
        let g = params.gravity(&q);
        for j in 0..3 {
            let mut e = Vector3::zeros();
            e[j] = h;
            let fd =
                (params.energy(&(q + e), &rest).1 - params.energy(&(q - e), &rest).1) / (2.0 * h);
            assert!((fd - g[j]).abs() < 1e-8);
        }
    }
}

#[test]
fn forward_dynamics_inverts_computed_torque() {
    let params = arm();
    let mut rng = ChaCha8Rng::seed_from_u64(6);
    for (q, dq) in random_states(200, 6) {
        let ddq = Vector3::from_fn(|_, _| rng.gen_range(-10.0..10.0));
        let d = Dynamics::new(&params, &Pose::new(&params, &q), &dq);
        let tau = d.inverse(&ddq);
        assert!((params.forward_dynamics(&q, &dq, &tau) - ddq).amax() < 1e-9);
    }
}

#[test]
fn jacobian_and_its_derivative_match_finite_differences() {
    let params = arm();
    let h = 1e-6;
    for (q, dq) in random_states(200, 7) {
        let kin = Kinematics::new(&Pose::new(&params, &q), &dq);
        for j in 0..3 {
            let mut e = Vector3::zeros();
            e[j] = h;
            let fd = (params.forward_kinematics(&(q + e))[2]
                - params.forward_kinematics(&(q - e))[2])
                / (2.0 * h);
            assert!((fd - kin.jac.column(j)).amax() < 1e-9);
        }
        let jdot_fd = (params.jacobian(&(q + dq * h)) - params.jacobian(&(q - dq * h))) / (2.0 * h);
        assert!((jdot_fd - kin.jac_dot).amax() < 1e-8);
        assert!((kin.v - params.jacobian(&q) * dq).amax() < 1e-15);
        assert!((kin.jac_dot_qdot - kin.jac_dot * dq).amax() < 1e-14);
    }
}

/// Largest relative drift of T + U over 2 s of RK4 at 1 ms with τ = 0.
fn energy_drift(params: &ArmParams, q0: [f64; 3], dq0: [f64; 3]) -> f64 {
    energy_drift_dt(params, q0, dq0, 1e-3)
}

fn energy_drift_dt(params: &ArmParams, q0: [f64; 3], dq0: [f64; 3], dt: f64) -> f64 {
    let mut s = PlantState {
        q: Vector3::from(q0),
        dq: Vector3::from(dq0),
    };
    let (t0, u0) = params.energy(&s.q, &s.dq);
    let e0 = t0 + u0;
    // Energy measured from the lowest configuration (every link hanging down), so that the
    // scale does not depend on where U = 0 happens to be.
    let mut u_min = 0.0;
    let mut depth = 0.0;
    for i in 0..3 {
        depth += params.link_lengths_m[i];
        u_min -= params.masses_kg[i] * params.gravity_mps2 * depth;
    }
    let scale = t0 + u0 - u_min;
    let mut worst: f64 = 0.0;
    for _ in 0..(2.0 / dt).round() as usize {
        s = rk4_step(params, &s, &Vector3::zeros(), dt);
        let (t, u) = params.energy(&s.q, &s.dq);
        worst = worst.max((t + u - e0).abs() / scale);
    }
    worst
}

#[test]
fn rk4_conserves_energy_without_gravity() {
    let params = ArmParams {
        gravity_mps2: 0.0,
        ..arm()
    };
    let drift = energy_drift(&params, [0.3, -0.8, 1.2], [1.0, -2.0, 1.5]);
    assert!(drift < 1e-8, "relative energy drift {drift:e}");
}

#[test]
fn rk4_conserves_total_energy_with_gravity() {
    // Swings about the hanging pose reach joint speeds of about 8 rad/s, beyond what CLIK
    // commands on the paper's trajectories.
    for params in [ArmParams::default(), arm()] {
        for (q0, dq0) in [
            ([-1.17, 0.3, -0.2], [0.0; 3]),
            ([-1.57, 0.6, -0.5], [0.5, -0.5, 0.5]),
        ] {
            let drift = energy_drift(&params, q0, dq0);
            assert!(drift < 1e-8, "relative energy drift {drift:e} from {q0:?}");
        }
    }
}

#[test]
fn rk4_energy_error_is_fourth_order_in_a_violent_free_fall() {
    // Falling from the training start pose, the light distal link whips to about 35 rad/s and the
    // drift at 1 ms is about 3e-8; halving the step must divide it by about 2⁴ = 16.
    let params = ArmParams::default();
    let q0 = [0.1311, -0.5174, 1.5273];
    let coarse = energy_drift_dt(&params, q0, [0.0; 3], 1e-3);
    let fine = energy_drift_dt(&params, q0, [0.0; 3], 5e-4);
    let ratio = coarse / fine;
    assert!(
        coarse < 1e-7 && (12.0..20.0).contains(&ratio),
        "drift {coarse:e}, ratio {ratio}"
    );
}

#[test]
fn a_diverging_drift_check_would_fail() {
    // The drift measure is sensitive: a 10× coarser step must show a larger drift.
    let params = ArmParams::default();
    let fine = energy_drift(&params, [0.5, 0.4, -0.7], [0.5, -1.0, 0.8]);
    let mut s = PlantState {
        q: Vector3::new(0.5, 0.4, -0.7),
        dq: Vector3::new(0.5, -1.0, 0.8),
    };
    let (t0, u0) = params.energy(&s.q, &s.dq);
    let mut worst: f64 = 0.0;
    for _ in 0..200 {
        s = rk4_step(&params, &s, &Vector3::zeros(), 1e-2);
        let (t, u) = params.energy(&s.q, &s.dq);
        worst = worst.max((t + u - t0 - u0).abs() / (t0.abs() + u0.abs()));
    }
    assert!(worst > fine * 10.0, "coarse {worst:e} vs fine {fine:e}");
}
