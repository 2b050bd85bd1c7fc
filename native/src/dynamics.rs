//! `quadctl dynamics`: the model's numbers for states read as JSON lines, so
//! anyone can check them against another rigid-body library.

use std::io::{BufRead, Write};

use nalgebra::DVector;
use quadcore::model::config::{check_state, check_vector};
use quadcore::model::{aba, center_of_mass, crba, rnea, Data, FootKinematics, Quadruped};
use serde::Deserialize;
use serde_json::{json, Value};

use crate::robot_arg::load_robot;

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct StateLine {
    q: Vec<f64>,
    u: Vec<f64>,
    #[serde(default)]
    du: Option<Vec<f64>>,
}

pub fn usage() -> String {
    format!(
        "\
quadctl dynamics: the model's numbers for states read as JSON lines, to check them against
another rigid-body library.

USAGE:
    quadctl dynamics ROBOT < states.jsonl

ARGUMENTS:
{}
Each stdin line is {{\"q\": [19], \"u\": [18], \"du\": [18]}} (du optional, zero by default); each
gets one stdout line with M, h, tau, ddu, com, Jcom and per foot p, J, dJu (see the README). A
line that cannot be evaluated (bad JSON, wrong length, NaN or infinite numbers, a zero
quaternion, or numbers so large that a result overflows) gets {{\"error\": \"line N: ...\"}} and
the next lines are still evaluated.

EXIT STATUS:
    0  every line evaluated; 1  a line could not be evaluated (stderr names the first), or the robot
       could not be read
",
        crate::flags::line(
            "ROBOT",
            "a URDF file, or `default` (the embedded ANYmal-C-class robot)"
        ),
    )
}

pub fn run(args: &[String]) -> Result<(), String> {
    let [robot_arg] = args else {
        return Err(
            "dynamics: usage: quadctl dynamics ROBOT < states.jsonl (quadctl dynamics --help)"
                .into(),
        );
    };
    let (robot, _) = load_robot(robot_arg)?;
    let mut eval = Evaluator::new(&robot);
    let stdin = std::io::stdin();
    let stdout = std::io::stdout();
    let mut out = std::io::BufWriter::new(stdout.lock());
    let mut failures = 0usize;
    let mut first_failure = None;
    for (n, line) in stdin.lock().lines().enumerate() {
        let line = line.map_err(|e| format!("reading stdin: {e}"))?;
        if line.trim().is_empty() {
            continue;
        }
        let value = match eval.line(&line) {
            Ok(v) => v,
            Err(e) => {
                failures += 1;
                let e = format!("line {}: {e}", n + 1);
                first_failure.get_or_insert_with(|| e.clone());
                json!({ "error": e })
            }
        };
        writeln!(out, "{value}").map_err(|e| e.to_string())?;
    }
    out.flush().map_err(|e| e.to_string())?;
    if let Some(first) = first_failure {
        Err(format!(
            "{failures} line(s) could not be evaluated (the first: {first})"
        ))
    } else {
        Ok(())
    }
}

struct Evaluator<'a> {
    robot: &'a Quadruped,
    data: Data,
    feet: FootKinematics,
}

impl<'a> Evaluator<'a> {
    fn new(robot: &'a Quadruped) -> Self {
        Self {
            robot,
            data: Data::new(&robot.model),
            feet: FootKinematics::new(&robot.model),
        }
    }

    fn line(&mut self, line: &str) -> Result<Value, String> {
        let s: StateLine = serde_json::from_str(line).map_err(|e| format!("bad JSON: {e}"))?;
        let model = &self.robot.model;
        check_state(model, &s.q, Some(&s.u)).map_err(|e| e.to_string())?;
        let du = s.du.unwrap_or_else(|| vec![0.0; model.nv()]);
        check_vector(model, "du", &du).map_err(|e| e.to_string())?;
        // The quaternion is used normalized; say which one was used.
        let mut q = s.q.clone();
        let n = q[3..7].iter().map(|x| x * x).sum::<f64>().sqrt();
        q[3..7].iter_mut().for_each(|x| *x /= n);

        let m = crba(model, &mut self.data, &q).clone();
        let h = DVector::from_column_slice(quadcore::model::nonlinear_effects(
            model,
            &mut self.data,
            &q,
            &s.u,
        ));
        let tau = DVector::from_column_slice(rnea(model, &mut self.data, &q, &s.u, &du));
        let mut joint_tau = tau.clone();
        joint_tau.rows_mut(0, 6).fill(0.0);
        let ddu =
            DVector::from_column_slice(aba(model, &mut self.data, &q, &s.u, joint_tau.as_slice()));
        let com = center_of_mass(model, &mut self.data, &q);
        let jcom = self.data.com_jacobian.clone();
        self.feet.update(self.robot, &mut self.data, &q, &s.u);
        // JSON has no NaN nor infinity (serde writes `null`): a state whose
        // numbers overflow a result is refused, not answered with holes.
        let mut results: Vec<(&str, &[f64])> = vec![
            ("M", m.as_slice()),
            ("h", h.as_slice()),
            ("tau", tau.as_slice()),
            ("ddu", ddu.as_slice()),
            ("com", com.as_slice()),
            ("Jcom", jcom.as_slice()),
        ];
        for k in 0..self.robot.legs.len() {
            results.push(("a foot's p", self.feet.position[k].as_slice()));
            results.push(("a foot's J", self.feet.jacobian[k].as_slice()));
            results.push(("a foot's dJu", self.feet.bias[k].as_slice()));
        }
        if let Some((name, _)) = results
            .iter()
            .find(|(_, x)| x.iter().any(|v| !v.is_finite()))
        {
            let largest = [("q", &s.q), ("u", &s.u), ("du", &du)]
                .into_iter()
                .flat_map(|(n, x)| x.iter().map(move |v| (n, v.abs())))
                .fold(("q", 0.0), |a, b| if b.1 > a.1 { b } else { a });
            return Err(format!(
                "the result {name} is not finite: the state's numbers overflow the model's \
                 arithmetic (its largest, in {}, is {:e})",
                largest.0, largest.1
            ));
        }
        let feet: Vec<Value> = self
            .robot
            .legs
            .iter()
            .enumerate()
            .map(|(k, leg)| {
                json!({
                    "leg": leg.id.name(),
                    "p": vec3(&self.feet.position[k]),
                    "J": rows(&self.feet.jacobian[k]),
                    "dJu": vec3(&self.feet.bias[k]),
                })
            })
            .collect();
        Ok(json!({
            "M": rows(&m),
            "h": h.as_slice(),
            "tau": tau.as_slice(),
            "ddu": ddu.as_slice(),
            "com": vec3(&com),
            "Jcom": rows(&jcom),
            "feet": feet,
        }))
    }
}

fn vec3(v: &nalgebra::Vector3<f64>) -> [f64; 3] {
    [v.x, v.y, v.z]
}

fn rows(m: &nalgebra::DMatrix<f64>) -> Vec<Vec<f64>> {
    (0..m.nrows())
        .map(|r| m.row(r).iter().copied().collect())
        .collect()
}
