//! The gait search: its space of timings, its bookkeeping (resume, retried
//! results, results of another search), and its scores in the real plant.

use std::sync::atomic::AtomicBool;

use quadcore::control::ClosedLoop;
use quadcore::gait::{Gait, GaitPreset};
use quadcore::model::default_robot::{default_robot, DEFAULT_STANDING_JOINTS};
use quadcore::plan::motion::VelocityCommand;
use quadcore::search::{
    evaluate_over, evaluate_variant, pareto_front, rank, run_local, EvaluationSettings, Search,
    SearchSettings, SearchSpace, Variant, VariantEvaluation, VariantResult, DUTY_LIMITS,
    OBJECTIVE_INFEASIBLE,
};
use quadcore::sim::NoiseRng;

fn space(base: GaitPreset) -> SearchSpace {
    SearchSpace {
        base: Gait::preset(base),
        cycle: Some([0.3, 1.2]),
        duty: Some([0.3, 0.8]),
        phase: Some(0.25),
    }
}

fn settings(budget: usize, population: usize) -> SearchSettings {
    SearchSettings {
        command: [0.5, 0.0, 0.0],
        speeds: vec![],
        budget,
        population,
        seed: 5,
        evaluation: EvaluationSettings::quick(),
    }
}

#[test]
fn the_start_is_the_starting_gait_and_every_point_is_a_gait_within_the_bounds() {
    for p in [
        GaitPreset::Trot,
        GaitPreset::Pace,
        GaitPreset::Bound,
        GaitPreset::StaticWalk,
    ] {
        let s = space(p);
        s.validate().expect("valid");
        assert_eq!(s.dimension(), 8);
        let g = s.gait(&s.start()).expect("a gait");
        let base = Gait::preset(p);
        assert!((g.cycle - base.cycle).abs() < 1e-12, "{p:?}");
        for leg in 0..4 {
            let (a, b) = (g.legs[leg], base.legs[leg]);
            let d = |x: f64, y: f64| ((x - y + 0.5).rem_euclid(1.0) - 0.5).abs();
            assert!(d(a.touchdown, b.touchdown) < 1e-12, "{p:?} leg {leg}");
            assert!(d(a.liftoff, b.liftoff) < 1e-12, "{p:?} leg {leg}");
        }
    }
    let s = space(GaitPreset::Trot);
    let mut rng = NoiseRng::new(9);
    for _ in 0..200 {
        // Points outside the cube are clamped into it.
        let z: Vec<f64> = (0..8).map(|_| 1.4 * rng.uniform() - 0.2).collect();
        let g = s.gait(&z).expect("a gait");
        assert!((0.3..=1.2).contains(&g.cycle), "{}", g.cycle);
        for leg in 0..4 {
            let duty = g.stance_fraction(leg);
            assert!((0.3 - 1e-9..=0.8 + 1e-9).contains(&duty), "{duty}");
        }
        // LF keeps its touchdown; the others move at most 0.25 from theirs.
        assert_eq!(g.legs[0].touchdown, s.base.legs[0].touchdown);
        for leg in 1..4 {
            let d =
                (g.legs[leg].touchdown - s.base.legs[leg].touchdown + 0.5).rem_euclid(1.0) - 0.5;
            assert!(d.abs() <= 0.25 + 1e-12, "leg {leg} moved {d}");
        }
    }
}

#[test]
fn bad_bounds_are_refused_with_their_numbers() {
    let mut s = space(GaitPreset::Trot);
    s.cycle = Some([0.8, 0.4]);
    assert!(s.validate().unwrap_err().contains("0.8"));
    let mut s = space(GaitPreset::Trot);
    s.duty = Some([0.01, 0.5]);
    assert!(s
        .validate()
        .unwrap_err()
        .contains(&DUTY_LIMITS[0].to_string()));
    let mut s = space(GaitPreset::Trot);
    s.phase = Some(f64::NAN);
    assert!(s.validate().is_err());
    let s = SearchSpace {
        base: Gait::preset(GaitPreset::Trot),
        cycle: None,
        duty: None,
        phase: None,
    };
    assert!(s.validate().unwrap_err().contains("no timing"));
    assert!(Search::new(space(GaitPreset::Trot), settings(0, 4)).is_err());
    assert!(Search::new(space(GaitPreset::Trot), settings(4, 1)).is_err());
    let mut bad = settings(4, 2);
    bad.command[0] = f64::NAN;
    assert!(Search::new(space(GaitPreset::Trot), bad).is_err());
}

