//! The gait search (`quadcore::search`): the `Search` object that proposes
//! variants and takes their results back in any order (what a driver of
//! remote workers needs), `evaluate_variant` for a worker, and a whole
//! search on this machine's threads.
//!
//! Results cross into Python as the JSON lines of a results file (a
//! `VariantResult` serialized by the core) or as the dicts they parse to, so
//! that a line written by a worker, by this machine or by `quadctl search`
//! is the same bytes.

use std::sync::atomic::{AtomicBool, Ordering};

use pyo3::prelude::*;
use pyo3::types::{PyDict, PyString, PyTuple};
use quadcore::gait::Gait;
use quadcore::search::{
    evaluate_over, run_local, EvaluationSettings, Search as CoreSearch, SearchSettings,
    SearchSpace, Variant as CoreVariant, VariantResult, DUTY_LIMITS,
};
use serde_json::Value;

use crate::convert::{from_py, to_py, value_error};
use crate::robot::{robot_or_default, Robot};
use crate::walk::{command_check, command_of, gait_of, gait_value};

/// One gait variant a search proposed: its number, its generation, its
/// point in the search's unit cube and its gait. Picklable, for a worker.
#[pyclass(frozen, module = "quadcore")]
#[derive(Clone)]
pub struct Variant {
    pub variant: CoreVariant,
}

#[pymethods]
impl Variant {
    #[getter]
    fn id(&self) -> usize {
        self.variant.id
    }

    #[getter]
    fn generation(&self) -> usize {
        self.variant.generation
    }

    /// Its point in the unit cube (cycle, duties, phases: those free).
    #[getter]
    fn z(&self) -> Vec<f64> {
        self.variant.z.clone()
    }

    /// Its gait file (a dict), as `quadcore.gait` gives.
    #[getter]
    fn gait<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        to_py(py, &gait_value(&self.variant.gait))
    }

    #[staticmethod]
    fn _from_state(id: usize, generation: usize, z: Vec<f64>, gait: &str) -> PyResult<Variant> {
        let gait = Gait::from_json(gait).map_err(value_error)?;
        Ok(Variant {
            variant: CoreVariant {
                id,
                generation,
                z,
                gait,
            },
        })
    }

    fn __reduce__<'py>(slf: &Bound<'py, Self>) -> PyResult<Bound<'py, PyTuple>> {
        let py = slf.py();
        let v = &slf.get().variant;
        let ctor = py.get_type::<Variant>().getattr("_from_state")?;
        // The gait file writes each number so that it reads back the same
        // f64: the copy is the same variant, bit for bit.
        let args = (v.id, v.generation, v.z.clone(), v.gait.to_json());
        PyTuple::new(py, [ctor, args.into_pyobject(py)?.into_any()])
    }

    fn __repr__(&self) -> String {
        let g = &self.variant.gait;
        format!(
            "Variant(id={}, generation={}, cycle={:.3} s, duty=[{}])",
            self.variant.id,
            self.variant.generation,
            g.cycle,
            (0..4)
                .map(|l| format!("{:.2}", g.duty_factor(l)))
                .collect::<Vec<_>>()
                .join(", ")
        )
    }
}

/// The evaluation settings as a dict: the defaults, or `"quick"`'s (short
/// walks, one push probe), with `overrides` (any of its keys) applied.
fn evaluation_of(
    preset: &str,
    overrides: Option<&Bound<'_, PyDict>>,
) -> PyResult<EvaluationSettings> {
    let base = match preset {
        "default" => EvaluationSettings::default(),
        "quick" => EvaluationSettings::quick(),
        other => {
            return Err(value_error(format!(
                "evaluation settings are \"default\" or \"quick\", not \"{other}\""
            )))
        }
    };
    let mut v = serde_json::to_value(base).map_err(value_error)?;
    if let Some(o) = overrides {
        let Value::Object(over) = from_py(o.as_any())? else {
            unreachable!("a dict converts to an object");
        };
        let fields = v.as_object_mut().expect("settings serialize to an object");
        for (k, x) in over {
            if !fields.contains_key(&k) {
                let mut names: Vec<&String> = fields.keys().collect();
                names.sort();
                return Err(value_error(format!(
                    "no evaluation setting '{k}' (they are {})",
                    names
                        .iter()
                        .map(|s| s.as_str())
                        .collect::<Vec<_>>()
                        .join(", ")
                )));
            }
            fields.insert(k, x);
        }
    }
    let e: EvaluationSettings =
        serde_json::from_value(v).map_err(|e| value_error(format!("evaluation settings: {e}")))?;
    e.validate().map_err(value_error)?;
    Ok(e)
}

