//! The optimization loop: ask → evaluate → tell, until the budget is spent, the optimizer
//! finishes, or a stop flag is raised.
//!
//! The driver owns no parallelism and no files: the caller's `evaluate` closure decides how a
//! batch is evaluated (the CLI uses rayon), and an observer sees one [`GenerationRecord`] per
//! batch (the CLI turns them into a progress bar and a JSONL log). Because every value the driver
//! produces depends only on the optimizer's candidates and the fitness values, a deterministic
//! optimizer and objective give a bit-identical [`RunOutcome`] whatever the thread count.
//!
//! [`run`] is the loop for Rust callers. [`drive`] is the same loop for callers whose code can
//! be interrupted or fail anywhere (the Python bindings drive Python optimizers, objectives and
//! callbacks with it): its hooks return a [`Halt`], and an [`AskTell`] call may report
//! [`OptimizerError::Interrupted`].

use std::sync::atomic::{AtomicBool, Ordering};

use serde::{Deserialize, Serialize};

use crate::error::{fmt_num, OptimizerError};

/// Something that can be driven by ask/tell: a running optimizer instance.
pub trait AskTell {
    /// The next batch; empty when the optimizer has finished.
    ///
    /// # Errors
    /// Whatever the optimizer reports.
    fn ask(&mut self) -> Result<Vec<Vec<f64>>, OptimizerError>;
    /// The next batch when only its first `limit` candidates will be evaluated (the remaining
    /// budget), and the size of the whole batch. An optimizer that lends its candidates (a
    /// plugin) copies only those; the default asks for the whole batch.
    ///
    /// # Errors
    /// Whatever the optimizer reports.
    fn ask_at_most(&mut self, limit: usize) -> Result<(Vec<Vec<f64>>, usize), OptimizerError> {
        let _ = limit;
        let batch = self.ask()?;
        let size = batch.len();
        Ok((batch, size))
    }
    /// The fitness of every candidate of the last batch, in order.
    ///
    /// # Errors
    /// Whatever the optimizer reports.
    fn tell(&mut self, fitness: &[f64]) -> Result<(), OptimizerError>;
    /// The optimizer's internal state for the log (a JSON object). An optimizer that reports
    /// none keeps the default, `{}`.
    ///
    /// # Errors
    /// Whatever the optimizer reports.
    fn status(&self) -> Result<serde_json::Value, OptimizerError> {
        Ok(serde_json::Value::Object(serde_json::Map::new()))
    }
}

impl AskTell for crate::host::Instance {
    fn ask(&mut self) -> Result<Vec<Vec<f64>>, OptimizerError> {
        crate::host::Instance::ask(self)
    }
    fn ask_at_most(&mut self, limit: usize) -> Result<(Vec<Vec<f64>>, usize), OptimizerError> {
        let batch = crate::host::Instance::ask_at_most(self, limit)?;
        let size = self.pending().unwrap_or(batch.len());
        Ok((batch, size))
    }
    fn tell(&mut self, fitness: &[f64]) -> Result<(), OptimizerError> {
        crate::host::Instance::tell(self, fitness)
    }
    fn status(&self) -> Result<serde_json::Value, OptimizerError> {
        self.status_json()
    }
}

/// Why a run ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum StopReason {
    /// The evaluation budget was spent.
    BudgetExhausted,
    /// The optimizer reported that it has finished (e.g. the GA's generation limit).
    OptimizerFinished,
    /// The stop flag was raised (Ctrl-C), or a call of [`drive`] was interrupted; the outcome
    /// holds the best found so far.
    Interrupted,
}

/// What the observer sees after each evaluated batch.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct GenerationRecord {
    /// Batch number, from 1.
    pub generation: u64,
    /// Evaluations spent so far, this batch included.
    pub evaluations: u64,
    /// Candidates evaluated in this batch (the last batch may be cut short by the budget).
    pub batch_size: usize,
    /// Best fitness in this batch.
    pub batch_best: f64,
    /// Mean fitness of this batch.
    pub batch_mean: f64,
    /// Best fitness found so far.
    pub best_fitness: f64,
    /// Whether this batch improved on the best so far.
    pub improved: bool,
    /// The optimizer's status after `tell` (a JSON object; `{}` if it reports none).
    pub status: serde_json::Value,
}

