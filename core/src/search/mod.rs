//! Gait search (docs/ALGORITHMS.md section 11): which timing of a gait walks
//! a robot at a command with the least energy, found by simulating variants
//! in the closed loop.
//!
//! The pieces, TOWR-style, each on its own:
//! - the variables: the free timings of a starting gait ([`SearchSpace`]),
//!   a point of the unit cube per variant;
//! - the optimizer: the cross-entropy method ([`Cem`]), seeded;
//! - the score: [`evaluate_variant`], the verdict as a filter, then the
//!   closed loop with noise and a push, the cost of transport, the push
//!   margin at three phases, the CoP margin;
//! - the bookkeeping: [`Search`] hands out each generation's variants and
//!   takes their results back in any order, from any thread, process or
//!   machine. Since the proposals depend only on the seed and the scores,
//!   and every score is deterministic, a search fed the results of an
//!   earlier run ([`Search::resume_with`]) proposes the same variants again
//!   and skips those it knows: that is what makes a search resumable, and a
//!   distributed run's ranking equal to a local one's.

mod cem;
mod evaluate;
mod evaluation;
mod space;

use std::collections::BTreeMap;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};

use serde::{Deserialize, Serialize};

pub use cem::{Cem, CemSettings};
pub use evaluate::{
    CommandScore, EvaluationSettings, Variant, VariantResult, OBJECTIVE_FELL, OBJECTIVE_INFEASIBLE,
    OBJECTIVE_UNTRACKED,
};
pub use evaluation::{evaluate_over, evaluate_variant, VariantEvaluation};
pub use space::{SearchSpace, DUTY_LIMITS};

use crate::model::Quadruped;

/// Why a search cannot go on.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct SearchError(pub String);

impl std::fmt::Display for SearchError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for SearchError {}

/// What is searched for and how long.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SearchSettings {
    /// Forward, lateral (m/s) and yaw rate (rad/s), in the heading frame.
    pub command: [f64; 3],
    /// A range of forward speeds instead of the command's (m/s): each
    /// variant is scored at each of them, with the command's lateral speed
    /// and yaw rate ([`evaluate_over`]). Empty: the command alone.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub speeds: Vec<f64>,
    /// How many variants in all.
    pub budget: usize,
    /// Variants per generation.
    pub population: usize,
    /// Seeds the optimizer and the sensor noise.
    pub seed: u64,
    pub evaluation: EvaluationSettings,
}

impl SearchSettings {
    /// The commands a variant is scored at: the command, or each of the
    /// speeds with its lateral speed and yaw rate.
    pub fn commands(&self) -> Vec<[f64; 3]> {
        if self.speeds.is_empty() {
            vec![self.command]
        } else {
            let [_, vy, wz] = self.command;
            self.speeds.iter().map(|&v| [v, vy, wz]).collect()
        }
    }

    pub fn validate(&self) -> Result<(), SearchError> {
        if self.speeds.iter().any(|x| !x.is_finite()) || self.speeds.len() > 16 {
            return Err(SearchError(format!(
                "the speeds must be at most 16 finite numbers: {:?}",
                self.speeds
            )));
        }
        if self.command.iter().any(|x| !x.is_finite()) {
            return Err(SearchError(format!(
                "the command is not finite: {:?}",
                self.command
            )));
        }
        if self.budget == 0 {
            return Err(SearchError("the budget is 0 variants".into()));
        }
        if self.population < 2 {
            return Err(SearchError(format!(
                "a generation of {} variants: the optimizer needs at least 2",
                self.population
            )));
        }
        self.evaluation.validate().map_err(SearchError)
    }
}

/// One variant of the generation under way, and its result once reported.
struct Slot {
    variant: Variant,
    result: Option<VariantResult>,
}

/// A search in progress: the optimizer, the generation under way and every
/// result reported.
pub struct Search {
    space: SearchSpace,
    settings: SearchSettings,
    cem: Cem,
    generation: usize,
    next_id: usize,
    current: Vec<Slot>,
    /// Results of an earlier run, by id, not yet met again.
    known: BTreeMap<usize, VariantResult>,
    /// Every result of a finished generation, and the current one's so
    /// far, in the order they were reported.
    results: Vec<VariantResult>,
}

impl Search {
    pub fn new(space: SearchSpace, settings: SearchSettings) -> Result<Search, SearchError> {
        space.validate().map_err(SearchError)?;
        settings.validate()?;
        let cem = Cem::new(&space.start(), settings.seed, CemSettings::default());
        Ok(Search {
            space,
            settings,
            cem,
            generation: 0,
            next_id: 0,
            current: Vec::new(),
            known: BTreeMap::new(),
            results: Vec::new(),
        })
    }