/// An evaluation argument: None (the defaults), `"default"`, `"quick"`, or
/// a dict of settings over the defaults (a complete one from
/// `evaluation_settings` included).
fn evaluation_arg(x: Option<&Bound<'_, PyAny>>) -> PyResult<EvaluationSettings> {
    match x {
        None => evaluation_of("default", None),
        Some(x) if x.is_none() => evaluation_of("default", None),
        Some(x) => {
            if let Ok(s) = x.cast::<PyString>() {
                return evaluation_of(s.to_str()?, None);
            }
            let d = x.cast::<PyDict>().map_err(|_| {
                value_error("evaluation settings are None, \"default\", \"quick\" or a dict")
            })?;
            evaluation_of("default", Some(d))
        }
    }
}

/// How a variant is simulated and scored, as a dict (`stand_s`, `walk_s`,
/// `measured_s`, `control_rate`, the tracking tolerances, `sensor_noise`,
/// the walk's push, the push-margin probes, `filter_by_verdict`): the
/// defaults, or `"quick"`'s (4 s walks, one probe), with `overrides`.
#[pyfunction]
#[pyo3(signature = (preset="default", **overrides))]
pub fn evaluation_settings<'py>(
    py: Python<'py>,
    preset: &str,
    overrides: Option<&Bound<'py, PyDict>>,
) -> PyResult<Bound<'py, PyAny>> {
    let e = evaluation_of(preset, overrides)?;
    to_py(py, &serde_json::to_value(e).map_err(value_error)?)
}

/// A result from Python: a results file's JSON line, or the dict it parses to.
fn result_of(x: &Bound<'_, PyAny>) -> PyResult<VariantResult> {
    let parsed = if let Ok(s) = x.cast::<PyString>() {
        serde_json::from_str(s.to_str()?)
    } else {
        serde_json::from_value(from_py(x)?)
    };
    parsed.map_err(|e| value_error(format!("not a variant's result: {e}")))
}

fn result_line(r: &VariantResult) -> PyResult<String> {
    serde_json::to_string(r).map_err(value_error)
}

fn result_out<'py>(py: Python<'py>, r: &VariantResult, line: bool) -> PyResult<Bound<'py, PyAny>> {
    if line {
        Ok(PyString::new(py, &result_line(r)?).into_any())
    } else {
        result_dict(py, r)
    }
}

fn result_dict<'py>(py: Python<'py>, r: &VariantResult) -> PyResult<Bound<'py, PyAny>> {
    to_py(py, &serde_json::to_value(r).map_err(value_error)?)
}

/// Without bounds, every timing is free around the starting gait, as
/// `quadctl search` frees them: the cycle within 0.6 to 1.5 times its own,
/// the duties 0.2 beyond its own, the phases 0.15 either way.
fn space_of(
    base: Gait,
    cycle: Option<[f64; 2]>,
    duty: Option<[f64; 2]>,
    phase: Option<f64>,
) -> SearchSpace {
    if cycle.is_some() || duty.is_some() || phase.is_some() {
        return SearchSpace {
            base,
            cycle,
            duty,
            phase,
        };
    }
    let [dmin, dmax] = DUTY_LIMITS;
    let duties: Vec<f64> = (0..4).map(|l| base.stance_fraction(l)).collect();
    let lo = duties.iter().copied().fold(f64::INFINITY, f64::min);
    let hi = duties.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    let c = base.cycle;
    SearchSpace {
        cycle: Some([0.6 * c, (1.5 * c).min(quadcore::gait::MAX_CYCLE)]),
        duty: Some([(lo - 0.2).max(dmin), (hi + 0.2).min(dmax)]),
        phase: Some(0.15),
        base,
    }
}

/// A gait search in progress: the seeded cross-entropy optimizer over the
/// free timings of a starting gait, the generation under way and every
/// result reported.
///
/// `next_batch()` hands out the generation's variants that have no result
/// yet (the next generation once the last is complete; empty when the
/// budget is spent); `report(result)` takes a result back, from any worker
/// and in any order (a second result for a variant is ignored and returns
/// False). `resume(results)`, before the first batch, feeds it the results
/// of an earlier run of the same search: their variants are not handed out
/// again. Proposals depend only on the seed and the scores, and every
/// score is deterministic, so the ranking is the same however the
/// variants were evaluated.
#[pyclass(module = "quadcore")]
pub struct Search {
    search: CoreSearch,
}