/// The result of a run: the best candidate and how the search went.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunOutcome {
    /// Best candidate found (the first one evaluated, if fitness ties).
    pub best: Vec<f64>,
    /// Its fitness.
    pub best_fitness: f64,
    /// Evaluations spent.
    pub evaluations: u64,
    /// Batches evaluated.
    pub generations: u64,
    /// Why the run ended.
    pub stop_reason: StopReason,
    /// The anytime curve: `(evaluations, best fitness so far)` after each batch.
    pub curve: Vec<(u64, f64)>,
}

/// Errors of a run: the optimizer's, the objective's, or the observer's.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum DriverError<E> {
    /// The optimizer failed or broke the protocol.
    #[error(transparent)]
    Optimizer(#[from] OptimizerError),
    /// The objective failed.
    #[error("objective failed: {0}")]
    Objective(E),
    /// The observer of [`drive`] failed.
    #[error("observer failed: {0}")]
    Observer(E),
    /// The run ended before a single evaluation (zero budget, or the optimizer finished at once).
    #[error("the run evaluated no candidate ({0})")]
    NothingEvaluated(&'static str),
}

/// How a hook of [`drive`] (the objective or the observer) ends the run instead of returning.
#[derive(Debug)]
pub enum Halt<E> {
    /// The call was interrupted (Ctrl-C while the caller's code ran): the run ends at once with
    /// [`StopReason::Interrupted`] and the best found so far. A batch whose evaluation was
    /// interrupted is dropped (not counted, not told); one the observer was shown stays counted.
    Interrupted,
    /// The call failed: the run ends with [`DriverError::Objective`] or
    /// [`DriverError::Observer`] carrying this error.
    Failed(E),
}

impl<E> From<E> for Halt<E> {
    fn from(error: E) -> Self {
        Self::Failed(error)
    }
}

/// Where a batch stands in the run, for the objective of [`drive`] (e.g. to name a bad value).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct BatchPosition {
    /// The batch number, from 1 (the [`GenerationRecord::generation`] it will have).
    pub generation: u64,
    /// Evaluations spent before this batch.
    pub evaluations: u64,
}

/// Run `optimizer` on `evaluate` for at most `budget` evaluations.
///
/// `evaluate` receives a batch and must return one fitness per candidate; a non-finite fitness
/// is an error ([`OptimizerError::InvalidFitness`] naming the candidate), never passed on. When
/// the budget does not cover a whole batch, only its first candidates are evaluated and the run
/// ends without telling the optimizer (which is then left mid-generation and not used again).
/// `stop` is checked before every batch: raising it ends the run with
/// [`StopReason::Interrupted`] and the best found so far.
///
/// # Errors
/// [`DriverError`]: optimizer errors, objective errors, or no evaluation at all.
pub fn run<O, E, F, G>(
    optimizer: &mut O,
    budget: u64,
    mut evaluate: F,
    mut observe: G,
    stop: &AtomicBool,
) -> Result<RunOutcome, DriverError<E>>
where
    O: AskTell + ?Sized,
    F: FnMut(&[Vec<f64>]) -> Result<Vec<f64>, E>,
    G: FnMut(&GenerationRecord),
{
    drive(
        optimizer,
        budget,
        |batch, _| evaluate(batch).map_err(Halt::Failed),
        |record| {
            observe(record);
            Ok(())
        },
        stop,
    )
}

