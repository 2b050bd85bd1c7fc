//! `quadctl agree`: how often the planner's feasibility verdict agrees with
//! the closed loop over a seeded set of gaits and commands
//! ([`quadcore::assess`]). Each case is planned once from standing (the
//! verdict) and walked once in the plant (the truth); the cases run on
//! several threads, and since every trial is deterministic the results do
//! not depend on how many.

use std::collections::BTreeMap;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::mpsc;
use std::time::Instant;

use quadcore::assess::{
    generate_cases, run_case, standing_joints, Agreement, Case, CaseResult, RobotChoice,
    TrialOutcome, TrialSettings,
};
use quadcore::model::default_robot::DEFAULT_ROBOT_URDF;
use quadcore::model::Quadruped;

use crate::flags::Range;

/// The robots `--robots` knows by name: their URDFs under the
/// example-robot-data robots folder. (That package ships ANYmal B and C
/// only in their `_simple_description` form.)
const NAMED_ROBOTS: [(&str, &str); 7] = [
    ("anymal_c", "anymal_c_simple_description/urdf/anymal.urdf"),
    ("anymal_b", "anymal_b_simple_description/robots/anymal.urdf"),
    ("go1", "go1_description/urdf/go1.urdf"),
    ("go2", "go2_description/urdf/go2.urdf"),
    ("a1", "a1_description/urdf/a1.urdf"),
    ("solo12", "solo_description/robots/solo12.urdf"),
    ("hyq", "hyq_description/robots/hyq_no_sensors.urdf"),
];

/// Where `make setup-python` puts the example-robot-data robots, relative to
/// the project root.
const VENV_ERD: &str =
    ".venv/lib/python3.11/site-packages/cmeel.prefix/share/example-robot-data/robots";

const CASES: Range = Range::closed(1.0, 100_000.0, "cases");
const THREADS: Range = Range::closed(1.0, 256.0, "threads");

pub fn usage() -> String {
    use crate::flags::line;
    format!(
        "\
quadctl agree: how often the planner's verdict (feasible or not) agrees with the closed loop,
over N seeded gaits and commands: each case is planned once from standing (the verdict) and
walked once in the plant (the truth). Deterministic: the results do not depend on --threads.

USAGE:
    quadctl agree [--cases N] [--seed S] [--threads T] [--robots default,anymal_c,go1] [--erd DIR]
                  [--jsonl FILE] [--point-mass-loop] [--only I,J,...]

FLAGS:
{}{}{}{}{}{}{}{}
EXIT STATUS:
    0  measured; 1  a flag was refused, a robot could not be read, or a case could not be written
",
        line("--cases N", &format!("how many cases, a whole number in {CASES} (default 210)")),
        line("--seed S", "the cases' seed, a whole number in [0, 2^64) (default 1)"),
        line(
            "--threads T",
            &format!("threads the trials run on, a whole number in {THREADS} (default: the CPUs)")
        ),
        line(
            "--robots LIST",
            &format!(
                "comma-separated: default, {} or a URDF path under --erd (default default,anymal_c,go1)",
                NAMED_ROBOTS.map(|(n, _)| n).join(", ")
            )
        ),
        line(
            "--erd DIR",
            "the example-robot-data robots folder (default $QUADCORE_ERD_ROBOTS, else .venv's)"
        ),
        line("--jsonl FILE", "every case's result as a JSON line"),
        line(
            "--point-mass-loop",
            "the point-mass loop and its verdict (LocomotionSettings::point_mass) instead of the body plan's"
        ),
        line(
            "--only I,J,...",
            "run only these of the --cases cases (their numbers, as printed): a case looked at again"
        ),
    )
}

struct Args {
    cases: usize,
    seed: u64,
    threads: usize,
    robots: Vec<String>,
    erd: Option<String>,
    jsonl: Option<String>,
    point_mass_loop: bool,
    only: Option<Vec<usize>>,
}