#[pymethods]
impl Search {
    /// A search for the timing of `gait` (a preset name, gait file text or
    /// dict, or a path) that walks the command (vx, vy m/s, wz rad/s) with
    /// the least cost of transport. `cycle` = (lo, hi) s, `duty` = (lo, hi)
    /// and `phase` = r (a fraction of the cycle RF, LH and RH may move
    /// their touchdown) free those timings; with none given all three are
    /// free around the starting gait, as in `quadctl search`. `speeds`:
    /// forward speeds (m/s) to score each variant at instead of `vx` (with
    /// `vy` and `wz`), walking when it walks them all. `budget` variants in all, `population` per generation; `seed` seeds the
    /// optimizer and the sensor noise; `evaluation`: see
    /// `evaluation_settings`.
    #[new]
    #[pyo3(signature = (gait, vx=0.0, vy=0.0, wz=0.0, *, speeds=None, budget=64, population=8, seed=1, cycle=None, duty=None, phase=None, evaluation=None))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        gait: &Bound<'_, PyAny>,
        vx: f64,
        vy: f64,
        wz: f64,
        speeds: Option<Vec<f64>>,
        budget: usize,
        population: usize,
        seed: u64,
        cycle: Option<(f64, f64)>,
        duty: Option<(f64, f64)>,
        phase: Option<f64>,
        evaluation: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<Search> {
        let base = gait_of(gait)?;
        let space = space_of(base, cycle.map(Into::into), duty.map(Into::into), phase);
        let speeds = speeds.unwrap_or_default();
        for &v in &speeds {
            command_check(v, vy, wz).map_err(|e| value_error(format!("speeds: {e}")))?;
        }
        let settings = SearchSettings {
            command: command_of(vx, vy, wz)?,
            speeds,
            budget,
            population,
            seed,
            evaluation: evaluation_arg(evaluation)?,
        };
        let search = CoreSearch::new(space, settings).map_err(value_error)?;
        Ok(Search { search })
    }