/// [`run`] for callers whose code can be interrupted or fail anywhere: the loop, the budget,
/// the truncation of the last batch, the stop reasons and the outcome are those of [`run`].
///
/// `evaluate` also receives the batch's [`BatchPosition`]; it and `observe` return a [`Halt`]
/// to end the run early: [`Halt::Failed`] with an error, [`Halt::Interrupted`] with the best so
/// far. An optimizer call that returns [`OptimizerError::Interrupted`] ends the run the same way
/// (after an interrupted `tell` the batch stays counted: it was evaluated). To stop after the
/// current batch instead, `observe` raises `stop` (a batch cut by the budget still ends the run
/// as [`StopReason::BudgetExhausted`]).
///
/// # Errors
/// [`DriverError`]: optimizer errors, objective and observer failures, or no evaluation at all
/// (also when interrupted before the first batch was evaluated).
pub fn drive<O, E, F, G>(
    optimizer: &mut O,
    budget: u64,
    mut evaluate: F,
    mut observe: G,
    stop: &AtomicBool,
) -> Result<RunOutcome, DriverError<E>>
where
    O: AskTell + ?Sized,
    F: FnMut(&[Vec<f64>], BatchPosition) -> Result<Vec<f64>, Halt<E>>,
    G: FnMut(&GenerationRecord) -> Result<(), Halt<E>>,
{
    if budget == 0 {
        return Err(DriverError::NothingEvaluated("the budget is 0"));
    }
    let mut best: Option<(Vec<f64>, f64)> = None;
    let mut evaluations = 0u64;
    let mut generations = 0u64;
    let mut curve = Vec::new();
    let stop_reason = loop {
        if stop.load(Ordering::SeqCst) {
            break StopReason::Interrupted;
        }
        if evaluations >= budget {
            break StopReason::BudgetExhausted;
        }
        let remaining = usize::try_from(budget - evaluations).unwrap_or(usize::MAX);
        let Some((mut batch, size)) = unless_interrupted(optimizer.ask_at_most(remaining))? else {
            break StopReason::Interrupted;
        };
        if batch.is_empty() {
            break StopReason::OptimizerFinished;
        }
        if size > crate::limits::MAX_BATCH {
            return Err(OptimizerError::InvalidCandidate(format!(
                "the optimizer returned a batch of {size} candidates: more than the maximum \
                 batch of {} (docs/LIMITS.md)",
                crate::limits::MAX_BATCH
            ))
            .into());
        }
        let truncated = size > batch.len() || batch.len() > remaining;
        if truncated {
            batch.truncate(remaining);
        }
        let position = BatchPosition {
            generation: generations + 1,
            evaluations,
        };
        let fitness = match evaluate(&batch, position) {
            Ok(fitness) => fitness,
            Err(Halt::Interrupted) => break StopReason::Interrupted,
            Err(Halt::Failed(e)) => return Err(DriverError::Objective(e)),
        };
        if fitness.len() != batch.len() {
            return Err(OptimizerError::InvalidFitness(format!(
                "the objective returned {} values for a batch of {}",
                fitness.len(),
                batch.len()
            ))
            .into());
        }
        if let Some((i, f)) = fitness.iter().enumerate().find(|(_, f)| !f.is_finite()) {
            return Err(OptimizerError::InvalidFitness(format!(
                "the objective returned {} for candidate {i} of batch {}; expected a finite number",
                fmt_num(*f),
                generations + 1
            ))
            .into());
        }
        generations += 1;
        evaluations += batch.len() as u64;
        let (batch_arg, batch_best) =
            fitness
                .iter()
                .copied()
                .enumerate()
                .fold(
                    (0, f64::INFINITY),
                    |acc, (i, f)| if f < acc.1 { (i, f) } else { acc },
                );
        let improved = best.as_ref().is_none_or(|(_, b)| batch_best < *b);
        if improved {
            best = Some((batch[batch_arg].clone(), batch_best));
        }
        let best_fitness = best.as_ref().map_or(batch_best, |(_, b)| *b);
        curve.push((evaluations, best_fitness));
        if !truncated && unless_interrupted(optimizer.tell(&fitness))?.is_none() {
            break StopReason::Interrupted;
        }
        let Some(status) = unless_interrupted(optimizer.status())? else {
            break StopReason::Interrupted;
        };
        let record = GenerationRecord {
            generation: generations,
            evaluations,
            batch_size: batch.len(),
            batch_best,
            batch_mean: fitness.iter().sum::<f64>() / fitness.len() as f64,
            best_fitness,
            improved,
            status,
        };
        match observe(&record) {
            Ok(()) => {}
            Err(Halt::Interrupted) => break StopReason::Interrupted,
            Err(Halt::Failed(e)) => return Err(DriverError::Observer(e)),
        }
        if truncated {
            break StopReason::BudgetExhausted;
        }
    };
    let Some((best, best_fitness)) = best else {
        return Err(DriverError::NothingEvaluated(match stop_reason {
            StopReason::Interrupted => "interrupted before the first batch",
            _ => "the optimizer finished before asking for any candidate",
        }));
    };
    Ok(RunOutcome {
        best,
        best_fitness,
        evaluations,
        generations,
        stop_reason,
        curve,
    })
}

/// The value of an optimizer call, `None` if it was interrupted.
fn unless_interrupted<T>(result: Result<T, OptimizerError>) -> Result<Option<T>, OptimizerError> {
    match result {
        Ok(value) => Ok(Some(value)),
        Err(OptimizerError::Interrupted) => Ok(None),
        Err(e) => Err(e),
    }
}

#[cfg(test)]
#[allow(clippy::float_cmp)] // exact values are the point of these tests
mod tests {
    use super::*;

    /// Proposes `x = k` for batch k, two candidates per batch, finishing after `n` batches.
    struct Counter {
        k: u64,
        n: u64,
        told: Vec<Vec<f64>>,
        pending: bool,
    }