    pub fn space(&self) -> &SearchSpace {
        &self.space
    }

    pub fn settings(&self) -> &SearchSettings {
        &self.settings
    }

    /// Results of an earlier run of the same search (the lines of its
    /// results file): their variants are not handed out again. Each must be
    /// the result of the variant the search proposes under its id, which is
    /// checked as the search reaches it ([`Self::next_batch`]). Only ids not
    /// proposed yet can be given.
    pub fn resume_with(
        &mut self,
        known: impl IntoIterator<Item = VariantResult>,
    ) -> Result<(), SearchError> {
        for r in known {
            if r.id < self.next_id {
                return Err(SearchError(format!(
                    "variant {} was proposed already; give earlier results before the search starts",
                    r.id
                )));
            }
            if r.id >= self.settings.budget {
                return Err(SearchError(format!(
                    "the results hold variant {}, beyond this search's budget of {}",
                    r.id, self.settings.budget
                )));
            }
            self.known.insert(r.id, r);
        }
        Ok(())
    }

    /// The variants of the generation under way that have no result yet,
    /// proposing the next generation once the last is complete; empty when
    /// the budget is spent. Asking twice hands out the same variants again.
    pub fn next_batch(&mut self) -> Result<Vec<Variant>, SearchError> {
        loop {
            self.finish_generation();
            if !self.current.is_empty() {
                return Ok(self
                    .current
                    .iter()
                    .filter(|s| s.result.is_none())
                    .map(|s| s.variant.clone())
                    .collect());
            }
            if self.next_id >= self.settings.budget {
                return Ok(Vec::new());
            }
            self.propose()?;
        }
    }

    fn propose(&mut self) -> Result<(), SearchError> {
        let n = self
            .settings
            .population
            .min(self.settings.budget - self.next_id);
        // The starting gait is the first variant of the first generation, so
        // the search reports it beside what it finds.
        let mut points = if self.generation == 0 {
            vec![self.space.start()]
        } else {
            Vec::new()
        };
        let drawn = self.cem.ask(n - points.len());
        points.extend(drawn);
        for z in points {
            let gait = self
                .space
                .gait(&z)
                .map_err(|e| SearchError(format!("a proposed point makes no gait: {e}")))?;
            let variant = Variant {
                id: self.next_id,
                generation: self.generation,
                z,
                gait,
            };
            self.next_id += 1;
            let result = match self.known.remove(&variant.id) {
                Some(r) => {
                    check_result_of(&variant, &r)?;
                    self.results.push(r.clone());
                    Some(r)
                }
                None => None,
            };
            self.current.push(Slot { variant, result });
        }
        Ok(())
    }

    /// Takes the result of a variant handed out. Returns whether it was new:
    /// a second result for the same variant (a retried task) is ignored.
    pub fn report(&mut self, result: VariantResult) -> Result<bool, SearchError> {
        let slot = self
            .current
            .iter_mut()
            .find(|s| s.variant.id == result.id)
            .ok_or_else(|| {
                SearchError(format!(
                    "variant {} is not in the generation under way",
                    result.id
                ))
            })?;
        check_result_of(&slot.variant, &result)?;
        if slot.result.is_some() {
            return Ok(false);
        }
        slot.result = Some(result.clone());
        self.results.push(result);
        self.finish_generation();
        Ok(true)
    }

    /// Tells the optimizer a complete generation and starts the next.
    fn finish_generation(&mut self) {
        if self.current.is_empty() || self.current.iter().any(|s| s.result.is_none()) {
            return;
        }
        let scored: Vec<(Vec<f64>, f64)> = self
            .current
            .drain(..)
            .map(|s| {
                let objective = s.result.map_or(f64::NAN, |r| r.objective);
                (s.variant.z, objective)
            })
            .collect();
        self.cem.tell(&scored);
        self.generation += 1;
    }

    /// Whether every variant of the budget has its result.
    pub fn finished(&self) -> bool {
        self.next_id >= self.settings.budget && self.current.is_empty()
    }

    /// How many variants have their result.
    pub fn done(&self) -> usize {
        self.results.len()
    }

    /// Every result, in the order reported.
    pub fn results(&self) -> &[VariantResult] {
        &self.results
    }

    /// The results best first: by objective (the walking variants by cost
    /// of transport, then the others by how close they came), ties by id.
    pub fn ranking(&self) -> Vec<&VariantResult> {
        rank(&self.results)
    }

