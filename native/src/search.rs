//! `quadctl search`: the gait search ([`quadcore::search`]) on every core of
//! this machine, its results appended to a JSON-lines file as they come, so
//! that a stopped search (Ctrl-C, a crash) resumes where it was.

use std::io::{BufRead, IsTerminal, Write};
use std::sync::atomic::Ordering;
use std::time::Instant;

use quadcore::search::{
    run_local, EvaluationSettings, Search, SearchSettings, SearchSpace, VariantResult,
};
use serde::{Deserialize, Serialize};

use crate::flags::{Range, Walk};

/// The first line of a results file: which search its results belong to.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
struct Header {
    format: String,
    version: u32,
    /// The robot as named on the command line, and its mass (kg), so that a
    /// file is not resumed for another robot under the same name.
    robot: String,
    robot_mass: f64,
    space: SearchSpace,
    settings: SearchSettings,
}

const FORMAT: &str = "quadcore-search";
const BUDGET: Range = Range::closed(1.0, 1_000_000.0, "variants");
const POPULATION: Range = Range::closed(2.0, 4096.0, "variants");
const THREADS: Range = Range::closed(1.0, 256.0, "threads");
const TOP: Range = Range::closed(0.0, 1_000_000.0, "rows");
const PHASE: Range = Range::above(0.0, 0.5, "of the cycle");
const WALK: Range = Range::above(0.0, 600.0, "s");
const PROBES: Range = Range::closed(0.0, 32.0, "steps");
const PUSH: Range = Range::closed(0.0, 5.0, "m/s");

pub fn usage() -> String {
    use crate::flags::line;
    format!(
        "\
quadctl search: which timing of a gait walks a robot at a command with the least energy. Variants of
the starting gait (cycle, each leg's duty, the phases of RF, LH and RH relative to LF) are proposed
by a seeded cross-entropy optimizer, filtered by the planner's verdict, and simulated in the closed
loop on noisy sensors with a lateral push; each is scored by its cost of transport (joint work over
weight times distance), its push margin (the largest lateral impulse survived, at three phases of
the cycle) and its CoP margin. Every variant's result is appended to --out as one JSON line (its
gait file included); the same command run again resumes from the file. Ctrl-C stops taking new
variants and keeps every one that finished. At the end: the ranking and the Pareto front (cost of
transport against push margin).

USAGE:
    quadctl search [--robot ROBOT] [--gait G | --link URL] [--vx V] [--vy V] [--wz W]
                   [--budget N] [--population P] [--seed S] [--threads T] [--out FILE.jsonl]
                   [--cycle LO,HI] [--duty LO,HI] [--phase R] [--quick] [--walk S] [--probes N]
                   [--speeds V1,V2,...] [--push V] [--no-noise] [--no-filter] [--top K]
                   [--best FILE] [--front DIR]

FLAGS:
{}{}{}{}{}{}{}{}{}{}{}{}{}{}{}{}{}{}{}{}
Without --cycle, --duty and --phase all three timings are free: the cycle within 0.6 to 1.5 times
the starting gait's, the duties within 0.2 of the starting gait's (in [0.05, 0.95]), the phases
0.15 of the cycle either way. Given any of them, only those are free.

EXIT STATUS:
    0  searched (or stopped by Ctrl-C, the results kept); 1  a flag was refused, the robot or gait
    could not be read, or the results file is another search's or could not be written
",
        crate::flags::robot_gait_command_help(),
        line("--budget N", &format!("variants in all, in {BUDGET} (default 64)")),
        line(
            "--population P",
            &format!("variants per generation, in {POPULATION} (default 8)")
        ),
        line(
            "--seed S",
            "seeds the optimizer and the sensor noise, a whole number in [0, 2^64) (default 1)"
        ),
        line(
            "--threads T",
            &format!("variants simulated at once, in {THREADS} (default: the CPUs)")
        ),
        line(
            "--out FILE",
            "the JSON-lines results file: created with a header line, or resumed when it holds \
             this search (the same robot, gait, command, bounds, seed and settings; the budget may differ)"
        ),
        line(
            "--speeds V1,V2,...",
            "score each variant at each of these forward speeds (m/s, with --vy and --wz): it walks \
             when it walks them all, its cost of transport is their mean, its push margin the least"
        ),
        line("--cycle LO,HI", "the cycle may change within [LO, HI] s"),
        line(
            "--duty LO,HI",
            "each leg's duty factor may change within [LO, HI], in [0.05, 0.95]"
        ),
        line(
            "--phase R",
            &format!("RF, LH and RH may move their touchdown by R, in {PHASE}")
        ),
        line(
            "--quick",
            "short trials: 4 s walks and one push probe per phase (a quick look, not a ranking)"
        ),
        line(
            "--walk S",
            &format!("seconds each variant walks, in {WALK} (default 9; the last 4 are measured)")
        ),
        line(
            "--probes N",
            &format!("bisection steps of the push margin per phase, in {PROBES} (default 4; 0 skips it)")
        ),
        line(
            "--push V",
            &format!("the trial's lateral push as a velocity change, in {PUSH} (default 0.2)")
        ),
        line(
            "--no-noise",
            "perfect sensors, the controller on the true state (default: noisy sensors and the state estimate)"
        ),
        line(
            "--no-filter",
            "simulate the variants the verdict calls infeasible too"
        ),
        line(
            "--top K",
            &format!("rows of the printed ranking, in {TOP} (default 10)")
        ),
        line("--best FILE", "write the best walking variant's gait file"),
        line(
            "--front DIR",
            "write each Pareto-front variant's gait file into DIR (created), as variant-ID.gait.json"
        ),
        line(
            "",
            "each JSON line's `gait` is a gait file too: the page and --gait load it"
        ),
    )
}