    impl AskTell for Counter {
        fn ask(&mut self) -> Result<Vec<Vec<f64>>, OptimizerError> {
            assert!(!self.pending, "ask twice without tell");
            if self.k >= self.n {
                return Ok(vec![]);
            }
            self.k += 1;
            self.pending = true;
            let x = self.k as f64;
            Ok(vec![vec![x], vec![-x]])
        }
        fn tell(&mut self, f: &[f64]) -> Result<(), OptimizerError> {
            self.pending = false;
            self.told.push(f.to_vec());
            Ok(())
        }
        fn status(&self) -> Result<serde_json::Value, OptimizerError> {
            Ok(serde_json::json!({ "k": self.k }))
        }
    }

    fn counter(n: u64) -> Counter {
        Counter {
            k: 0,
            n,
            told: vec![],
            pending: false,
        }
    }

    fn objective(batch: &[Vec<f64>]) -> Result<Vec<f64>, String> {
        // Minimised at large x: best is the latest positive candidate.
        Ok(batch.iter().map(|x| 100.0 - x[0]).collect())
    }

    #[test]
    fn budget_cuts_the_last_batch_and_stops_without_tell() {
        let mut o = counter(100);
        let mut seen = vec![];
        let out = run(
            &mut o,
            5,
            objective,
            |r| seen.push(r.clone()),
            &AtomicBool::new(false),
        )
        .unwrap();
        assert_eq!(out.evaluations, 5);
        assert_eq!(out.generations, 3);
        assert_eq!(out.stop_reason, StopReason::BudgetExhausted);
        assert_eq!(o.told.len(), 2, "the cut batch is not told");
        assert_eq!(out.best, vec![3.0]);
        assert_eq!(seen.last().unwrap().batch_size, 1);
        assert_eq!(out.curve, vec![(2, 99.0), (4, 98.0), (5, 97.0)]);
    }

    #[test]
    fn optimizer_finish_and_interrupt() {
        let mut o = counter(2);
        let out = run(&mut o, 100, objective, |_| {}, &AtomicBool::new(false)).unwrap();
        assert_eq!(out.stop_reason, StopReason::OptimizerFinished);
        assert_eq!(out.evaluations, 4);

        let stop = AtomicBool::new(false);
        let mut o = counter(100);
        let out = run(
            &mut o,
            100,
            objective,
            |r| {
                if r.generation == 3 {
                    stop.store(true, Ordering::SeqCst);
                }
            },
            &stop,
        )
        .unwrap();
        assert_eq!(out.stop_reason, StopReason::Interrupted);
        assert_eq!(out.generations, 3);
        assert_eq!(out.best_fitness, 97.0);
    }

    #[test]
    fn bad_fitness_is_an_error_naming_the_candidate() {
        let mut o = counter(5);
        let err = run(
            &mut o,
            10,
            |b: &[Vec<f64>]| Ok::<_, String>(vec![1.0, f64::NAN][..b.len()].to_vec()),
            |_| {},
            &AtomicBool::new(false),
        )
        .unwrap_err();
        let msg = err.to_string();
        assert!(msg.contains("NaN") && msg.contains("candidate 1"), "{msg}");
        let mut o = counter(5);
        let err = run(
            &mut o,
            10,
            |_: &[Vec<f64>]| Ok::<_, String>(vec![1.0]),
            |_| {},
            &AtomicBool::new(false),
        )
        .unwrap_err();
        assert!(err.to_string().contains("1 values for a batch of 2"));
        let mut o = counter(5);
        assert!(matches!(
            run(&mut o, 0, objective, |_| {}, &AtomicBool::new(false)),
            Err(DriverError::NothingEvaluated(_))
        ));
    }

    /// A foreign optimizer: no status of its own, and an `ask`/`tell` that can be interrupted.
    struct Foreign {
        inner: Counter,
        interrupt_ask: Option<u64>,
        interrupt_tell: Option<u64>,
    }

    impl AskTell for Foreign {
        fn ask(&mut self) -> Result<Vec<Vec<f64>>, OptimizerError> {
            if self.interrupt_ask == Some(self.inner.k + 1) {
                return Err(OptimizerError::Interrupted);
            }
            self.inner.ask()
        }
        fn tell(&mut self, f: &[f64]) -> Result<(), OptimizerError> {
            if self.interrupt_tell == Some(self.inner.k) {
                return Err(OptimizerError::Interrupted);
            }
            self.inner.tell(f)
        }
    }