    /// The walking variants no other walking variant beats on both cost of
    /// transport and push margin, by cost of transport.
    pub fn pareto_front(&self) -> Vec<&VariantResult> {
        pareto_front(&self.results)
    }

    /// Evaluates a variant of this search ([`evaluate_over`] with its
    /// commands, seed and settings).
    pub fn evaluate(
        &self,
        robot: &Quadruped,
        joints: &[f64; 12],
        variant: &Variant,
    ) -> VariantResult {
        evaluate_over(
            robot,
            joints,
            variant,
            &self.settings.commands(),
            self.settings.seed,
            &self.settings.evaluation,
        )
    }
}

/// A result belongs to the variant it names: the same id, generation and gait.
fn check_result_of(variant: &Variant, r: &VariantResult) -> Result<(), SearchError> {
    if r.id != variant.id || r.generation != variant.generation || r.gait != variant.gait {
        return Err(SearchError(format!(
            "the result for variant {} (generation {}) is not for the variant this search proposes \
             (generation {}, gait {}): the results come from another search (robot, gait, bounds, \
             seed or settings differ)",
            r.id,
            r.generation,
            variant.generation,
            variant.gait.to_json().replace('\n', " ")
        )));
    }
    Ok(())
}

/// `results` best first (see [`Search::ranking`]).
pub fn rank(results: &[VariantResult]) -> Vec<&VariantResult> {
    let mut v: Vec<&VariantResult> = results.iter().collect();
    v.sort_by(|a, b| a.objective.total_cmp(&b.objective).then(a.id.cmp(&b.id)));
    v
}

/// The Pareto front of `results` (see [`Search::pareto_front`]); a walking
/// variant without a measured margin counts as margin 0.
pub fn pareto_front(results: &[VariantResult]) -> Vec<&VariantResult> {
    let walking: Vec<(&VariantResult, f64, f64)> = results
        .iter()
        .filter(|r| r.walks)
        .map(|r| (r, r.objective, r.push_margin.unwrap_or(0.0)))
        .collect();
    let mut front: Vec<&VariantResult> = walking
        .iter()
        .filter(|(_, c, m)| {
            !walking
                .iter()
                .any(|(_, c2, m2)| c2 <= c && m2 >= m && (c2 < c || m2 > m))
        })
        .map(|(r, _, _)| *r)
        .collect();
    front.sort_by(|a, b| a.objective.total_cmp(&b.objective).then(a.id.cmp(&b.id)));
    front
}

/// Runs a whole search on this machine, `threads` variants at a time
/// (1: on the calling thread, as in a Web Worker), calling `on_result` with
/// each result as soon as it is reported (to append it to a file, to show
/// progress). Stops taking new variants once `stop` is set; what finished is
/// reported. Returns whether the search finished.
pub fn run_local(
    search: &mut Search,
    robot: &Quadruped,
    joints: &[f64; 12],
    threads: usize,
    stop: &AtomicBool,
    mut on_result: impl FnMut(&Search, &VariantResult),
) -> Result<bool, SearchError> {
    let (commands, seed, evaluation) = {
        let s = &search.settings;
        (s.commands(), s.seed, s.evaluation)
    };
    let evaluate = |v: &Variant| evaluate_over(robot, joints, v, &commands, seed, &evaluation);
    loop {
        if stop.load(Ordering::Relaxed) {
            return Ok(false);
        }
        let batch = search.next_batch()?;
        if batch.is_empty() {
            return Ok(true);
        }
        let threads = threads.clamp(1, batch.len());
        if threads == 1 {
            for v in &batch {
                if stop.load(Ordering::Relaxed) {
                    return Ok(false);
                }
                let r = evaluate(v);
                if search.report(r.clone())? {
                    on_result(search, &r);
                }
            }
            continue;
        }
        let next = AtomicUsize::new(0);
        let (tx, rx) = std::sync::mpsc::channel();
        let reported = std::thread::scope(|scope| {
            for _ in 0..threads {
                let tx = tx.clone();
                let (next, batch, evaluate) = (&next, &batch, &evaluate);
                scope.spawn(move || loop {
                    if stop.load(Ordering::Relaxed) {
                        break;
                    }
                    let Some(v) = batch.get(next.fetch_add(1, Ordering::Relaxed)) else {
                        break;
                    };
                    if tx.send(evaluate(v)).is_err() {
                        break;
                    }
                });
            }
            drop(tx);
            // Reported on this thread as each arrives, so that a stop keeps
            // every result that finished.
            for r in rx {
                if search.report(r.clone())? {
                    on_result(search, &r);
                }
            }
            Ok::<(), SearchError>(())
        });
        reported?;
    }
}
