//! Why a run (`sim`, `bridge`) ended before its time: the rule that stopped
//! it, the value that broke it, the bound and when, said the same way on
//! stderr and in the summary's `stop`.

pub struct Stop {
    /// The rule's name in the summary (`base_height`, `tilt`, `state_timeout`, ...).
    pub rule: &'static str,
    /// The measured value and the bound it crossed, where the rule has them.
    pub value: Option<f64>,
    pub bound: Option<f64>,
    pub unit: &'static str,
    /// Seconds from the start of the run (the stand included).
    pub time: f64,
    /// In words, the time, value and bound included.
    pub message: String,
}

impl Stop {
    /// A rule without a value to report (an error, a state).
    pub fn plain(rule: &'static str, time: f64, message: String) -> Self {
        Self {
            rule,
            value: None,
            bound: None,
            unit: "",
            time,
            message,
        }
    }

    /// A rule whose `value` crossed `bound`.
    pub fn crossed(
        rule: &'static str,
        value: f64,
        bound: f64,
        unit: &'static str,
        time: f64,
        message: String,
    ) -> Self {
        Self {
            rule,
            value: Some(value),
            bound: Some(bound),
            unit,
            time,
            message,
        }
    }

    pub fn json(&self) -> serde_json::Value {
        serde_json::json!({
            "rule": self.rule,
            "value": self.value,
            "bound": self.bound,
            "unit": self.unit,
            "time": self.time,
            "message": self.message,
        })
    }
}
