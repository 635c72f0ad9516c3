use gfsclik_env::{config::Config, control::ConstantScheduler, episode, scenario::ScenarioId};
fn main() {
    let cfg = Config::default();
    for id in [
        ScenarioId::Train,
        ScenarioId::Test,
        ScenarioId::MonteCarlo(0),
        ScenarioId::MonteCarlo(1),
    ] {
        let s = id.build(&cfg.arm, &cfg.monte_carlo).unwrap();
        let p = episode::PreparedScenario::new(&cfg, &s).unwrap();
        let t = std::time::Instant::now();
        let r = episode::run(&p, &mut ConstantScheduler, false);
        let el = t.elapsed();
        println!("{id}: ee0={:?} effort={:.3} rmse={:.5} maxe={:.4} maxv={:.4} jl={:?} div={:?} J={:.4e} time={el:?}", s.start_end_effector(&cfg.arm), r.effort, r.rmse, r.max_position_error, r.max_velocity_error, r.joint_limit, r.divergence, r.fitness);
    }
}