struct Args {
    walk: Walk,
    budget: usize,
    population: usize,
    seed: u64,
    threads: usize,
    out: Option<String>,
    cycle: Option<[f64; 2]>,
    duty: Option<[f64; 2]>,
    phase: Option<f64>,
    evaluation: EvaluationSettings,
    top: usize,
    best: Option<String>,
    front: Option<String>,
    speeds: Vec<f64>,
}

/// `LO,HI` as two finite numbers.
fn pair(flag: &str, text: &str) -> Result<[f64; 2], String> {
    let parts: Vec<&str> = text.split(',').map(str::trim).collect();
    let nums: Option<Vec<f64>> = parts.iter().map(|p| p.parse::<f64>().ok()).collect();
    match nums.as_deref() {
        Some([lo, hi]) if lo.is_finite() && hi.is_finite() => Ok([*lo, *hi]),
        _ => Err(format!(
            "search: {flag} takes LO,HI (two numbers), not '{text}'"
        )),
    }
}

/// `V1,V2,...`: forward speeds within the command's range.
fn speeds(text: &str) -> Result<Vec<f64>, String> {
    let (_, _, range) = crate::flags::COMMAND[0];
    let v: Vec<f64> = text
        .split(',')
        .map(|p| {
            p.trim()
                .parse::<f64>()
                .map_err(|_| format!("search: --speeds takes numbers, not '{p}'"))
        })
        .collect::<Result<_, _>>()?;
    if v.is_empty() || v.len() > 16 {
        return Err(format!(
            "search: --speeds takes 1 to 16 speeds, not {}",
            v.len()
        ));
    }
    for x in &v {
        range.check("search", "--speeds", *x)?;
    }
    Ok(v)
}