fn parse(args: &[String]) -> Result<Args, String> {
    let mut a = Args {
        cases: 210,
        seed: 1,
        threads: std::thread::available_parallelism().map_or(1, |n| n.get()),
        robots: vec!["default".into(), "anymal_c".into(), "go1".into()],
        erd: None,
        jsonl: None,
        point_mass_loop: false,
        only: None,
    };
    crate::flags::each("agree", args, |f, flag| {
        match flag {
            "--cases" => a.cases = f.whole_in(CASES)? as usize,
            "--seed" => a.seed = f.whole("a whole number in [0, 2^64)")?,
            "--threads" => a.threads = f.whole_in(THREADS)? as usize,
            "--robots" => {
                a.robots = f
                    .value()?
                    .split(',')
                    .map(|s| s.trim().to_string())
                    .filter(|s| !s.is_empty())
                    .collect()
            }
            "--erd" => a.erd = Some(f.value()?),
            "--jsonl" => a.jsonl = Some(f.value()?),
            "--point-mass-loop" => a.point_mass_loop = true,
            "--only" => {
                let v = f.value()?;
                let list: Result<Vec<usize>, _> =
                    v.split(',').map(|x| x.trim().parse::<usize>()).collect();
                a.only = Some(list.map_err(|_| {
                    format!("agree: --only takes case numbers separated by commas, not '{v}'")
                })?);
            }
            _ => return Ok(false),
        }
        Ok(true)
    })?;
    // The default is the machine's: held to the same range as a given one.
    a.threads = a.threads.min(THREADS.hi as usize);
    if a.robots.is_empty() {
        return Err("agree: --robots names no robot".into());
    }
    Ok(a)
}

/// A robot of the command line: its short name, what the cases call it, and
/// its URDF text.
struct RobotSource {
    name: String,
    choice: RobotChoice,
    urdf: String,
}

fn erd_root(arg: Option<&str>) -> PathBuf {
    match arg {
        Some(d) => PathBuf::from(d),
        None => std::env::var("QUADCORE_ERD_ROBOTS")
            .map(PathBuf::from)
            .unwrap_or_else(|_| PathBuf::from(VENV_ERD)),
    }
}

fn robot_sources(names: &[String], erd: &Path) -> Result<Vec<RobotSource>, String> {
    let mut out: Vec<RobotSource> = Vec::new();
    for name in names {
        if out.iter().any(|r| &r.name == name) {
            return Err(format!("agree: --robots names '{name}' twice"));
        }
        if name == "default" {
            out.push(RobotSource {
                name: name.clone(),
                choice: RobotChoice::Default,
                urdf: DEFAULT_ROBOT_URDF.to_string(),
            });
            continue;
        }
        let rel = match NAMED_ROBOTS.iter().find(|(n, _)| n == name) {
            Some((_, rel)) => rel.to_string(),
            // A path relative to the robots folder.
            None if name.ends_with(".urdf") => name.clone(),
            None => {
                let known: Vec<&str> = NAMED_ROBOTS.iter().map(|(n, _)| *n).collect();
                return Err(format!(
                    "agree: unknown robot '{name}': use default, {}, or a URDF path relative to \
                     the example-robot-data robots folder",
                    known.join(", ")
                ));
            }
        };
        if !erd.is_dir() {
            return Err(format!(
                "agree: the example-robot-data robots folder {} is missing: run `make setup-python` \
                 (or pass --erd DIR, or set QUADCORE_ERD_ROBOTS)",
                erd.display()
            ));
        }
        let path = erd.join(&rel);
        let urdf = std::fs::read_to_string(&path)
            .map_err(|e| format!("agree: robot '{name}': cannot read {}: {e}", path.display()))?;
        // Fail before any trial runs, not in a worker.
        Quadruped::from_urdf_str(&urdf)
            .map_err(|e| format!("agree: robot '{name}' ({}): {e}", path.display()))?;
        out.push(RobotSource {
            name: name.clone(),
            choice: RobotChoice::ExampleRobotData(rel),
            urdf,
        });
    }
    Ok(out)
}

/// The result of a case whose verdict or trial panicked: said infeasible,
/// not walked, the panic's message as the error.
fn panicked(case: &Case, panic: Box<dyn std::any::Any + Send>) -> CaseResult {
    let message = panic
        .downcast_ref::<&str>()
        .map(|s| s.to_string())
        .or_else(|| panic.downcast_ref::<String>().cloned())
        .unwrap_or_else(|| "unknown panic".into());
    CaseResult {
        case: case.clone(),
        said_feasible: false,
        reasons: vec!["error".into()],
        implied_feasible: false,
        outcome: TrialOutcome {
            walks: false,
            fell_at: None,
            reached: [0.0; 3],
            untracked: None,
            error: Some(format!("panicked: {message}")),
        },
    }
}

