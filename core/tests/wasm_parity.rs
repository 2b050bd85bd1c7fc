//! The same numbers natively and in wasm: every build evaluates the default
//! robot at fixed states and compares with `fixtures/parity.json`, which the
//! native build writes when `QUADCORE_BLESS=1` and otherwise checks, so a
//! wasm result equal to the fixture equals the native result.

#[cfg(target_arch = "wasm32")]
use wasm_bindgen_test::wasm_bindgen_test;

use quadcore::model::default_robot::default_robot;
use quadcore::model::{aba, center_of_mass, crba, nonlinear_effects, rnea, Data, FootKinematics};
use serde_json::{json, Value};

const FIXTURE: &str = include_str!("fixtures/parity.json");
const TOL: f64 = 1e-12;

/// Deterministic pseudo-random states (no RNG crate: the sequence must be identical everywhere).
fn states() -> Vec<(Vec<f64>, Vec<f64>, Vec<f64>)> {
    let mut seed: u64 = 0x9E37_79B9_7F4A_7C15;
    let mut next = move || {
        seed ^= seed << 13;
        seed ^= seed >> 7;
        seed ^= seed << 17;
        (seed >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
    };
    (0..6)
        .map(|_| {
            let mut q: Vec<f64> = (0..19).map(|_| next()).collect();
            let n = q[3..7].iter().map(|x| x * x).sum::<f64>().sqrt();
            q[3..7].iter_mut().for_each(|x| *x /= n);
            let u = (0..18).map(|_| 2.0 * next()).collect();
            let du = (0..18).map(|_| 3.0 * next()).collect();
            (q, u, du)
        })
        .collect()
}

fn evaluate() -> Value {
    let robot = default_robot();
    let model = &robot.model;
    let mut data = Data::new(model);
    let mut feet = FootKinematics::new(model);
    let mut out = Vec::new();
    for (q, u, du) in states() {
        let m: Vec<f64> = crba(model, &mut data, &q).iter().copied().collect();
        let h = nonlinear_effects(model, &mut data, &q, &u).to_vec();
        let tau = rnea(model, &mut data, &q, &u, &du).to_vec();
        let ddu = aba(model, &mut data, &q, &u, &tau).to_vec();
        let com = center_of_mass(model, &mut data, &q);
        feet.update(&robot, &mut data, &q, &u);
        let mut f: Vec<f64> = Vec::new();
        for k in 0..4 {
            f.extend(feet.position[k].iter());
            f.extend(feet.jacobian[k].iter());
            f.extend(feet.bias[k].iter());
        }
        out.push(json!({
            "q": q, "u": u, "du": du, "M": m, "h": h, "tau": tau, "ddu": ddu,
            "com": [com.x, com.y, com.z], "feet": f,
        }));
    }
    Value::Array(out)
}

fn max_rel(a: &Value, b: &Value) -> f64 {
    match (a, b) {
        (Value::Array(x), Value::Array(y)) => {
            assert_eq!(x.len(), y.len(), "length differs");
            x.iter()
                .zip(y)
                .map(|(p, q)| max_rel(p, q))
                .fold(0.0, f64::max)
        }
        (Value::Object(x), Value::Object(y)) => {
            x.iter().map(|(k, v)| max_rel(v, &y[k])).fold(0.0, f64::max)
        }
        (Value::Number(p), Value::Number(q)) => {
            let (p, q) = (
                p.as_f64().unwrap_or(f64::NAN),
                q.as_f64().unwrap_or(f64::NAN),
            );
            let d = (p - q).abs() / q.abs().max(1.0);
            if d.is_nan() {
                f64::INFINITY
            } else {
                d
            }
        }
        _ => f64::INFINITY,
    }
}

fn check(key: &str) {
    let fixture: Value = serde_json::from_str(FIXTURE).expect("fixture is JSON");
    let got = evaluate();
    let arr = got.as_array().expect("array");
    let want = fixture.as_array().expect("fixture array");
    assert_eq!(arr.len(), want.len());
    for (g, w) in arr.iter().zip(want) {
        let err = max_rel(&g[key], &w[key]);
        assert!(
            err <= TOL,
            "{key}: relative difference {err:e} from the native fixture"
        );
    }
}

#[cfg(not(target_arch = "wasm32"))]
#[test]
fn bless_or_check_fixture_states() {
    if std::env::var("QUADCORE_BLESS").as_deref() == Ok("1") {
        let path = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/fixtures/parity.json");
        let text = serde_json::to_string(&evaluate()).expect("serializable");
        std::fs::write(path, text).expect("fixture written");
        return;
    }
    check("M");
}

macro_rules! parity_test {
    ($name:ident, $key:literal) => {
        #[cfg_attr(target_arch = "wasm32", wasm_bindgen_test)]
        #[cfg_attr(not(target_arch = "wasm32"), test)]
        fn $name() {
            check($key);
        }
    };
}

parity_test!(states_match, "q");
parity_test!(mass_matrix_matches_native, "M");
parity_test!(nonlinear_effects_match_native, "h");
parity_test!(inverse_dynamics_matches_native, "tau");
parity_test!(forward_dynamics_matches_native, "ddu");
parity_test!(center_of_mass_matches_native, "com");
parity_test!(foot_kinematics_match_native, "feet");