fn parse(args: &[String]) -> Result<Args, String> {
    let mut a = Args {
        walk: Walk::default(),
        budget: 64,
        population: 8,
        seed: 1,
        threads: std::thread::available_parallelism().map_or(1, |n| n.get()),
        out: None,
        cycle: None,
        duty: None,
        phase: None,
        evaluation: EvaluationSettings::default(),
        top: 10,
        best: None,
        front: None,
        speeds: Vec::new(),
    };
    let (mut walk_s, mut probes, mut push, mut quick) = (None, None, None, false);
    let (mut noise, mut filter) = (true, true);
    crate::flags::each("search", args, |f, flag| {
        if f.walk_flag(flag, &mut a.walk)? {
            return Ok(true);
        }
        match flag {
            "--budget" => a.budget = f.whole_in(BUDGET)? as usize,
            "--population" => a.population = f.whole_in(POPULATION)? as usize,
            "--seed" => a.seed = f.whole("a whole number in [0, 2^64)")?,
            "--threads" => a.threads = f.whole_in(THREADS)? as usize,
            "--out" => a.out = Some(f.value()?),
            "--cycle" => a.cycle = Some(pair(flag, &f.value()?)?),
            "--duty" => a.duty = Some(pair(flag, &f.value()?)?),
            "--phase" => a.phase = Some(f.number_in(PHASE)?),
            "--quick" => quick = true,
            "--walk" => walk_s = Some(f.number_in(WALK)?),
            "--probes" => probes = Some(f.whole_in(PROBES)? as usize),
            "--push" => push = Some(f.number_in(PUSH)?),
            "--no-noise" => noise = false,
            "--no-filter" => filter = false,
            "--top" => a.top = f.whole_in(TOP)? as usize,
            "--best" => a.best = Some(f.value()?),
            "--front" => a.front = Some(f.value()?),
            "--speeds" => a.speeds = speeds(&f.value()?)?,
            _ => return Ok(false),
        }
        Ok(true)
    })?;
    crate::flags::check_command("search", a.walk.v)?;
    a.threads = a.threads.min(THREADS.hi as usize);
    let e = &mut a.evaluation;
    if quick {
        *e = EvaluationSettings::quick();
    }
    if let Some(w) = walk_s {
        // The measured window stays the walk's last 4 s, or its second half.
        e.walk_s = w;
        e.measured_s = e.measured_s.min(0.5 * w);
        e.push_at = e.push_at.min(0.25 * w);
    }
    if let Some(p) = probes {
        e.margin_probes = p;
    }
    if let Some(p) = push {
        e.push_speed = p;
    }
    e.sensor_noise = noise;
    e.filter_by_verdict = filter;
    Ok(a)
}

/// The search space of the flags: the given timings free, or all three with
/// their defaults around the starting gait.
fn space_of(a: &Args, base: quadcore::gait::Gait) -> SearchSpace {
    if a.cycle.is_some() || a.duty.is_some() || a.phase.is_some() {
        return SearchSpace {
            base,
            cycle: a.cycle,
            duty: a.duty,
            phase: a.phase,
        };
    }
    SearchSpace::around(base, true, true, true)
}

/// Reads a results file: its header and its results. A line cut short by
/// a crash (the last one) is dropped; any other bad line is an error.
fn read_results(path: &str) -> Result<Option<(Header, Vec<VariantResult>)>, String> {
    let file = match std::fs::File::open(path) {
        Ok(f) => f,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(None),
        Err(e) => return Err(format!("search: cannot read '{path}': {e}")),
    };
    let lines: Vec<String> = std::io::BufReader::new(file)
        .lines()
        .collect::<Result<_, _>>()
        .map_err(|e| format!("search: reading '{path}': {e}"))?;
    let Some(first) = lines.first() else {
        return Ok(None);
    };
    let header: Header = serde_json::from_str(first).map_err(|e| {
        format!("search: '{path}' is not a search's results file (its first line: {e})")
    })?;
    if header.format != FORMAT || header.version != 1 {
        return Err(format!(
            "search: '{path}' is a {} version {} file, not {FORMAT} version 1",
            header.format, header.version
        ));
    }
    let mut results = Vec::new();
    let body: Vec<&String> = lines[1..].iter().filter(|l| !l.trim().is_empty()).collect();
    for (k, line) in body.iter().enumerate() {
        match serde_json::from_str::<VariantResult>(line) {
            Ok(r) => results.push(r),
            Err(_) if k + 1 == body.len() => {
                eprintln!(
                    "search: the last line of '{path}' is cut short; that variant runs again"
                );
            }
            Err(e) => return Err(format!("search: '{path}' line {}: {e}", k + 2)),
        }
    }
    Ok(Some((header, results)))
}

