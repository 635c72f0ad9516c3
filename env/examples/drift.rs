use gfsclik_env::arm::ArmParams;
use gfsclik_env::plant::{rk4_step, PlantState};
use nalgebra::Vector3;
fn main() {
    let params = ArmParams::default();
    for (q0, dq0) in [
        ([-1.17, 0.3, -0.2], [0.0; 3]),
        ([-1.57, 0.6, -0.5], [0.5, -0.5, 0.5]),
        ([0.1311, -0.5174, 1.5273], [0.0; 3]),
        ([1.2, 0.3, 0.2], [0.0; 3]),
    ] {
        for dt in [1e-3, 5e-4] {
            let mut s = PlantState {
                q: Vector3::from(q0),
                dq: Vector3::from(dq0),
            };
            let (t0, u0) = params.energy(&s.q, &s.dq);
            let umin = -0.25 * 9.81 * (0.3 + 0.6 + 0.9);
            let mut worst: f64 = 0.0;
            let mut vmax: f64 = 0.0;
            for _ in 0..(2.0 / dt) as usize {
                s = rk4_step(&params, &s, &Vector3::zeros(), dt);
                let (t, u) = params.energy(&s.q, &s.dq);
                worst = worst.max((t + u - t0 - u0).abs() / (t0 + u0 - umin));
                vmax = vmax.max(s.dq.amax());
            }
            println!("{q0:?} dt={dt} drift={worst:e} vmax={vmax}");
        }
    }
}