    fn foreign(ask: Option<u64>, tell: Option<u64>) -> Foreign {
        Foreign {
            inner: counter(100),
            interrupt_ask: ask,
            interrupt_tell: tell,
        }
    }

    fn hook(batch: &[Vec<f64>], _: BatchPosition) -> Result<Vec<f64>, Halt<String>> {
        Ok(objective(batch)?)
    }

    #[test]
    fn drive_is_run_with_positions_and_a_default_status() {
        let mut positions = vec![];
        let mut records = vec![];
        let mut o = foreign(None, None);
        let out = drive(
            &mut o,
            5,
            |b, p| {
                positions.push(p);
                hook(b, p)
            },
            |r| {
                records.push(r.clone());
                Ok(())
            },
            &AtomicBool::new(false),
        )
        .unwrap();
        let mut c = counter(100);
        let same = run(&mut c, 5, objective, |_| {}, &AtomicBool::new(false)).unwrap();
        assert_eq!(out, same);
        let at = |generation, evaluations| BatchPosition {
            generation,
            evaluations,
        };
        assert_eq!(positions, vec![at(1, 0), at(2, 2), at(3, 4)]);
        assert!(records.iter().all(|r| r.status == serde_json::json!({})));
    }

    #[test]
    fn an_interrupted_evaluation_drops_its_batch() {
        let mut o = counter(100);
        let out = drive(
            &mut o,
            100,
            |b, p| {
                if p.generation == 3 {
                    return Err(Halt::Interrupted);
                }
                hook(b, p)
            },
            |_| Ok(()),
            &AtomicBool::new(false),
        )
        .unwrap();
        assert_eq!(out.stop_reason, StopReason::Interrupted);
        assert_eq!((out.generations, out.evaluations), (2, 4));
        assert_eq!(out.curve, vec![(2, 99.0), (4, 98.0)]);
        assert_eq!(o.told.len(), 2, "the interrupted batch is not told");
        assert!(o.pending);
    }

    #[test]
    fn interrupted_optimizer_calls_keep_what_was_evaluated() {
        // `ask` of batch 3 interrupted: two batches.
        let mut o = foreign(Some(3), None);
        let out = drive(&mut o, 100, hook, |_| Ok(()), &AtomicBool::new(false)).unwrap();
        assert_eq!(out.stop_reason, StopReason::Interrupted);
        assert_eq!(out.generations, 2);
        // `tell` of batch 2 interrupted: batch 2 was evaluated, so it counts, unobserved.
        let mut seen = 0;
        let mut o = foreign(None, Some(2));
        let out = drive(
            &mut o,
            100,
            hook,
            |_| {
                seen += 1;
                Ok(())
            },
            &AtomicBool::new(false),
        )
        .unwrap();
        assert_eq!(out.stop_reason, StopReason::Interrupted);
        assert_eq!((out.generations, out.evaluations, seen), (2, 4, 1));
        assert_eq!(out.best, vec![2.0]);
        // Interrupted before anything was evaluated: nothing to return.
        let mut o = foreign(Some(1), None);
        let err = drive(&mut o, 100, hook, |_| Ok(()), &AtomicBool::new(false)).unwrap_err();
        assert!(
            matches!(
                err,
                DriverError::NothingEvaluated("interrupted before the first batch")
            ),
            "{err}"
        );
    }

    #[test]
    fn the_observer_can_fail_interrupt_or_raise_the_stop_flag() {
        let mut o = counter(100);
        let err = drive(
            &mut o,
            100,
            hook,
            |r| match r.generation {
                2 => Err(Halt::Failed("no disk".to_string())),
                _ => Ok(()),
            },
            &AtomicBool::new(false),
        )
        .unwrap_err();
        assert!(
            matches!(&err, DriverError::Observer(e) if e == "no disk"),
            "{err}"
        );
        assert_eq!(err.to_string(), "observer failed: no disk");
        // Interrupting on the batch the budget cuts ends as interrupted; raising the flag
        // there leaves the budget's reason.
        for (halt, reason) in [
            (true, StopReason::Interrupted),
            (false, StopReason::BudgetExhausted),
        ] {
            let stop = AtomicBool::new(false);
            let mut o = counter(100);
            let out = drive(
                &mut o,
                5,
                hook,
                |r| {
                    if r.generation == 3 {
                        if halt {
                            return Err(Halt::Interrupted);
                        }
                        stop.store(true, Ordering::SeqCst);
                    }
                    Ok(())
                },
                &stop,
            )
            .unwrap();
            assert_eq!((out.stop_reason, out.evaluations), (reason, 5));
        }
    }
}