/// A result as an evaluation would give it, scored by a smooth function of
/// the point so that the bookkeeping is tested without the plant.
fn fake_result(v: &Variant) -> VariantResult {
    let objective: f64 = v.z.iter().map(|x| (x - 0.3).powi(2)).sum();
    VariantResult {
        id: v.id,
        generation: v.generation,
        gait: v.gait.clone(),
        feasible: true,
        reasons: vec![],
        simulated: true,
        walks: true,
        fell_at: None,
        reached: [0.5, 0.0, 0.0],
        error: None,
        cost_of_transport: Some(objective),
        mean_power: Some(1.0),
        push_margin: Some(v.z[0]),
        push_margins: vec![v.z[0]; 3],
        cop_margin: Some(0.01),
        objective,
        per_command: vec![],
    }
}

/// Runs a search to its end with [`fake_result`]; returns every result and
/// how many variants were handed out.
fn fake_run(search: &mut Search) -> (Vec<VariantResult>, usize) {
    let mut handed = 0;
    loop {
        let batch = search.next_batch().expect("a batch");
        if batch.is_empty() {
            break;
        }
        handed += batch.len();
        // Reported in reverse order, as remote tasks may finish.
        for v in batch.iter().rev() {
            assert!(search.report(fake_result(v)).expect("reported"));
        }
    }
    (search.results().to_vec(), handed)
}

#[test]
fn a_resumed_search_proposes_the_same_variants_and_skips_those_it_knows() {
    let mut whole = Search::new(space(GaitPreset::Trot), settings(22, 6)).expect("search");
    let (all, handed) = fake_run(&mut whole);
    assert_eq!((all.len(), handed), (22, 22));
    assert!(whole.finished());
    // The first variant is the starting gait.
    assert_eq!(
        all.iter().find(|r| r.id == 0).map(|r| &r.gait),
        Some(&Gait::preset(GaitPreset::Trot))
    );
    // The optimizer moved toward the bowl's bottom: the last generation's
    // mean objective is below the first's.
    let mean = |g: usize| {
        let v: Vec<f64> = all
            .iter()
            .filter(|r| r.generation == g)
            .map(|r| r.objective)
            .collect();
        v.iter().sum::<f64>() / v.len() as f64
    };
    assert!(mean(3) < mean(0), "{} vs {}", mean(3), mean(0));

    // Stopped after 9 results (a generation and a half), then resumed from them.
    let mut resumed = Search::new(space(GaitPreset::Trot), settings(22, 6)).expect("search");
    let mut first: Vec<VariantResult> = all.iter().filter(|r| r.id < 9).cloned().collect();
    first.reverse();
    resumed.resume_with(first).expect("resumed");
    let (again, handed) = fake_run(&mut resumed);
    assert_eq!(handed, 13, "only the unknown variants are handed out");
    let ids = |r: &[VariantResult]| {
        let mut v: Vec<usize> = r.iter().map(|r| r.id).collect();
        v.sort();
        v
    };
    assert_eq!(ids(&again), (0..22).collect::<Vec<_>>());
    let by_id = |r: &[VariantResult]| {
        let mut v = r.to_vec();
        v.sort_by_key(|r| r.id);
        v
    };
    assert_eq!(by_id(&again), by_id(&all));
    let names = |r: Vec<&VariantResult>| r.iter().map(|r| r.id).collect::<Vec<_>>();
    assert_eq!(names(resumed.ranking()), names(whole.ranking()));
}

