//! The gait search's JavaScript face: the core's [`Search`] on the page's
//! thread (the optimizer and the bookkeeping), and the evaluation of one
//! variant that the page's Web Workers call. The same search as `quadctl
//! search` runs: the page only hands out variants and draws the results.

use quadcore::gait::Gait;
use quadcore::search::{
    EvaluationSettings, Search, SearchSettings, SearchSpace, Variant, VariantEvaluation,
    VariantResult,
};
use wasm_bindgen::prelude::*;

use super::{js_err, robot_of, to_js};

#[wasm_bindgen(js_name = GaitSearch)]
pub struct GaitSearchJs {
    search: Search,
}

#[wasm_bindgen(js_class = GaitSearch)]
impl GaitSearchJs {
    /// A search from the gait file `gait_json` at the command (vx, vy, wz)
    /// over `budget` variants, `population` a generation, seeded with
    /// `seed`; `cycle`, `duty` and `phase` say which timings may change
    /// (their bounds: `SearchSpace::around`); `quick` asks for short trials.
    #[wasm_bindgen(constructor)]
    #[allow(clippy::too_many_arguments)]
    pub fn new(
        gait_json: &str,
        vx: f64,
        vy: f64,
        wz: f64,
        budget: usize,
        population: usize,
        seed: u32,
        cycle: bool,
        duty: bool,
        phase: bool,
        quick: bool,
    ) -> Result<GaitSearchJs, JsValue> {
        let base = Gait::from_json(gait_json).map_err(|e| js_err(format!("gait: {e}")))?;
        let space = SearchSpace::around(base, cycle, duty, phase);
        let settings = SearchSettings {
            command: [vx, vy, wz],
            speeds: Vec::new(),
            budget,
            population,
            seed: u64::from(seed),
            evaluation: if quick {
                EvaluationSettings::quick()
            } else {
                EvaluationSettings::default()
            },
        };
        let search = Search::new(space, settings).map_err(js_err)?;
        Ok(GaitSearchJs { search })
    }

    /// The variants to evaluate now (`[{ id, generation, z, gait }]`, the
    /// gait a gait file object); empty once the budget is spent. Asking
    /// again before their results hands out the same ones.
    pub fn next_batch(&mut self) -> Result<JsValue, JsValue> {
        let batch = self.search.next_batch().map_err(js_err)?;
        to_js(&batch)
    }

    /// What a worker's `evaluate_search_variant` needs besides the variant.
    pub fn settings(&self) -> Result<JsValue, JsValue> {
        to_js(self.search.settings())
    }

    /// A variant's result, as `evaluate_search_variant` gave it; false
    /// for a second result of the same variant.
    pub fn report(&mut self, result: JsValue) -> Result<bool, JsValue> {
        let r: VariantResult = serde_wasm_bindgen::from_value(result)
            .map_err(|e| js_err(format!("not a variant's result: {e}")))?;
        self.search.report(r).map_err(js_err)
    }

    pub fn done(&self) -> usize {
        self.search.done()
    }

    pub fn budget(&self) -> usize {
        self.search.settings().budget
    }

    pub fn finished(&self) -> bool {
        self.search.finished()
    }

    /// Every result so far, best first (the search's ranking).
    pub fn ranking(&self) -> Result<JsValue, JsValue> {
        to_js(&self.search.ranking())
    }

    /// The ids of the Pareto front (cost of transport against push margin),
    /// by cost of transport.
    pub fn pareto_ids(&self) -> Vec<usize> {
        self.search.pareto_front().iter().map(|r| r.id).collect()
    }
}

/// One variant's evaluation (`next_batch`'s variant, with `settings` from
/// `GaitSearch.settings()`) for the robot of `urdf` (none: the default robot
/// on its own stance), run a slice at a time: the page's search worker
/// advances it and pauses between slices, so that the live view keeps its
/// frame rate. Deterministic, and the same however it is sliced: its result
/// is the one `quadctl search` gives the same variant.
#[wasm_bindgen(js_name = SearchEvaluation)]
pub struct SearchEvaluationJs {
    evaluation: VariantEvaluation,
}

#[wasm_bindgen(js_class = SearchEvaluation)]
impl SearchEvaluationJs {
    #[wasm_bindgen(constructor)]
    pub fn new(
        urdf: Option<String>,
        variant: JsValue,
        settings: JsValue,
    ) -> Result<SearchEvaluationJs, JsValue> {
        let (robot, stance) = robot_of(urdf.as_deref())?;
        let joints = robot.standing_joints(stance);
        let variant: Variant = serde_wasm_bindgen::from_value(variant)
            .map_err(|e| js_err(format!("not a search variant: {e}")))?;
        let settings: SearchSettings = serde_wasm_bindgen::from_value(settings)
            .map_err(|e| js_err(format!("not a search's settings: {e}")))?;
        settings.validate().map_err(js_err)?;
        let evaluation = VariantEvaluation::new(
            &robot,
            &joints,
            &variant,
            &settings.commands(),
            settings.seed,
            &settings.evaluation,
        );
        Ok(SearchEvaluationJs { evaluation })
    }

    /// Runs at most `ticks` control ticks; the `VariantResult` once done,
    /// else `undefined`.
    pub fn advance(&mut self, ticks: usize) -> Result<JsValue, JsValue> {
        match self.evaluation.advance(ticks) {
            Some(r) => to_js(&r),
            None => Ok(JsValue::UNDEFINED),
        }
    }
}
