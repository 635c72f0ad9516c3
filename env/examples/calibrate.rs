//! Calibration helper: reads a JSON array of scenarios on stdin (with optional "kp0","kd0","k_n","k_phi"
//! overrides as argv), prints effort, RMSE, joint-limit violation per scenario as JSON lines.
use gfsclik_env::{config::Config, control::ConstantScheduler, episode, scenario::Scenario};
use std::io::Read;
fn main() {
    let args: Vec<f64> = std::env::args()
        .skip(1)
        .map(|a| a.parse().unwrap())
        .collect();
    let mut cfg = Config::default();
    if args.len() >= 4 {
        cfg.controller.kp0 = args[0];
        cfg.controller.kd0 = args[1];
        cfg.controller.k_n = args[2];
        cfg.controller.k_phi = args[3];
    }
    cfg.fitness.position_error_limit_m = 10.0;
    cfg.fitness.velocity_error_limit_mps = 100.0;
    let mut s = String::new();
    std::io::stdin().read_to_string(&mut s).unwrap();
    let scns: Vec<Scenario> = serde_json::from_str(&s).unwrap();
    for sc in scns {
        let p = episode::PreparedScenario::new(&cfg, &sc).unwrap();
        let r = episode::run(&p, &mut ConstantScheduler, true);
        let tr = r.trace.as_ref().unwrap();
        let qmax: Vec<f64> = (0..3)
            .map(|j| tr.iter().map(|row| row.q[j]).fold(f64::MIN, f64::max))
            .collect();
        let qmin: Vec<f64> = (0..3)
            .map(|j| tr.iter().map(|row| row.q[j]).fold(f64::MAX, f64::min))
            .collect();
        println!(
            "{}",
            serde_json::json!({"name": sc.name, "effort": r.effort, "rmse": r.rmse, "maxe": r.max_position_error, "maxv": r.max_velocity_error, "jl": r.joint_limit, "div": r.divergence, "qmax": qmax, "qmin": qmin, "ee0": sc.start_end_effector(&cfg.arm).as_slice()})
        );
    }
}