#[test]
fn retried_and_foreign_results_do_not_count() {
    let mut search = Search::new(space(GaitPreset::Trot), settings(4, 2)).expect("search");
    let batch = search.next_batch().expect("batch");
    assert_eq!(batch.len(), 2);
    // Asking again before reporting hands out the same variants.
    assert_eq!(search.next_batch().expect("batch"), batch);
    assert!(search.report(fake_result(&batch[0])).expect("new"));
    assert!(!search.report(fake_result(&batch[0])).expect("a retry"));
    assert_eq!(search.done(), 1);
    // A result whose gait is not the proposed one is refused.
    let mut foreign = fake_result(&batch[1]);
    foreign.gait = Gait::preset(GaitPreset::Pace);
    let e = search.report(foreign).unwrap_err();
    assert!(e.0.contains("another search"), "{e}");
    let mut unknown = fake_result(&batch[1]);
    unknown.id = 3;
    assert!(search.report(unknown).is_err());
    // Resuming from another seed's results is refused when they are met.
    let mut other = settings(4, 2);
    other.seed = 6;
    let mut wrong = Search::new(space(GaitPreset::Trot), other).expect("search");
    let b = wrong.next_batch().expect("batch");
    let theirs = fake_result(&b[1]);
    let mut mine = Search::new(space(GaitPreset::Trot), settings(4, 2)).expect("search");
    mine.resume_with([theirs]).expect("taken");
    assert!(mine.next_batch().is_err());
}

#[test]
fn the_pareto_front_holds_exactly_the_undominated_walkers() {
    let base = Gait::preset(GaitPreset::Trot);
    let r = |id: usize, walks: bool, cot: f64, margin: f64| VariantResult {
        id,
        generation: 0,
        gait: base.clone(),
        feasible: true,
        reasons: vec![],
        simulated: true,
        walks,
        fell_at: None,
        reached: [0.0; 3],
        error: None,
        cost_of_transport: Some(cot),
        mean_power: None,
        push_margin: Some(margin),
        push_margins: vec![],
        cop_margin: None,
        objective: if walks { cot } else { 200.0 + cot },
        per_command: vec![],
    };
    let results = vec![
        r(0, true, 1.0, 10.0),
        r(1, true, 0.8, 5.0),
        r(2, true, 0.9, 4.0), // beaten by 1
        r(3, true, 1.2, 12.0),
        r(4, false, 0.1, 50.0), // does not walk
        r(5, true, 1.3, 12.0),  // beaten by 3
    ];
    let ids = |v: Vec<&VariantResult>| v.iter().map(|r| r.id).collect::<Vec<_>>();
    assert_eq!(ids(pareto_front(&results)), vec![1, 0, 3]);
    assert_eq!(ids(rank(&results)), vec![1, 2, 0, 3, 5, 4]);
}

#[test]
fn a_cloned_loop_walks_on_exactly_as_the_original() {
    let robot = default_robot();
    let j = DEFAULT_STANDING_JOINTS;
    let mut a =
        ClosedLoop::standing(&robot, &j, Gait::preset(GaitPreset::Trot), 0.0025).expect("loop");
    let cmd = VelocityCommand {
        v: nalgebra::Vector2::new(0.5, 0.0),
        omega_z: 0.0,
    };
    a.run_until(0.5, &VelocityCommand::default(), |_, _| {})
        .expect("stands");
    let m = a.measurement();
    a.control.walk(&m);
    a.run_until(2.0, &cmd, |_, _| {}).expect("walks");
    let mut b = a.clone();
    a.run_until(3.0, &cmd, |_, _| {}).expect("walks");
    b.run_until(3.0, &cmd, |_, _| {}).expect("walks");
    let (sa, sb) = (a.plant.state(), b.plant.state());
    assert_eq!(sa.q, sb.q);
    assert_eq!(sa.u, sb.u);
    assert_eq!(a.joint_work, b.joint_work);
    // And it is a copy: pushing one leaves the other alone.
    let mut c = a.clone();
    c.push(nalgebra::Vector3::new(0.0, 300.0, 0.0), 0.1);
    c.run_until(3.3, &cmd, |_, _| {}).expect("walks");
    a.run_until(3.3, &cmd, |_, _| {}).expect("walks");
    assert!(c.plant.state().u[1] - a.plant.state().u[1] > 0.1);
}

fn trot_variant() -> Variant {
    let s = space(GaitPreset::Trot);
    Variant {
        id: 0,
        generation: 0,
        z: s.start(),
        gait: s.gait(&s.start()).expect("gait"),
    }
}