/// Minutes and seconds.
fn clock(s: f64) -> String {
    let s = s.max(0.0).round() as u64;
    format!("{}m{:02}s", s / 60, s % 60)
}

fn describe(r: &VariantResult) -> String {
    if !r.simulated {
        format!("infeasible ({})", r.reasons.join(","))
    } else if let Some(e) = &r.error {
        format!("error: {e}")
    } else if let Some(t) = r.fell_at {
        format!("fell at {t:.1} s")
    } else if !r.walks {
        format!(
            "missed the command (reached {:+.2} {:+.2} {:+.2})",
            r.reached[0], r.reached[1], r.reached[2]
        )
    } else {
        "walks".into()
    }
}

fn row(r: &VariantResult) -> String {
    let g = &r.gait;
    let duty: Vec<String> = (0..4).map(|l| format!("{:.2}", g.duty_factor(l))).collect();
    let td: Vec<String> = g
        .legs
        .iter()
        .map(|l| format!("{:.2}", l.touchdown))
        .collect();
    let opt = |x: Option<f64>, p: usize| x.map_or("-".to_string(), |x| format!("{x:.p$}"));
    format!(
        "{:5} {:3}  cycle {:.3} s  duty {}  touchdown {}  CoT {:>6}  push {:>5} N s  CoP {:>6} m  {}",
        r.id,
        r.generation,
        g.cycle,
        duty.join("/"),
        td.join("/"),
        opt(r.cost_of_transport, 3),
        opt(r.push_margin, 1),
        opt(r.cop_margin, 3),
        describe(r)
    )
}

