//! The paper's reported figures (Section 4: the text and the captions of Fig. 3–7). Reported,
//! not measured: `gfsclik reproduce` prints ours beside them and every leaderboard carries them.

use serde_json::{json, Value};

/// What the paper reports for one controller on one scenario.
pub struct PaperRow {
    /// RMSE (m).
    pub rmse_m: f64,
    /// Effort ∫τᵀτ dt.
    pub effort: f64,
    /// Joint-limit outcome, as the paper states it.
    pub joint_limit: &'static str,
}

/// Training scenario, plain CLIK.
pub const PAPER_TRAIN_CLIK: PaperRow = PaperRow {
    rmse_m: 0.0072,
    effort: 73.01,
    joint_limit: "none",
};
/// Training scenario, the paper's GFS.
pub const PAPER_TRAIN_GFS: PaperRow = PaperRow {
    rmse_m: 0.0131,
    effort: 72.54,
    joint_limit: "none",
};
/// Testing scenario, plain CLIK.
pub const PAPER_TEST_CLIK: PaperRow = PaperRow {
    rmse_m: 0.0247,
    effort: 67.69,
    joint_limit: "θ1 > π",
};
/// Testing scenario, the paper's GFS.
pub const PAPER_TEST_GFS: PaperRow = PaperRow {
    rmse_m: 0.0157,
    effort: 60.65,
    joint_limit: "none",
};
/// Monte Carlo: GFS effort lower in 200/200 …
pub const PAPER_MC_EFFORT_LOWER: usize = 200;
/// … RMSE better in 127/200 …
pub const PAPER_MC_RMSE_BETTER: usize = 127;
/// … of 200 trajectories.
pub const PAPER_MC_COUNT: usize = 200;

fn row_json(r: &PaperRow) -> Value {
    json!({ "rmse_m": r.rmse_m, "effort": r.effort, "joint_limit": r.joint_limit })
}

/// The paper's figures as `reproduce.json` records them (`paper`).
pub fn reproduce_json() -> Value {
    json!({
        "source": "Section 4 of the paper (text and captions of Fig. 3-7)",
        "training": { "clik": row_json(&PAPER_TRAIN_CLIK), "gfs": row_json(&PAPER_TRAIN_GFS) },
        "testing": { "clik": row_json(&PAPER_TEST_CLIK), "gfs": row_json(&PAPER_TEST_GFS) },
        "monte_carlo": {
            "count": PAPER_MC_COUNT,
            "effort_lower": PAPER_MC_EFFORT_LOWER,
            "rmse_better": PAPER_MC_RMSE_BETTER,
        },
    })
}

/// The paper's GFS figures as a leaderboard records them (`reported`; J equals the effort
/// there, no penalties).
pub fn leaderboard_json() -> Value {
    json!({
        "source": "reported in the paper (Section 4, Fig. 3-7), not measured",
        "training": {"effort": PAPER_TRAIN_GFS.effort, "rmse_m": PAPER_TRAIN_GFS.rmse_m, "joint_limit": PAPER_TRAIN_GFS.joint_limit},
        "testing": {"effort": PAPER_TEST_GFS.effort, "rmse_m": PAPER_TEST_GFS.rmse_m, "joint_limit": PAPER_TEST_GFS.joint_limit},
        "plain_clik": {
            "training": {"effort": PAPER_TRAIN_CLIK.effort, "rmse_m": PAPER_TRAIN_CLIK.rmse_m},
            "testing": {"effort": PAPER_TEST_CLIK.effort, "rmse_m": PAPER_TEST_CLIK.rmse_m, "joint_limit": PAPER_TEST_CLIK.joint_limit},
        },
        "monte_carlo": {"count": PAPER_MC_COUNT, "effort_lower": PAPER_MC_EFFORT_LOWER, "rmse_better": PAPER_MC_RMSE_BETTER},
    })
}
