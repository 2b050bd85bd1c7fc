//! The speed check's JavaScript face ([`SpeedCheck`]).

use crate::speed_check::{CheckAxis, SpeedCheck, SpeedTrial};
use wasm_bindgen::prelude::*;

use super::{js_err, to_js};

/// A speed check as the page runs it: the commands to try (its worker
/// walks them), the trials as they come back, and what they say. The
/// verdicts, their thresholds and their words are [`SpeedCheck`]'s.
#[wasm_bindgen(js_name = SpeedCheck)]
pub struct SpeedCheckJs {
    check: SpeedCheck,
}

#[wasm_bindgen(js_class = SpeedCheck)]
impl SpeedCheckJs {
    /// A check of the gait `gait_name` along `axis` ("forward",
    /// "lateral", "yaw") up to `max`, the other axes at (vx, vy, wz).
    #[wasm_bindgen(constructor)]
    pub fn new(
        axis: &str,
        max: f64,
        vx: f64,
        vy: f64,
        wz: f64,
        gait_name: &str,
    ) -> Result<SpeedCheckJs, JsValue> {
        let axis = CheckAxis::from_name(axis).map_err(js_err)?;
        let check = SpeedCheck::new(axis, max, [vx, vy, wz], gait_name).map_err(js_err)?;
        Ok(SpeedCheckJs { check })
    }

    /// The commands to try, `[[vx, vy, wz], ...]`.
    pub fn commands(&self) -> Result<JsValue, JsValue> {
        to_js(&self.check.commands())
    }

    /// Seconds each trial walks.
    pub fn walk_s(&self) -> f64 {
        crate::speed_check::CHECK_WALK_S
    }

    /// The index of the axis checked in a command.
    pub fn axis_index(&self) -> usize {
        self.check.axis().index()
    }

    pub fn running(&self) -> bool {
        self.check.running()
    }

    /// A trial's result as `speed_trial` gave it.
    pub fn record(&mut self, trial: JsValue) -> Result<(), JsValue> {
        let trial: SpeedTrial = serde_wasm_bindgen::from_value(trial)
            .map_err(|e| js_err(format!("not a speed trial: {e}")))?;
        self.check.record(trial);
        Ok(())
    }

    /// The check is over: done, stopped or failed.
    pub fn finish(&mut self) {
        self.check.finish();
    }

    /// The check is over and its trials say nothing (the gait or the
    /// robot changed).
    pub fn discard(&mut self) {
        self.check.discard();
    }

    /// `{ running, head, summary, lines: [{ level, text }] }`, `level`
    /// "good", "warn" or "bad".
    pub fn report(&self) -> Result<JsValue, JsValue> {
        to_js(&self.check.report())
    }

    /// The trials recorded, as `speed_trial` gave them.
    pub fn trials(&self) -> Result<JsValue, JsValue> {
        to_js(&self.check.trials())
    }
}