#[test]
fn a_trot_walks_with_a_cost_of_transport_and_margins_and_the_same_score_twice() {
    let robot = default_robot();
    let j = DEFAULT_STANDING_JOINTS;
    let mut s = EvaluationSettings::quick();
    s.margin_probes = 3;
    let r = evaluate_variant(&robot, &j, &trot_variant(), [0.5, 0.0, 0.0], 1, &s);
    println!("{r:?}");
    assert!(r.feasible && r.simulated && r.walks, "{r:?}");
    let cot = r.cost_of_transport.expect("a cost of transport");
    // A walking robot's joints do work of the order of its weight times a
    // tenth to a few of the distance (ANYmal trots near 1).
    assert!((0.1..5.0).contains(&cot), "{cot}");
    assert_eq!(r.objective, cot);
    // Power over speed over weight is the same ratio, measured per time.
    let p = r.mean_power.expect("power");
    let m = robot.model.total_mass();
    assert!((p / (m * 9.81 * r.reached[0].hypot(r.reached[1])) / cot - 1.0).abs() < 0.15);
    // Three phases; each margin is a bisection point of [0, 1] m/s times the mass.
    assert_eq!(r.push_margins.len(), 3);
    for x in &r.push_margins {
        let steps = x / m / (1.0 / 8.0);
        assert!((steps - steps.round()).abs() < 1e-9 && *x <= m, "{x}");
    }
    assert!(
        r.push_margin.expect("margin") > 0.0,
        "the trot survives some push: {r:?}"
    );
    let cop = r.cop_margin.expect("cop margin");
    // Inside or on the support, never far outside: the CoP of pushing feet.
    assert!(cop > -0.01 && cop < 0.3, "{cop}");
    let again = evaluate_variant(&robot, &j, &trot_variant(), [0.5, 0.0, 0.0], 1, &s);
    assert_eq!(again, r);
    // Run a slice at a time, as the page's worker runs it, it is the same.
    let mut e = VariantEvaluation::new(&robot, &j, &trot_variant(), &[[0.5, 0.0, 0.0]], 1, &s);
    let mut slices = 1;
    let sliced = loop {
        if let Some(x) = e.advance(37) {
            break x;
        }
        slices += 1;
    };
    assert_eq!(sliced, r);
    // 1 s standing and 4 s walking at 400 Hz, then three phases of probes.
    assert!(slices > 2000 / 37, "{slices} slices");
    // Its file line reads back to the same result.
    let line = serde_json::to_string(&r).expect("json");
    let back: VariantResult = serde_json::from_str(&line).expect("reads back");
    assert_eq!(back, r);
}

#[test]
fn a_gait_the_verdict_rules_out_is_not_simulated() {
    let robot = default_robot();
    let j = DEFAULT_STANDING_JOINTS;
    // All four legs in the air 80 % of a 1 s cycle: no stance launches it.
    let g = Gait::new("leap", 1.0, [quadcore::gait::LegPhases::new(0.0, 0.2); 4]).expect("a gait");
    let v = Variant {
        id: 3,
        generation: 1,
        z: vec![0.5; 8],
        gait: g,
    };
    let s = EvaluationSettings::quick();
    let r = evaluate_variant(&robot, &j, &v, [0.2, 0.0, 0.0], 1, &s);
    assert!(!r.feasible && !r.simulated && !r.walks, "{r:?}");
    assert!(!r.reasons.is_empty());
    assert_eq!(r.objective, OBJECTIVE_INFEASIBLE);
    // Unfiltered, it is simulated and falls (or fails to track).
    let s = EvaluationSettings {
        filter_by_verdict: false,
        ..s
    };
    let r = evaluate_variant(&robot, &j, &v, [0.2, 0.0, 0.0], 1, &s);
    assert!(r.simulated && !r.walks, "{r:?}");
    assert!(r.objective > 100.0 && r.objective < OBJECTIVE_INFEASIBLE);
}