    /// The search space: the starting gait (a gait file) and the bounds.
    #[getter]
    fn space<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        to_py(
            py,
            &serde_json::to_value(self.search.space()).map_err(value_error)?,
        )
    }

    /// The settings: command, budget, population, seed, evaluation.
    #[getter]
    fn settings<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        to_py(
            py,
            &serde_json::to_value(self.search.settings()).map_err(value_error)?,
        )
    }

    /// The first line of a results file for this search, as `quadctl
    /// search --out` writes it: format, version, robot (as named: `default`
    /// or a path), its mass, the space and the settings.
    fn header<'py>(
        &self,
        py: Python<'py>,
        robot: &Robot,
        robot_name: &str,
    ) -> PyResult<Bound<'py, PyAny>> {
        let v = serde_json::json!({
            "format": "quadcore-search",
            "version": 1,
            "robot": robot_name,
            "robot_mass": robot.robot.model.total_mass(),
            "space": self.search.space(),
            "settings": self.search.settings(),
        });
        to_py(py, &v)
    }

    #[getter]
    fn budget(&self) -> usize {
        self.search.settings().budget
    }

    /// How many variants have their result.
    #[getter]
    fn done(&self) -> usize {
        self.search.done()
    }

    /// Whether every variant of the budget has its result.
    #[getter]
    fn finished(&self) -> bool {
        self.search.finished()
    }

    /// Results of an earlier run (JSON lines or dicts), before the first batch.
    fn resume(&mut self, results: Vec<Bound<'_, PyAny>>) -> PyResult<()> {
        let known = results
            .iter()
            .map(result_of)
            .collect::<PyResult<Vec<_>>>()?;
        self.search.resume_with(known).map_err(value_error)
    }

    /// The variants of the generation under way still without a result
    /// (asking twice gives the same ones); empty when the search is done.
    fn next_batch(&mut self) -> PyResult<Vec<Variant>> {
        let batch = self.search.next_batch().map_err(value_error)?;
        Ok(batch
            .into_iter()
            .map(|variant| Variant { variant })
            .collect())
    }

    /// Takes a result (a JSON line or its dict); False when the variant had
    /// one already. A result that is not of a variant under way raises.
    fn report(&mut self, result: &Bound<'_, PyAny>) -> PyResult<bool> {
        let r = result_of(result)?;
        self.search.report(r).map_err(value_error)
    }

    /// Evaluates a variant of this search on `robot` (the default robot
    /// when None): its result as a dict, or as its results file's JSON line
    /// with `line=True` (see `evaluate_variant`).
    #[pyo3(signature = (variant, robot=None, *, line=false))]
    fn evaluate<'py>(
        &self,
        py: Python<'py>,
        variant: &Variant,
        robot: Option<PyRef<'py, Robot>>,
        line: bool,
    ) -> PyResult<Bound<'py, PyAny>> {
        let robot = robot_or_default(robot)?;
        let (r, joints) = (&robot.robot, robot.joints);
        let result = py.detach(|| self.search.evaluate(r, &joints, &variant.variant));
        result_out(py, &result, line)
    }

    /// Every result so far (dicts), in the order reported.
    fn results<'py>(&self, py: Python<'py>) -> PyResult<Vec<Bound<'py, PyAny>>> {
        self.search
            .results()
            .iter()
            .map(|r| result_dict(py, r))
            .collect()
    }

    /// The results best first: walking variants by cost of transport, then
    /// the others by how close they came; ties by id.
    fn ranking<'py>(&self, py: Python<'py>) -> PyResult<Vec<Bound<'py, PyAny>>> {
        self.search
            .ranking()
            .into_iter()
            .map(|r| result_dict(py, r))
            .collect()
    }

    /// The walking variants no other walking one beats on both cost of
    /// transport and push margin, by cost of transport.
    fn pareto_front<'py>(&self, py: Python<'py>) -> PyResult<Vec<Bound<'py, PyAny>>> {
        self.search
            .pareto_front()
            .into_iter()
            .map(|r| result_dict(py, r))
            .collect()
    }

    /// Runs the rest of the search on this machine, `threads` variants at a
    /// time (the CPUs when None; 1 on this thread), calling `on_result`
    /// with each new result's JSON line as it is reported (to append it to
    /// a results file). Ctrl-C (or an exception from `on_result`) stops
    /// taking new variants; the ones that finished are kept, and the
    /// exception is raised. Returns whether the search finished.
    #[pyo3(signature = (robot=None, threads=None, on_result=None))]
    fn run(
        &mut self,
        py: Python<'_>,
        robot: Option<PyRef<'_, Robot>>,
        threads: Option<usize>,
        on_result: Option<Bound<'_, PyAny>>,
    ) -> PyResult<bool> {
        let robot = robot_or_default(robot)?;
        let (r, joints) = (&robot.robot, robot.joints);
        let threads = threads
            .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()))
            .clamp(1, 256);
        let callback = on_result.map(|c| c.unbind());
        let stop = AtomicBool::new(false);
        let mut raised: Option<PyErr> = None;
        let search = &mut self.search;
        let finished = py.detach(|| {
            run_local(search, r, &joints, threads, &stop, |_, result| {
                Python::attach(|py| {
                    let outcome = py.check_signals().and_then(|_| match &callback {
                        Some(c) => c.call1(py, (result_line(result)?,)).map(|_| ()),
                        None => Ok(()),
                    });
                    if let Err(e) = outcome {
                        stop.store(true, Ordering::Relaxed);
                        raised.get_or_insert(e);
                    }
                })
            })
        });
        if let Some(e) = raised {
            return Err(e);
        }
        finished.map_err(value_error)
    }

    fn __repr__(&self) -> String {
        format!(
            "Search({} of {} variants done)",
            self.search.done(),
            self.search.settings().budget
        )
    }
}

/// Simulates and scores one variant, as a worker of a distributed search
/// does: `robot` (the default robot when None) standing on its stance, at
/// the command (or each of the speeds), seed and evaluation settings of
/// `settings` (the search's `Search.settings` dict). Deterministic: the
/// same on any thread, process or machine of the same build, and what
/// `Search.evaluate` gives. The result as a dict (id, generation, gait,
/// feasible, reasons, simulated, walks, fell_at, reached, error,
/// cost_of_transport, mean_power, push_margin, push_margins, cop_margin,
/// objective; per_command with several speeds), or with `line=True` as
/// the JSON line a results file holds.
#[pyfunction]
#[pyo3(signature = (variant, settings, robot=None, *, line=false))]
pub fn evaluate_variant<'py>(
    py: Python<'py>,
    variant: &Variant,
    settings: &Bound<'py, PyAny>,
    robot: Option<PyRef<'py, Robot>>,
    line: bool,
) -> PyResult<Bound<'py, PyAny>> {
    let settings: SearchSettings = serde_json::from_value(from_py(settings)?)
        .map_err(|e| value_error(format!("not a search's settings: {e}")))?;
    settings.validate().map_err(value_error)?;
    let robot = robot_or_default(robot)?;
    let (r, joints) = (&robot.robot, robot.joints);
    let result = py.detach(|| {
        evaluate_over(
            r,
            &joints,
            &variant.variant,
            &settings.commands(),
            settings.seed,
            &settings.evaluation,
        )
    });
    result_out(py, &result, line)
}