fn pct(x: f64) -> String {
    format!("{:.1} %", 100.0 * x)
}

fn case_line(r: &CaseResult, robot: &str) -> String {
    let c = &r.case;
    let g = &c.gait;
    let duty: Vec<String> = (0..4).map(|i| format!("{:.2}", g.duty_factor(i))).collect();
    let o = &r.outcome;
    const AXES: [&str; 3] = ["forward", "lateral", "yaw"];
    let did = if let Some(e) = &o.error {
        format!("error: {e}")
    } else if let Some(t) = o.fell_at {
        format!("fell at {t:.2} s")
    } else if o.walks {
        "walked".to_string()
    } else {
        format!("missed {}", o.untracked.map_or("the window", |i| AXES[i]))
    };
    format!(
        "{:4} {:9} {:16} cycle {:.2} s duty {}  cmd {:+.2} {:+.2} {:+.2}  said {:10} {:28}  {:22} reached {:+.2} {:+.2} {:+.2}  {}",
        c.index,
        robot,
        g.name,
        g.cycle,
        duty.join("/"),
        c.command[0],
        c.command[1],
        c.command[2],
        if r.said_feasible { "feasible" } else { "infeasible" },
        r.reasons.join(","),
        did,
        o.reached[0],
        o.reached[1],
        o.reached[2],
        if r.agrees() { "agree" } else { "DISAGREE" }
    )
}

fn group_line(label: &str, a: &Agreement) -> String {
    format!(
        "    {label:14} {:4} cases, walked {:>7}, said feasible {:>7}, agreement {:>7}, false feasible {:>7}, false infeasible {:>7}",
        a.cases,
        pct(a.walked_share),
        pct(a.said_feasible_share),
        pct(a.agreement),
        pct(a.false_feasible_share),
        pct(a.false_infeasible_share)
    )
}

fn summary(
    results: &[CaseResult],
    names: &BTreeMap<RobotChoice, String>,
    a: &Args,
    wall_s: f64,
) -> String {
    use std::fmt::Write;
    let g = Agreement::of(results);
    let of = |k: usize| format!("{k} of {}", g.cases);
    let mut s = String::new();
    let before = Agreement::of_verdict(results, |r| r.implied_feasible);
    let _ = writeln!(
        s,
        "\nthe verdict before there was one (a plan from standing succeeds and its ZMP leaves \
         the support by at most 0.01 m): agreement {}, false \"feasible\" {}, false \"infeasible\" {}",
        pct(before.agreement),
        pct(before.false_feasible_share),
        pct(before.false_infeasible_share)
    );
    let _ = writeln!(
        s,
        "agreement of the planner's verdict (quadctl plan's) with the closed loop, {} cases, seed {}:",
        g.cases, a.seed
    );
    let _ = writeln!(s, "  cases:{:40}{}", "", g.cases);
    for (label, count, share) in [
        ("walked in the closed loop:", g.walked, g.walked_share),
        ("said feasible:", g.said_feasible, g.said_feasible_share),
        ("verdict agreed with the loop:", g.agreed, g.agreement),
        (
            "false \"feasible\" (said feasible, fell/missed):",
            g.false_feasible,
            g.false_feasible_share,
        ),
        (
            "false \"infeasible\" (said infeasible, walked):",
            g.false_infeasible,
            g.false_infeasible_share,
        ),
    ] {
        let _ = writeln!(s, "  {label:46} {} ({})", of(count), pct(share));
    }
    let _ = writeln!(s, "  by robot:");
    for (robot, ag) in Agreement::by(results, |r| r.case.robot.clone()) {
        let _ = writeln!(s, "{}", group_line(&names[&robot], &ag));
    }
    let _ = writeln!(s, "  by gait family:");
    for (family, ag) in Agreement::by(results, |r| r.case.family().to_string()) {
        let _ = writeln!(s, "{}", group_line(&family, &ag));
    }
    let _ = writeln!(
        s,
        "  wall time: {wall_s:.1} s on {} threads",
        a.threads.min(results.len().max(1))
    );
    s
}

