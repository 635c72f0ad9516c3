//! The controller: CLIK (eq. 12–13) with computed torque, and the gain schedulers that set its
//! PD gains at each control step.

mod clik;
mod schedule;

pub use clik::{Clik, ClikConfig, ClikObservation};
pub use schedule::{
    ConstantScheduler, ExternalScheduler, FuzzyScheduler, GainScheduler, Gains, ScheduleInput,
    SchedulerConfig,
};