pub fn run(args: &[String]) -> Result<(), String> {
    let a = parse(args)?;
    let (robot, is_default) = crate::robot_arg::load_robot(&a.walk.robot)?;
    let joints = crate::robot_arg::standing_joints(&robot, is_default);
    let base = a.walk.gait.load()?;
    let space = space_of(&a, base);
    let settings = SearchSettings {
        command: a.walk.v,
        speeds: a.speeds.clone(),
        budget: a.budget,
        population: a.population,
        seed: a.seed,
        evaluation: a.evaluation,
    };
    let mut search =
        Search::new(space.clone(), settings.clone()).map_err(|e| format!("search: {e}"))?;
    let header = Header {
        format: FORMAT.into(),
        version: 1,
        robot: a.walk.robot.clone(),
        robot_mass: robot.model.total_mass(),
        space,
        settings,
    };
    let mut out = None;
    if let Some(path) = &a.out {
        let resumed = read_results(path)?;
        let fresh = resumed.is_none();
        if let Some((theirs, results)) = resumed {
            // A larger (or smaller) budget goes on with the same search: the
            // proposals do not depend on it, and every known result is checked
            // against the variant proposed under its id.
            let mut same = theirs.clone();
            same.settings.budget = header.settings.budget;
            if same != header {
                return Err(format!(
                    "search: '{path}' holds another search (robot, gait, command, bounds, seed or \
                     settings differ): give another --out, or remove the file to start over"
                ));
            }
            eprintln!("search: resuming '{path}': {} variants done", results.len());
            search
                .resume_with(results)
                .map_err(|e| format!("search: {path}: {e}"))?;
        }
        let mut file = std::fs::OpenOptions::new()
            .create(true)
            .append(true)
            .open(path)
            .map_err(|e| format!("search: cannot write '{path}': {e}"))?;
        if fresh {
            let line = serde_json::to_string(&header).map_err(|e| e.to_string())?;
            writeln!(file, "{line}").map_err(|e| format!("search: writing '{path}': {e}"))?;
        }
        out = Some(file);
    }
    let stop = crate::link::stop_flag();
    let started = Instant::now();
    let tty = std::io::stderr().is_terminal();
    let mut io_error: Option<String> = None;
    let mut new_done = 0usize;
    let finished = run_local(&mut search, &robot, &joints, a.threads, &stop, |s, r| {
        new_done += 1;
        if let Some(f) = out.as_mut() {
            let line = serde_json::to_string(r).unwrap_or_default();
            // Written whole and flushed each time: a crash loses at most the
            // line being written.
            if let Err(e) = writeln!(f, "{line}").and_then(|_| f.flush()) {
                io_error.get_or_insert(format!("search: writing the results: {e}"));
            }
        }
        let done = s.done();
        let total = s.settings().budget;
        let eta = started.elapsed().as_secs_f64() / new_done as f64 * (total - done) as f64;
        let best = s
            .ranking()
            .first()
            .filter(|b| b.walks)
            .map_or("none walks yet".to_string(), |b| {
                format!("best CoT {:.3} (variant {})", b.objective, b.id)
            });
        let width = 30;
        let filled = width * done / total.max(1);
        let bar = format!("[{}{}]", "=".repeat(filled), " ".repeat(width - filled));
        let status = format!("{bar} {done}/{total} variants  {best}  ETA {}", clock(eta));
        if tty {
            eprint!("\r{status}\x1b[K");
        } else {
            eprintln!("{status}  | {}", row(r));
        }
    })
    .map_err(|e| format!("search: {e}"))?;
    if tty {
        eprintln!();
    }
    if let Some(e) = io_error {
        return Err(e);
    }
    let mut s = String::new();
    use std::fmt::Write as _;
    let wall = started.elapsed().as_secs_f64();
    if !finished && stop.load(Ordering::SeqCst) {
        let _ = writeln!(
            s,
            "stopped: {} of {} variants done{}",
            search.done(),
            a.budget,
            a.out.as_ref().map_or(String::new(), |p| format!(
                "; run the same command again to resume '{p}'"
            ))
        );
    }
    let _ = writeln!(
        s,
        "{} variants simulated in {} on {} threads ({:.2} variants/s)",
        new_done,
        clock(wall),
        a.threads,
        new_done as f64 / wall.max(1e-9)
    );
    let ranking = search.ranking();
    let walking = ranking.iter().filter(|r| r.walks).count();
    let _ = writeln!(
        s,
        "\nranking ({walking} of {} walk; best first; CoT = joint work / (m g distance)):",
        ranking.len()
    );
    for r in ranking.iter().take(a.top) {
        let _ = writeln!(s, "  {}", row(r));
    }
    let _ = writeln!(s, "\nPareto front (cost of transport against push margin):");
    for r in search.pareto_front() {
        let _ = writeln!(s, "  {}", row(r));
    }
    if let Some(start) = search.results().iter().find(|r| r.id == 0) {
        let _ = writeln!(s, "\nthe starting gait: {}", row(start));
    }
    if let Some(path) = &a.best {
        let best = ranking
            .iter()
            .find(|r| r.walks)
            .ok_or_else(|| format!("search: no variant walks; '{path}' not written"))?;
        std::fs::write(path, best.gait.to_json())
            .map_err(|e| format!("search: cannot write '{path}': {e}"))?;
        let _ = writeln!(s, "the best walking gait written to '{path}'");
    }
    if let Some(dir) = &a.front {
        std::fs::create_dir_all(dir).map_err(|e| format!("search: cannot create '{dir}': {e}"))?;
        let front = search.pareto_front();
        for r in &front {
            let path = std::path::Path::new(dir).join(format!("variant-{}.gait.json", r.id));
            std::fs::write(&path, r.gait.to_json())
                .map_err(|e| format!("search: cannot write '{}': {e}", path.display()))?;
        }
        let _ = writeln!(
            s,
            "the Pareto front's {} gait files written to '{dir}'",
            front.len()
        );
    }
    crate::write_stdout(&s)
}