pub fn run(args: &[String]) -> Result<(), String> {
    let a = parse(args)?;
    let sources = robot_sources(&a.robots, &erd_root(a.erd.as_deref()))?;
    let names: BTreeMap<RobotChoice, String> = sources
        .iter()
        .map(|r| (r.choice.clone(), r.name.clone()))
        .collect();
    let choices: Vec<RobotChoice> = sources.iter().map(|r| r.choice.clone()).collect();
    let mut cases = generate_cases(a.seed, a.cases, &choices);
    if let Some(only) = &a.only {
        if let Some(i) = only.iter().find(|&&i| i >= cases.len()) {
            return Err(format!(
                "agree: --only names case {i}, beyond the {} cases",
                cases.len()
            ));
        }
        cases.retain(|c| only.contains(&c.index));
    }
    let mut jsonl = match &a.jsonl {
        Some(path) => Some(std::io::BufWriter::new(
            std::fs::File::create(path)
                .map_err(|e| format!("agree: cannot create '{path}': {e}"))?,
        )),
        None => None,
    };
    let settings = TrialSettings {
        track_body_plan: !a.point_mass_loop,
        ..TrialSettings::default()
    };
    let threads = a.threads.min(cases.len());
    let wall = Instant::now();
    let next = AtomicUsize::new(0);
    let (tx, rx) = mpsc::channel::<CaseResult>();
    let mut results: Vec<CaseResult> = Vec::with_capacity(cases.len());
    let mut io_error: Option<String> = None;
    std::thread::scope(|scope| {
        for _ in 0..threads {
            let tx = tx.clone();
            let (next, cases, sources, settings) = (&next, &cases, &sources, &settings);
            scope.spawn(move || {
                // This thread's own copy of each robot, parsed when first needed.
                let mut loaded: Vec<Option<(Quadruped, [f64; 12])>> =
                    sources.iter().map(|_| None).collect();
                loop {
                    let k = next.fetch_add(1, Ordering::Relaxed);
                    let Some(case) = cases.get(k) else { break };
                    let Some(i) = sources.iter().position(|r| r.choice == case.robot) else {
                        break;
                    };
                    let (robot, joints) = loaded[i].get_or_insert_with(|| {
                        // Checked to parse before the threads started.
                        let robot = Quadruped::from_urdf_str(&sources[i].urdf)
                            .expect("the robot parsed before");
                        let joints = standing_joints(&sources[i].choice, &robot);
                        (robot, joints)
                    });
                    // A case that panics (a bug, not a verdict) is reported
                    // as an error of that case rather than ending the run.
                    let result = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
                        run_case(case, robot, joints, settings)
                    }))
                    .unwrap_or_else(|panic| panicked(case, panic));
                    if tx.send(result).is_err() {
                        break;
                    }
                }
            });
        }
        drop(tx);
        // Print in case order as the results come in.
        let mut pending: BTreeMap<usize, CaseResult> = BTreeMap::new();
        for r in rx {
            pending.insert(r.case.index, r);
            while let Some(r) = cases
                .get(results.len())
                .and_then(|c| pending.remove(&c.index))
            {
                let line = case_line(&r, &names[&r.case.robot]);
                if let Err(e) = crate::write_stdout(&(line + "\n")) {
                    io_error.get_or_insert(e);
                }
                if let Some(w) = jsonl.as_mut() {
                    let mut v = serde_json::to_value(&r).unwrap_or_default();
                    v["robot_name"] = serde_json::json!(names[&r.case.robot]);
                    v["agree"] = serde_json::json!(r.agrees());
                    if let Err(e) = writeln!(w, "{v}") {
                        io_error.get_or_insert(format!("agree: writing the JSON lines: {e}"));
                    }
                }
                results.push(r);
            }
        }
    });
    if let Some(w) = jsonl.as_mut() {
        w.flush()
            .map_err(|e| format!("agree: writing the JSON lines: {e}"))?;
    }
    if let Some(e) = io_error {
        return Err(e);
    }
    if results.len() != cases.len() {
        return Err(format!(
            "agree: only {} of {} cases ran",
            results.len(),
            cases.len()
        ));
    }
    let wall_s = wall.elapsed().as_secs_f64();
    crate::write_stdout(&summary(&results, &names, &a, wall_s))
}