#[test]
fn a_search_on_two_threads_equals_one_on_one_and_a_stop_keeps_what_finished() {
    let robot = default_robot();
    let j = DEFAULT_STANDING_JOINTS;
    let space = SearchSpace {
        base: Gait::preset(GaitPreset::Trot),
        cycle: Some([0.6, 0.9]),
        duty: None,
        phase: None,
    };
    let mut set = settings(4, 2);
    set.evaluation.margin_probes = 0;
    let never = AtomicBool::new(false);
    let run = |threads: usize| {
        let mut s = Search::new(space.clone(), set.clone()).expect("search");
        let mut seen = 0;
        let finished =
            run_local(&mut s, &robot, &j, threads, &never, |_, _| seen += 1).expect("ran");
        assert!(finished && seen == 4);
        let mut r = s.results().to_vec();
        r.sort_by_key(|r| r.id);
        r
    };
    let one = run(1);
    let two = run(2);
    assert_eq!(one, two);
    assert!(one.iter().any(|r| r.walks), "{one:?}");
    // A stop set before the start evaluates nothing and reports nothing.
    let stop = AtomicBool::new(true);
    let mut s = Search::new(space.clone(), set.clone()).expect("search");
    let finished = run_local(&mut s, &robot, &j, 2, &stop, |_, _| {}).expect("ran");
    assert!(!finished && s.done() == 0);
}

/// Over a range of speeds a variant walks when it walks each; its cost of
/// transport is their mean and its margin the least. It stops at the first
/// speed it does not walk, and takes that speed's objective.
#[test]
fn over_a_range_of_speeds_a_variant_must_walk_each() {
    let robot = default_robot();
    let j = DEFAULT_STANDING_JOINTS;
    // No trial push: its sideways drift, in a quick trial's short window,
    // would decide the slower speed.
    let s = EvaluationSettings {
        margin_probes: 1,
        push_speed: 0.0,
        ..EvaluationSettings::quick()
    };
    let v = trot_variant();
    let at = |vx: f64| evaluate_variant(&robot, &j, &v, [vx, 0.0, 0.0], 1, &s);
    let (slow, mid) = (at(0.3), at(0.5));
    assert!(slow.walks && mid.walks, "{slow:?} {mid:?}");
    let both = evaluate_over(&robot, &j, &v, &[[0.3, 0.0, 0.0], [0.5, 0.0, 0.0]], 1, &s);
    assert!(both.walks && both.per_command.len() == 2, "{both:?}");
    let mean = |a: Option<f64>, b: Option<f64>| 0.5 * (a.expect("a") + b.expect("b"));
    assert!(
        (both.cost_of_transport.expect("cot")
            - mean(slow.cost_of_transport, mid.cost_of_transport))
        .abs()
            < 1e-12
    );
    assert_eq!(both.objective, 0.5 * (slow.objective + mid.objective));
    assert_eq!(
        both.push_margin,
        slow.push_margin.zip(mid.push_margin).map(|(a, b)| a.min(b))
    );
    // The trot slowed to a 1.2 s cycle does not walk 1.3 m/s (its 0.78 m
    // stride is beyond the legs, which reach about 0.7 m along it): the
    // range fails there, with that speed's objective; tried first, the
    // slower speeds are not tried at all.
    let mut slow_cycle = v.clone();
    slow_cycle.gait.cycle = 1.2;
    let v = &slow_cycle;
    let at = |vx: f64| evaluate_variant(&robot, &j, v, [vx, 0.0, 0.0], 1, &s);
    assert!(at(0.5).walks);
    let fast = at(1.3);
    assert!(!fast.walks, "{fast:?}");
    let up = evaluate_over(&robot, &j, v, &[[0.5, 0.0, 0.0], [1.3, 0.0, 0.0]], 1, &s);
    assert!(
        !up.walks && up.per_command.len() == 2 && up.objective == fast.objective,
        "{up:?}"
    );
    let down = evaluate_over(&robot, &j, v, &[[1.3, 0.0, 0.0], [0.5, 0.0, 0.0]], 1, &s);
    assert!(!down.walks && down.per_command.len() == 1, "{down:?}");
    // One command is evaluate_variant itself.
    assert_eq!(
        evaluate_over(&robot, &j, &trot_variant(), &[[0.5, 0.0, 0.0]], 1, &s),
        mid
    );
}
