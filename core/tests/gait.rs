//! Gait patterns, contact schedules, support polygons and support sequences (docs/ALGORITHMS.md
//! section 2).

use nalgebra::Vector2;
use quadcore::gait::{
    ContactSchedule, EventKind, Gait, GaitError, GaitPreset, LegPhases, PolygonOptions,
    SupportKind, SupportPolygon, SupportSequence, DEFAULT_MIN_SEGMENT,
};

const LF: usize = 0;
const RF: usize = 1;
const LH: usize = 2;
const RH: usize = 3;

/// A gait of `cycle` seconds whose legs touch down and lift off at the
/// phases `phases` (LF, RF, LH, RH), not validated.
fn gait(name: &str, cycle: f64, phases: [(f64, f64); 4]) -> Gait {
    Gait {
        name: name.into(),
        cycle,
        legs: phases.map(|(touchdown, liftoff)| LegPhases::new(touchdown, liftoff)),
    }
}

fn v(x: f64, y: f64) -> Vector2<f64> {
    Vector2::new(x, y)
}

#[path = "support/rng.rs"]
mod rng;
use rng::SplitMix64 as Rng;

// ---------------------------------------------------------------------------------------------
// Patterns and presets

#[test]
fn every_preset_validates_and_is_named() {
    for p in GaitPreset::ALL {
        let g = Gait::preset(p);
        g.validate()
            .unwrap_or_else(|e| panic!("{} invalid: {e}", p.name()));
        assert_eq!(g.name, p.name());
        assert_eq!(GaitPreset::from_name(p.name()), Ok(p));
        assert_eq!(p.name().parse::<GaitPreset>(), Ok(p));
        for leg in 0..4 {
            let d = g.duty_factor(leg);
            assert!(d > 0.0 && d < 1.0, "{} leg {leg} duty {d}", p.name());
        }
    }
    let e = GaitPreset::from_name("moonwalk").expect_err("unknown");
    let msg = e.to_string();
    assert!(
        msg.contains("moonwalk") && msg.contains("flying_trot"),
        "{msg}"
    );
}

#[test]
fn published_timings() {
    let cases = [
        (GaitPreset::Trot, 0.8, 0.5),
        (GaitPreset::FlyingTrot, 0.69, 0.65),
        (GaitPreset::Pace, 0.95, 0.4),
        (GaitPreset::Pronk, 0.5, 0.4),
        (GaitPreset::Bound, 0.4, 0.6),
    ];
    for (p, cycle, swing) in cases {
        let g = Gait::preset(p);
        assert_eq!(g.cycle, cycle, "{}", p.name());
        for leg in 0..4 {
            assert!(
                (1.0 - g.duty_factor(leg) - swing).abs() < 1e-12,
                "{} leg {leg}",
                p.name()
            );
        }
    }
    let walk = Gait::preset(GaitPreset::StaticWalk);
    assert_eq!(walk.cycle, 1.0);
    for leg in 0..4 {
        assert!(walk.duty_factor(leg) >= 0.75);
    }
    let gallop = Gait::preset(GaitPreset::Gallop);
    assert!(gallop.cycle > 0.2 && gallop.cycle < 1.0);
}

/// Asserts `in_stance(a, p) == in_stance(b, p + shift)` over many phases.
fn assert_related(g: &Gait, a: usize, b: usize, shift: f64) {
    for i in 0..1000 {
        let p = (i as f64 + 0.5) / 1000.0;
        assert_eq!(
            g.in_stance(a, p),
            g.in_stance(b, p + shift),
            "{}: legs {a}, {b}, shift {shift}, phase {p}",
            g.name
        );
    }
}

#[test]
fn pairs_in_phase_and_antiphase() {
    // (leg, leg, phase lag) of each preset's pairs.
    for (preset, pairs) in [
        (
            GaitPreset::Trot,
            [(LF, RH, 0.0), (RF, LH, 0.0), (LF, RF, 0.5)],
        ),
        (
            GaitPreset::FlyingTrot,
            [(LF, RH, 0.0), (RF, LH, 0.0), (LF, RF, 0.5)],
        ),
        (
            GaitPreset::Pace,
            [(LF, LH, 0.0), (RF, RH, 0.0), (LF, RF, 0.5)],
        ),
        (
            GaitPreset::Bound,
            [(LF, RF, 0.0), (LH, RH, 0.0), (LF, LH, 0.5)],
        ),
    ] {
        let g = Gait::preset(preset);
        for (a, b, lag) in pairs {
            assert_related(&g, a, b, lag);
        }
    }
    let trot = Gait::preset(GaitPreset::Trot);
    let pronk = Gait::preset(GaitPreset::Pronk);
    for leg in 1..4 {
        assert_related(&pronk, LF, leg, 0.0);
    }
    // Trot diagonals are not in phase with the other diagonal at any sampled phase.
    for i in 0..100 {
        let p = (i as f64 + 0.5) / 100.0;
        assert_ne!(trot.in_stance(LF, p), trot.in_stance(RF, p));
    }
}

#[test]
fn flight_phases() {
    for p in [
        GaitPreset::FlyingTrot,
        GaitPreset::Pronk,
        GaitPreset::Bound,
        GaitPreset::Gallop,
    ] {
        let g = Gait::preset(p);
        assert!(g.has_flight_phase(), "{} must have flight", p.name());
        // And a sampled phase really has no foot down.
        assert!(
            (0..1000).any(|i| g.stance_count((i as f64 + 0.5) / 1000.0) == 0),
            "{}",
            p.name()
        );
    }
    for p in [GaitPreset::StaticWalk, GaitPreset::Trot, GaitPreset::Pace] {
        let g = Gait::preset(p);
        assert!(!g.has_flight_phase(), "{} has no flight", p.name());
    }
    // Flying trot: duty < 0.5 for every leg.
    let ft = Gait::preset(GaitPreset::FlyingTrot);
    assert!((0..4).all(|l| ft.duty_factor(l) < 0.5));
    // Pronk: all four legs touch down and lift off together.
    let pronk = Gait::preset(GaitPreset::Pronk);
    assert!(pronk.legs.iter().all(|l| *l == pronk.legs[0]));
}

#[test]
fn static_walk_keeps_three_feet_down() {
    let g = Gait::preset(GaitPreset::StaticWalk);
    for i in 0..10_000 {
        let p = i as f64 / 10_000.0;
        assert!(g.stance_count(p) >= 3, "phase {p}");
    }
    // One leg at a time, in the order LH, LF, RH, RF.
    let mut order: Vec<(f64, usize)> = (0..4).map(|l| (g.legs[l].liftoff, l)).collect();
    order.sort_by(|a, b| a.0.total_cmp(&b.0));
    let legs: Vec<usize> = order.iter().map(|x| x.1).collect();
    assert_eq!(legs, vec![LH, LF, RH, RF]);
    for start in [0.0, 0.37, 0.99] {
        let s = ContactSchedule::new(&g, start, 3.0 * g.cycle, DEFAULT_MIN_SEGMENT).expect("ok");
        for seg in s.segments() {
            assert!(seg.stance_count() >= 3);
        }
    }
}

#[test]
fn stance_and_swing_progress() {
    let g = Gait::preset(GaitPreset::Pace);
    // RF stance [0.5, 0.1): phase 0.8 is 3/6 of the way through.
    assert!((g.stance_phase(RF, 0.8).expect("stance") - 0.5).abs() < 1e-12);
    // RF swing [0.1, 0.5): phase 0.3 is half-way.
    assert!((g.swing_phase(RF, 0.3).expect("swing") - 0.5).abs() < 1e-12);
    for i in 0..1000 {
        let p = i as f64 / 1000.0;
        for leg in 0..4 {
            assert_ne!(
                g.stance_phase(leg, p).is_some(),
                g.swing_phase(leg, p).is_some()
            );
            assert_eq!(g.stance_phase(leg, p).is_some(), g.in_stance(leg, p));
        }
    }
}

#[test]
fn validation_errors_name_the_problem() {
    let base = Gait::preset(GaitPreset::Trot);
    let mut g = base.clone();
    for c in [0.0, -0.5, f64::NAN, f64::INFINITY, 11.0] {
        g.cycle = c;
        assert!(
            matches!(g.validate(), Err(GaitError::InvalidCycle { .. })),
            "{c}"
        );
    }
    let mut g = base.clone();
    g.legs[RH].touchdown = 1.2;
    let e = g.validate().expect_err("phase 1.2");
    assert!(
        e.to_string().contains("RH") && e.to_string().contains("1.2"),
        "{e}"
    );
    let mut g = base.clone();
    g.legs[LF].liftoff = f64::NAN;
    let e = g.validate().expect_err("NaN");
    assert!(matches!(
        e,
        GaitError::InvalidPhase {
            leg: "LF",
            which: "liftoff",
            ..
        }
    ));
    let mut g = base.clone();
    g.legs[LH].touchdown = -0.1;
    assert!(matches!(
        g.validate(),
        Err(GaitError::InvalidPhase { leg: "LH", .. })
    ));
    let mut g = base;
    g.legs[RF] = LegPhases::new(0.3, 0.3 + 1e-12);
    assert_eq!(g.validate(), Err(GaitError::ZeroStance { leg: "RF" }));
}

// ---------------------------------------------------------------------------------------------
// Contact schedule

/// Checks every invariant of a schedule against its gait; `check_midpoints` also compares the
/// stance sets with `Gait::in_stance` at segment midpoints.
fn check_schedule(g: &Gait, s: &ContactSchedule, check_midpoints: bool) {
    let segs = s.segments();
    let h = s.horizon();
    assert!(!segs.is_empty());
    assert_eq!(segs[0].start, 0.0);
    for w in segs.windows(2) {
        assert!((w[0].end() - w[1].start).abs() < 1e-12, "gap or overlap");
        assert!(w[0].duration > 0.0);
        assert_ne!(w[0].stance, w[1].stance, "neighbours with equal stance");
    }
    let last = segs[segs.len() - 1];
    assert!(
        (last.end() - h).abs() < 1e-12 * h.max(1.0),
        "does not end at horizon"
    );
    if segs.len() > 1 {
        for seg in segs {
            assert!(
                seg.duration >= s.min_segment() - 1e-12,
                "segment {} s shorter than {}",
                seg.duration,
                s.min_segment()
            );
        }
    }
    let total: f64 = segs.iter().map(|x| x.duration).sum();
    assert!((total - h).abs() < 1e-9);
    if check_midpoints {
        for (k, seg) in segs.iter().enumerate() {
            let t = seg.start + 0.5 * seg.duration;
            let phase = s.start_phase() + t / g.cycle;
            for leg in 0..4 {
                assert_eq!(
                    seg.stance[leg],
                    g.in_stance(leg, phase),
                    "{}: segment {k} leg {leg} at t = {t}",
                    g.name
                );
            }
            assert_eq!(s.stance_at(t), Some(seg.stance));
            assert_eq!(s.is_flight(k), seg.stance.iter().all(|x| !x));
        }
    }
    // Events: sorted, inside the horizon, on segment boundaries, alternating per leg and
    // consistent with the segments' stance sets.
    let ev = s.events();
    for w in ev.windows(2) {
        assert!(w[0].time <= w[1].time);
    }
    for e in ev {
        assert!(e.time >= 0.0 && e.time < h);
        let k = segs
            .iter()
            .position(|x| x.start == e.time)
            .expect("event on a boundary");
        assert_eq!(segs[k].stance[e.leg], e.kind == EventKind::Touchdown);
        if k > 0 {
            assert_eq!(segs[k - 1].stance[e.leg], e.kind == EventKind::Liftoff);
        }
    }
    for leg in 0..4 {
        let kinds: Vec<EventKind> = ev.iter().filter(|e| e.leg == leg).map(|e| e.kind).collect();
        for w in kinds.windows(2) {
            assert_ne!(w[0], w[1], "leg {leg} events do not alternate");
        }
        let td: Vec<f64> = ev
            .iter()
            .filter(|e| e.leg == leg && e.kind == EventKind::Touchdown)
            .map(|e| e.time)
            .collect();
        assert_eq!(s.touchdown_times(leg), td.as_slice());
        assert_eq!(s.touchdowns_needed(leg), td.len());
    }
    assert_eq!(s.stance_at(-1e-9), None);
    assert_eq!(s.stance_at(h), None);
    assert_eq!(s.stance_at(f64::NAN), None);
}

#[test]
fn schedules_of_every_preset_cover_the_horizon() {
    for p in GaitPreset::ALL {
        let g = Gait::preset(p);
        for start in [0.0, 0.37, 0.99, 0.5, 0.123_456_789, 0.999_999] {
            let s = ContactSchedule::one_cycle(&g, start).expect("schedule");
            assert_eq!(s.horizon(), g.cycle);
            check_schedule(&g, &s, true);
            let s = ContactSchedule::new(&g, start, 2.5 * g.cycle, DEFAULT_MIN_SEGMENT)
                .expect("schedule");
            check_schedule(&g, &s, true);
            let s = ContactSchedule::new(&g, start, 1.7 * g.cycle, 0.0).expect("schedule");
            check_schedule(&g, &s, true);
        }
    }
}

#[test]
fn schedule_counts_events_per_cycle() {
    // Over one cycle from a phase with no event, every leg has exactly one touchdown and one
    // liftoff.
    for p in GaitPreset::ALL {
        let g = Gait::preset(p);
        let s = ContactSchedule::new(&g, 0.37, g.cycle, 0.0).expect("schedule");
        assert_eq!(s.events().len(), 8, "{}", p.name());
        for leg in 0..4 {
            assert_eq!(s.touchdowns_needed(leg), 1);
        }
    }
}

#[test]
fn wrap_around_start_phase() {
    let g = Gait::preset(GaitPreset::Trot);
    // Start at 0.99: LF (stance [0, 0.5)) is in swing, touches down 0.01 cycle = 8 ms later.
    let raw = ContactSchedule::new(&g, 0.99, g.cycle, 0.0).expect("ok");
    assert_eq!(raw.segments()[0].stance, [false, true, true, false]);
    assert!((raw.segments()[1].start - 0.008).abs() < 1e-12);
    // With the default 20 ms minimum the 8 ms first segment is absorbed: the switch happens
    // at t = 0.
    let s = ContactSchedule::one_cycle(&g, 0.99).expect("ok");
    assert_eq!(s.segments()[0].stance, [true, false, false, true]);
    assert_eq!(s.touchdown_times(LF), &[0.0]);
    assert!((s.segments()[1].start - 0.408).abs() < 1e-12);
    assert_eq!(s.segments().len(), 2);
    // Start at 0.01 with a horizon of one cycle: the switch back at phase 0 comes 8 ms before
    // the horizon end, so it is dropped.
    let s = ContactSchedule::one_cycle(&g, 0.01).expect("ok");
    assert_eq!(s.segments().len(), 2);
    assert_eq!(s.segments()[0].stance, [true, false, false, true]);
    assert_eq!(s.touchdowns_needed(LF), 0);
    let raw = ContactSchedule::new(&g, 0.01, g.cycle, 0.0).expect("ok");
    assert_eq!(raw.segments().len(), 3);
    assert_eq!(raw.touchdowns_needed(LF), 1);
    // Negative and large start phases wrap.
    let a = ContactSchedule::one_cycle(&g, 0.37).expect("ok");
    let b = ContactSchedule::one_cycle(&g, -0.63).expect("ok");
    let c = ContactSchedule::one_cycle(&g, 3.37).expect("ok");
    assert_eq!(a.segments().len(), b.segments().len());
    for ((x, y), z) in a.segments().iter().zip(b.segments()).zip(c.segments()) {
        assert_eq!(x.stance, y.stance);
        assert_eq!(x.stance, z.stance);
        assert!((x.start - y.start).abs() < 1e-9 && (x.start - z.start).abs() < 1e-9);
    }
}

#[test]
fn horizon_shorter_than_min_segment() {
    let g = Gait::preset(GaitPreset::Bound);
    // Bound at 0.99: front legs touch down 4 ms after t = 0; the horizon is only 10 ms.
    let s = ContactSchedule::new(&g, 0.99, 0.01, 0.02).expect("ok");
    assert_eq!(s.segments().len(), 1);
    assert!((s.segments()[0].duration - 0.01).abs() < 1e-15);
    check_schedule(&g, &s, false);
}

#[test]
fn chains_of_short_segments_merge() {
    // Four legs touching down 5 ms apart: one 4-leg touchdown in the merged schedule.
    let phases = [(0.0, 0.6), (0.01, 0.61), (0.02, 0.62), (0.03, 0.63)];
    let g = gait("ragged pronk", 0.5, phases);
    let s = ContactSchedule::new(&g, 0.9, g.cycle, 0.02).expect("ok");
    check_schedule(&g, &s, false);
    let td: Vec<f64> = (0..4).map(|l| s.touchdown_times(l)[0]).collect();
    assert!(td.iter().all(|&t| t == td[0]), "{td:?}");
    assert!(s
        .segments()
        .iter()
        .all(|x| x.stance_count() == 0 || x.stance_count() == 4));
}

// ---------------------------------------------------------------------------------------------
// Support polygons

fn unit_square_feet() -> Vec<Vector2<f64>> {
    vec![
        v(1.0, 1.0),
        v(0.0, 0.0),
        v(0.3, 0.6),
        v(1.0, 0.0),
        v(0.0, 1.0),
        v(1.0, 1.0),
        v(0.0, 0.0),
        v(0.5, 0.0),
    ]
}

fn no_margin() -> PolygonOptions {
    PolygonOptions {
        margin: 0.0,
        ..PolygonOptions::default()
    }
}

fn signed_area(v: &[Vector2<f64>]) -> f64 {
    let n = v.len();
    (0..n)
        .map(|i| v[i].x * v[(i + 1) % n].y - v[(i + 1) % n].x * v[i].y)
        .sum::<f64>()
        / 2.0
}

#[test]
fn hull_of_square_with_interior_and_duplicates() {
    let p = SupportPolygon::from_feet(&unit_square_feet(), &no_margin());
    assert_eq!(p.kind, SupportKind::Polygon);
    assert_eq!(p.vertices.len(), 4);
    assert_eq!(p.edges.len(), 4);
    assert!(signed_area(&p.vertices) > 0.0, "counter-clockwise");
    for c in [v(0.0, 0.0), v(1.0, 0.0), v(1.0, 1.0), v(0.0, 1.0)] {
        assert!(p.vertices.contains(&c), "{c:?} missing");
    }
    assert!((p.area() - 1.0).abs() < 1e-15);
    let c = p.centroid().expect("centroid");
    assert!((c - v(0.5, 0.5)).norm() < 1e-15);
    for e in &p.edges {
        assert!((e.normal.norm() - 1.0).abs() < 1e-15);
        // inward: the centre is on the positive side
        assert!(e.value(&v(0.5, 0.5)) > 0.0);
    }
    assert!((p.signed_distance(&v(0.5, 0.5)) - 0.5).abs() < 1e-15);
    assert!((p.signed_distance(&v(0.1, 0.7)) - 0.1).abs() < 1e-15);
    assert!((p.signed_distance(&v(1.5, 0.5)) + 0.5).abs() < 1e-15);
}

#[test]
fn margin_shrinks_a_square_exactly() {
    let m = 0.02;
    let opts = PolygonOptions {
        margin: m,
        ..PolygonOptions::default()
    };
    let p = SupportPolygon::from_feet(&unit_square_feet(), &opts);
    assert_eq!(p.kind, SupportKind::Polygon);
    assert_eq!(p.vertices.len(), 4);
    for c in [v(m, m), v(1.0 - m, m), v(1.0 - m, 1.0 - m), v(m, 1.0 - m)] {
        assert!(
            p.vertices.iter().any(|x| (x - c).norm() < 1e-15),
            "{c:?} not a vertex of {:?}",
            p.vertices
        );
    }
    assert!((p.area() - (1.0 - 2.0 * m).powi(2)).abs() < 1e-14);
    let raw = SupportPolygon::from_feet(&unit_square_feet(), &no_margin());
    for i in 0..50 {
        let q = v(i as f64 / 50.0, 0.3);
        assert!((raw.signed_distance(&q) - m - p.signed_distance(&q)).abs() < 1e-15);
    }
}

#[test]
fn margin_never_makes_a_polygon_vanish() {
    // A 2 cm sided triangle: its inradius (5.9 mm) is far below the 2 cm margin.
    let feet = [v(0.0, 0.0), v(0.02, 0.0), v(0.01, 0.017)];
    let raw = SupportPolygon::from_feet(&feet, &no_margin());
    let p = SupportPolygon::from_feet(&feet, &PolygonOptions::default());
    assert_eq!(p.kind, SupportKind::Polygon);
    assert!(p.area() > 0.0 && p.area() < raw.area());
    for q in &p.vertices {
        assert!(raw.contains(q));
    }
    // Shrunk by 90 % of the inradius, so 10 % of the inradius is left around the incentre.
    let (a, b, c) = (feet[0], feet[1], feet[2]);
    let (la, lb, lc) = ((b - c).norm(), (c - a).norm(), (a - b).norm());
    let incentre = (a * la + b * lb + c * lc) / (la + lb + lc);
    let r_in = raw.signed_distance(&incentre);
    let left = p.signed_distance(&incentre);
    assert!((left - 0.1 * r_in).abs() < 1e-5 * r_in, "{left} vs {r_in}");
}

/// Point-in-convex-polygon by cross products, and Euclidean distance to the boundary.
fn brute_inside(v: &[Vector2<f64>], p: &Vector2<f64>) -> bool {
    let n = v.len();
    (0..n).all(|i| {
        let a = v[i];
        let b = v[(i + 1) % n];
        (b.x - a.x) * (p.y - a.y) - (b.y - a.y) * (p.x - a.x) >= 0.0
    })
}

fn boundary_distance(v: &[Vector2<f64>], p: &Vector2<f64>) -> f64 {
    let n = v.len();
    (0..n)
        .map(|i| {
            let a = v[i];
            let b = v[(i + 1) % n];
            let d = b - a;
            let t = ((p - a).dot(&d) / d.norm_squared()).clamp(0.0, 1.0);
            (a + d * t - p).norm()
        })
        .fold(f64::INFINITY, f64::min)
}

#[test]
fn contains_and_signed_distance_match_brute_force() {
    let mut rng = Rng(7);
    let opts = PolygonOptions::default();
    for _ in 0..100 {
        let n = 3 + rng.below(2);
        let feet: Vec<Vector2<f64>> = (0..n)
            .map(|_| v(rng.range(-0.5, 0.5), rng.range(-0.4, 0.4)))
            .collect();
        let p = SupportPolygon::from_feet(&feet, &opts);
        assert!(signed_area(&p.vertices) > 0.0);
        for _ in 0..50 {
            let q = v(rng.range(-0.7, 0.7), rng.range(-0.6, 0.6));
            let sd = p.signed_distance(&q);
            let inside = brute_inside(&p.vertices, &q);
            let dist = boundary_distance(&p.vertices, &q);
            if dist > 1e-12 {
                assert_eq!(p.contains(&q), inside, "{q:?}");
            }
            if inside {
                assert!((sd - dist).abs() < 1e-12, "inside: {sd} vs {dist}");
            } else {
                assert!(
                    sd <= 1e-12 && -sd <= dist + 1e-12,
                    "outside: {sd} vs {dist}"
                );
            }
        }
    }
}

#[test]
fn two_feet_make_a_thin_rectangle() {
    let opts = PolygonOptions::default();
    let h = opts.line_half_width;
    let p = SupportPolygon::from_feet(&[v(0.0, 0.0), v(0.4, 0.0)], &opts);
    assert_eq!(p.kind, SupportKind::Line);
    let expect = [v(-h, -h), v(0.4 + h, -h), v(0.4 + h, h), v(-h, h)];
    assert_eq!(p.vertices.len(), 4);
    for (a, b) in p.vertices.iter().zip(expect.iter()) {
        assert!((a - b).norm() < 1e-15, "{a:?} vs {b:?}");
    }
    assert!((p.area() - (0.4 + 2.0 * h) * 2.0 * h).abs() < 1e-15);
    assert!(p.contains(&v(0.2, 0.0)));
    assert!((p.signed_distance(&v(0.2, 0.0)) - h).abs() < 1e-15);
    assert!(!p.contains(&v(0.2, 0.003)));
    // Three or four collinear feet, diagonal: a line between the extreme feet (margin ignored).
    let diag = [
        v(0.0, 0.0),
        v(0.3, 0.3),
        v(0.1, 0.1),
        v(0.3, 0.3),
        v(-0.2, -0.2),
    ];
    let p = SupportPolygon::from_feet(&diag, &opts);
    assert_eq!(p.kind, SupportKind::Line);
    let len = (0.5f64 * 0.5 * 2.0).sqrt();
    assert!((p.area() - (len + 2.0 * h) * 2.0 * h).abs() < 1e-12);
    let c = p.centroid().expect("c");
    assert!((c - v(0.05, 0.05)).norm() < 1e-12);
    assert!(signed_area(&p.vertices) > 0.0);
}

#[test]
fn one_foot_makes_an_octagon() {
    let opts = PolygonOptions::default();
    let foot = v(0.3, -0.2);
    for feet in [vec![foot], vec![foot, foot], vec![foot; 4]] {
        let p = SupportPolygon::from_feet(&feet, &opts);
        assert_eq!(p.kind, SupportKind::Point);
        assert_eq!(p.vertices.len(), 8);
        assert_eq!(p.edges.len(), 8);
        for q in &p.vertices {
            assert!(((q - foot).norm() - 0.05).abs() < 1e-15);
        }
        assert!(signed_area(&p.vertices) > 0.0);
        let area = 0.5 * 8.0 * 0.05f64.powi(2) * (std::f64::consts::TAU / 8.0).sin();
        assert!((p.area() - area).abs() < 1e-15);
        let apothem = 0.05 * (std::f64::consts::PI / 8.0).cos();
        assert!((p.signed_distance(&foot) - apothem).abs() < 1e-15);
        assert!((p.centroid().expect("c") - foot).norm() < 1e-15);
    }
}

#[test]
fn no_feet_is_flight() {
    let p = SupportPolygon::from_feet(&[], &PolygonOptions::default());
    assert_eq!(p.kind, SupportKind::Flight);
    assert!(p.vertices.is_empty() && p.edges.is_empty());
    assert!(!p.contains(&v(0.0, 0.0)));
    assert_eq!(p.signed_distance(&v(0.0, 0.0)), f64::NEG_INFINITY);
    assert_eq!(p.area(), 0.0);
    assert_eq!(p.centroid(), None);
    let sq = SupportPolygon::from_feet(&unit_square_feet(), &no_margin());
    assert!(!p.overlaps(&sq) && !sq.overlaps(&p) && !p.overlaps(&p));
    // Non-finite feet are ignored.
    let nan = SupportPolygon::from_feet(&[v(f64::NAN, 0.0), v(0.0, f64::INFINITY)], &no_margin());
    assert_eq!(nan.kind, SupportKind::Flight);
    // Invalid options never panic.
    let bad = PolygonOptions {
        margin: f64::NAN,
        line_half_width: -1.0,
        point_radius: f64::INFINITY,
        point_sides: 0,
    };
    assert!(bad.validate().is_err());
    for feet in [vec![], vec![v(0.0, 0.0)], vec![v(0.0, 0.0), v(1.0, 0.0)]] {
        let p = SupportPolygon::from_feet(&feet, &bad);
        assert!(p.edges.is_empty() || p.area() > 0.0);
    }
}

fn square(x0: f64, y0: f64, s: f64) -> SupportPolygon {
    SupportPolygon::from_feet(
        &[v(x0, y0), v(x0 + s, y0), v(x0 + s, y0 + s), v(x0, y0 + s)],
        &no_margin(),
    )
}

#[test]
fn overlap_cases() {
    let a = square(0.0, 0.0, 1.0);
    // sharing an edge, sharing a corner: touching counts as overlapping
    assert!(a.overlaps(&square(1.0, 0.0, 1.0)));
    assert!(a.overlaps(&square(1.0, 1.0, 1.0)));
    // separated, also diagonally (only a non-axis normal of a triangle separates)
    assert!(!a.overlaps(&square(1.01, 0.0, 1.0)));
    assert!(!a.overlaps(&square(1.01, 1.01, 1.0)));
    let tri = SupportPolygon::from_feet(&[v(2.1, 0.0), v(0.0, 2.1), v(3.0, 3.0)], &no_margin());
    assert!(!a.overlaps(&tri) && !tri.overlaps(&a));
    // nested both ways, partial overlap
    let inner = square(0.25, 0.25, 0.5);
    assert!(a.overlaps(&inner) && inner.overlaps(&a));
    assert!(a.overlaps(&square(0.5, 0.5, 1.0)));
    // a line crossing the square, a line beside it; a point inside and outside
    let opts = PolygonOptions::default();
    let line = SupportPolygon::from_feet(&[v(-1.0, 0.5), v(2.0, 0.5)], &opts);
    assert!(a.overlaps(&line) && line.overlaps(&a));
    let far_line = SupportPolygon::from_feet(&[v(-1.0, 1.5), v(2.0, 1.5)], &opts);
    assert!(!a.overlaps(&far_line));
    let pt = SupportPolygon::from_feet(&[v(0.5, 0.5)], &opts);
    assert!(a.overlaps(&pt) && pt.overlaps(&a));
    let far_pt = SupportPolygon::from_feet(&[v(1.2, 0.5)], &opts);
    assert!(!a.overlaps(&far_pt));
}

// ---------------------------------------------------------------------------------------------
// Support sequence

fn nominal_feet() -> [Vector2<f64>; 4] {
    [v(0.3, 0.2), v(0.3, -0.2), v(-0.3, 0.2), v(-0.3, -0.2)]
}

fn footholds_for(s: &ContactSchedule, step: f64) -> [Vec<Vector2<f64>>; 4] {
    let base = nominal_feet();
    std::array::from_fn(|leg| {
        (0..s.touchdowns_needed(leg))
            .map(|k| base[leg] + v(step * (k + 1) as f64, 0.0))
            .collect()
    })
}

#[test]
fn trot_sequence_feet_and_lines() {
    let g = Gait::preset(GaitPreset::Trot);
    // Phase 0.25: LF and RH are half-way through stance, RF and LH in swing.
    let s = ContactSchedule::one_cycle(&g, 0.25).expect("ok");
    assert_eq!(s.segments().len(), 3);
    let fh = footholds_for(&s, 0.1);
    let cur = nominal_feet();
    let seq = SupportSequence::new(&s, cur, &fh, &PolygonOptions::default()).expect("ok");
    let segs = seq.segments();
    assert_eq!(segs.len(), 3);
    assert_eq!(segs[0].feet, [Some(cur[LF]), None, None, Some(cur[RH])]);
    assert_eq!(segs[1].feet, [None, Some(fh[RF][0]), Some(fh[LH][0]), None]);
    assert_eq!(segs[2].feet, [Some(fh[LF][0]), None, None, Some(fh[RH][0])]);
    for seg in segs {
        assert_eq!(seg.polygon.kind, SupportKind::Line);
    }
    for k in 0..2 {
        assert!(seq.acceleration_may_jump(k));
    }
    assert!(!seq.acceleration_may_jump(2));
    assert_eq!(seq.segment_at(0.3).map(|x| x.start), Some(segs[1].start));
    assert!(seq.segment_at(0.8).is_none() && seq.segment_at(-0.1).is_none());
}

#[test]
fn static_walk_sequence_has_overlapping_triangles() {
    let g = Gait::preset(GaitPreset::StaticWalk);
    let s = ContactSchedule::one_cycle(&g, 0.0).expect("ok");
    let fh = footholds_for(&s, 0.05);
    let seq =
        SupportSequence::new(&s, nominal_feet(), &fh, &PolygonOptions::default()).expect("ok");
    assert_eq!(seq.len(), s.segments().len());
    for (k, seg) in seq.segments().iter().enumerate() {
        assert_eq!(seg.polygon.kind, SupportKind::Polygon);
        let n = seg.feet.iter().filter(|f| f.is_some()).count();
        assert_eq!(n, seg.stance.iter().filter(|&&x| x).count());
        assert!(n >= 3);
        if k + 1 < seq.len() {
            assert!(!seq.acceleration_may_jump(k), "junction {k}");
        }
    }
}

#[test]
fn non_overlapping_polygons_let_acceleration_jump() {
    // LF lifts off exactly when RH touches down while RF and LH stand: triangle LF-RF-LH, then
    // triangle RF-LH-RH. They share the diagonal RF-LH; the margin pulls them apart.
    let phases = [(0.0, 0.5), (0.2, 0.9), (0.2, 0.9), (0.5, 0.0)];
    let g = gait("diagonal swap", 1.0, phases);
    let s = ContactSchedule::new(&g, 0.3, 0.4, DEFAULT_MIN_SEGMENT).expect("ok");
    assert_eq!(s.segments().len(), 2);
    assert_eq!(s.touchdowns_needed(RH), 1);
    let fh: [Vec<Vector2<f64>>; 4] = std::array::from_fn(|leg| {
        if leg == RH {
            vec![nominal_feet()[RH]]
        } else {
            vec![]
        }
    });
    let seq =
        SupportSequence::new(&s, nominal_feet(), &fh, &PolygonOptions::default()).expect("ok");
    assert!(seq
        .segments()
        .iter()
        .all(|x| x.polygon.kind == SupportKind::Polygon));
    assert!(!seq.segments()[0]
        .polygon
        .overlaps(&seq.segments()[1].polygon));
    assert!(seq.acceleration_may_jump(0));
    // Without the margin the triangles touch along the diagonal: continuous acceleration.
    let seq = SupportSequence::new(&s, nominal_feet(), &fh, &no_margin()).expect("ok");
    assert!(!seq.acceleration_may_jump(0));
}

#[test]
fn swing_shorter_than_min_segment_disappears() {
    // All four legs lift off 10 ms before touching down again: the 10 ms flight is merged
    // away, the touchdowns cancel and the feet stay where they are.
    let g = Gait {
        name: "hop".into(),
        cycle: 1.0,
        legs: [LegPhases::new(0.0, 0.99); 4],
    };
    let s = ContactSchedule::new(&g, 0.5, 1.0, 0.02).expect("ok");
    assert_eq!(s.segments().len(), 1);
    assert!(s.events().is_empty());
    assert_eq!(s.segments()[0].stance_count(), 4);
    let s = ContactSchedule::new(&g, 0.5, 1.0, 0.005).expect("ok");
    assert_eq!(s.segments().len(), 3);
    assert!(s.is_flight(1));
}

#[test]
fn sequence_errors() {
    let g = Gait::preset(GaitPreset::Trot);
    let s = ContactSchedule::new(&g, 0.25, 2.0 * g.cycle, DEFAULT_MIN_SEGMENT).expect("ok");
    assert_eq!(s.touchdowns_needed(LH), 2);
    let mut fh = footholds_for(&s, 0.1);
    fh[LH].pop();
    let e = SupportSequence::new(&s, nominal_feet(), &fh, &PolygonOptions::default())
        .expect_err("too few");
    assert_eq!(
        e,
        GaitError::NotEnoughFootholds {
            leg: "LH",
            needed: 2,
            given: 1
        }
    );
    assert!(e.to_string().contains("LH") && e.to_string().contains('2'));
    let mut fh = footholds_for(&s, 0.1);
    fh[RF][1] = v(f64::NAN, 0.0);
    assert!(matches!(
        SupportSequence::new(&s, nominal_feet(), &fh, &PolygonOptions::default()),
        Err(GaitError::NonFiniteFoot {
            leg: "RF",
            index: Some(1)
        })
    ));
    let fh = footholds_for(&s, 0.1);
    let mut cur = nominal_feet();
    cur[RH] = v(0.0, f64::INFINITY);
    assert!(matches!(
        SupportSequence::new(&s, cur, &fh, &PolygonOptions::default()),
        Err(GaitError::NonFiniteFoot {
            leg: "RH",
            index: None
        })
    ));
    // A non-finite current position of a foot that is in swing at t = 0 is never used.
    let mut cur = nominal_feet();
    cur[RF] = v(f64::NAN, f64::NAN);
    assert!(SupportSequence::new(&s, cur, &fh, &PolygonOptions::default()).is_ok());
    let bad = PolygonOptions {
        point_sides: 2,
        ..PolygonOptions::default()
    };
    assert!(matches!(
        SupportSequence::new(&s, nominal_feet(), &fh, &bad),
        Err(GaitError::InvalidOption {
            name: "point_sides",
            ..
        })
    ));
}

// ---------------------------------------------------------------------------------------------
// JSON gait files

#[test]
fn json_round_trip_is_exact() {
    for p in GaitPreset::ALL {
        let g = Gait::preset(p);
        let text = g.to_json();
        let back = Gait::from_json(&text).unwrap_or_else(|e| panic!("{}: {e}", p.name()));
        assert_eq!(back, g);
        assert_eq!(back.to_json(), text);
    }
    // Arbitrary 17-digit values survive too.
    let mut rng = Rng(99);
    for _ in 0..200 {
        let legs = std::array::from_fn(|_| {
            let td = rng.uniform();
            LegPhases::new(td, (td + rng.range(0.01, 0.99)) % 1.0)
        });
        let g = Gait {
            name: "random \"quoted\" \u{e9}".into(),
            cycle: rng.range(0.1, 10.0),
            legs,
        };
        if g.validate().is_err() {
            continue;
        }
        assert_eq!(Gait::from_json(&g.to_json()), Ok(g));
    }
}

#[test]
fn json_documented_example_parses() {
    let text = r#"{"format": "quadcore-gait", "version": 1, "name": "trot", "cycle_s": 0.8,
        "legs": {"LF": {"touchdown": 0.0, "liftoff": 0.5}, "RF": {"touchdown": 0.5, "liftoff": 0.0},
                 "LH": {"touchdown": 0.5, "liftoff": 0.0}, "RH": {"touchdown": 0, "liftoff": 0.5}}}"#;
    assert_eq!(Gait::from_json(text), Ok(Gait::preset(GaitPreset::Trot)));
}

fn edited(f: impl Fn(&mut serde_json::Value)) -> String {
    let mut v: serde_json::Value =
        serde_json::from_str(&Gait::preset(GaitPreset::Trot).to_json()).expect("json");
    f(&mut v);
    v.to_string()
}

fn json_err(text: &str) -> GaitError {
    Gait::from_json(text).expect_err("must be rejected")
}

#[test]
fn malformed_json_is_rejected_with_a_reason() {
    use serde_json::json;
    let e = json_err(&edited(|v| v["version"] = json!(2)));
    assert_eq!(e, GaitError::UnsupportedVersion { found: "2".into() });
    assert!(e.to_string().contains("version 2"), "{e}");
    assert!(matches!(
        json_err(&edited(|v| v["version"] = json!("1"))),
        GaitError::UnsupportedVersion { .. }
    ));
    assert!(matches!(
        json_err(&edited(|v| v["version"] = json!(1.5))),
        GaitError::UnsupportedVersion { .. }
    ));
    let e = json_err(&edited(|v| {
        v.as_object_mut().expect("obj").remove("version");
    }));
    assert_eq!(
        e,
        GaitError::MissingField {
            field: "version".into()
        }
    );
    let e = json_err(&edited(|v| v["format"] = json!("urdf")));
    assert!(matches!(e, GaitError::UnknownFormat { .. }) && e.to_string().contains("urdf"));

    let e = json_err(&edited(|v| v["legs"]["LH"]["liftoff"] = json!(1.2)));
    assert!(matches!(
        e,
        GaitError::InvalidPhase {
            leg: "LH",
            which: "liftoff",
            ..
        }
    ));
    let msg = e.to_string();
    assert!(
        msg.contains("LH") && msg.contains("1.2") && msg.contains("liftoff"),
        "{msg}"
    );
    let e = json_err(&edited(|v| v["legs"]["RF"]["touchdown"] = json!(-0.25)));
    assert!(matches!(e, GaitError::InvalidPhase { leg: "RF", .. }));

    let e = json_err(&edited(|v| {
        v["legs"].as_object_mut().expect("obj").remove("LH");
    }));
    assert_eq!(e, GaitError::MissingLeg { leg: "LH".into() });
    assert!(e.to_string().contains("LH"));
    let e = json_err(&edited(|v| {
        v["legs"]["RH"]
            .as_object_mut()
            .expect("obj")
            .remove("touchdown");
    }));
    assert_eq!(
        e,
        GaitError::MissingField {
            field: "legs.RH.touchdown".into()
        }
    );

    for s in ["NaN", "nan", "Infinity", "-inf"] {
        let e = json_err(&edited(|v| v["cycle_s"] = json!(s)));
        assert!(
            matches!(&e, GaitError::WrongType { field, .. } if field == "cycle_s"),
            "{e}"
        );
        assert!(e.to_string().contains("cycle_s") && e.to_string().contains(s));
        let e = json_err(&edited(|v| v["legs"]["LF"]["touchdown"] = json!(s)));
        assert!(matches!(&e, GaitError::WrongType { field, .. } if field == "legs.LF.touchdown"));
    }
    // Bare NaN, Infinity and overflowing numbers are not JSON.
    let text = Gait::preset(GaitPreset::Trot)
        .to_json()
        .replace("0.8", "NaN");
    assert!(matches!(json_err(&text), GaitError::Json { .. }));
    let text = Gait::preset(GaitPreset::Trot)
        .to_json()
        .replace("0.8", "1e999");
    assert!(matches!(json_err(&text), GaitError::Json { .. }));
    let e = json_err(&edited(|v| v["cycle_s"] = json!(null)));
    assert!(matches!(e, GaitError::WrongType { .. }));

    for c in [0.0, -0.8, 20.0] {
        let e = json_err(&edited(|v| v["cycle_s"] = json!(c)));
        assert_eq!(e, GaitError::InvalidCycle { cycle: c });
        assert!(e.to_string().contains("cycle"));
    }
    let e = json_err(&edited(|v| v["legs"]["RH"]["liftoff"] = json!(0.0)));
    assert_eq!(e, GaitError::ZeroStance { leg: "RH" });
    assert!(e.to_string().contains("RH"));

    let e = json_err(&edited(|v| v["speed"] = json!(1.0)));
    assert_eq!(
        e,
        GaitError::UnknownField {
            field: "speed".into()
        }
    );
    let e = json_err(&edited(|v| v["legs"]["XX"] = json!({})));
    assert_eq!(
        e,
        GaitError::UnknownField {
            field: "legs.XX".into()
        }
    );
    let e = json_err(&edited(|v| v["legs"]["LF"]["swing_height"] = json!(0.1)));
    assert_eq!(
        e,
        GaitError::UnknownField {
            field: "legs.LF.swing_height".into()
        }
    );
    let e = json_err(&edited(|v| v["legs"]["LF"] = json!([0.0, 0.5])));
    assert!(matches!(&e, GaitError::WrongType { field, .. } if field == "legs.LF"));
    let e = json_err(&edited(|v| v["name"] = json!(3)));
    assert!(matches!(&e, GaitError::WrongType { field, .. } if field == "name"));

    assert!(matches!(json_err("not json"), GaitError::Json { .. }));
    assert!(matches!(json_err(""), GaitError::Json { .. }));
    assert!(matches!(json_err("[1, 2]"), GaitError::WrongType { .. }));
    assert!(matches!(json_err("{}"), GaitError::MissingField { .. }));
}

// ---------------------------------------------------------------------------------------------
// Fuzz

fn random_phase(rng: &mut Rng) -> f64 {
    match rng.below(20) {
        0 => f64::NAN,
        1 => f64::INFINITY,
        2 => rng.range(-0.3, 0.0),
        3 => rng.range(1.0, 1.3),
        4 => 0.0,
        5 => 1.0,
        _ => rng.uniform(),
    }
}

#[test]
fn fuzz_random_gaits_never_panic() {
    let mut rng = Rng(2024);
    let mut scheduled = 0;
    for i in 0..1000 {
        let mut g = Gait::preset(GaitPreset::ALL[i % GaitPreset::ALL.len()]);
        for _ in 0..1 + rng.below(6) {
            let leg = rng.below(4);
            match rng.below(3) {
                0 => g.legs[leg].touchdown = random_phase(&mut rng),
                1 => g.legs[leg].liftoff = random_phase(&mut rng),
                _ => {
                    g.cycle = match rng.below(8) {
                        0 => 0.0,
                        1 => -rng.uniform(),
                        2 => f64::NAN,
                        3 => rng.range(10.0, 100.0),
                        4 => rng.range(1e-4, 1e-2),
                        _ => rng.range(0.05, 3.0),
                    }
                }
            }
        }
        // Occasionally a near-coincident touchdown / liftoff.
        if rng.below(10) == 0 {
            let leg = rng.below(4);
            g.legs[leg].liftoff = (g.legs[leg].touchdown + 1e-7) % 1.0;
        }
        let start = if rng.below(20) == 0 {
            f64::NAN
        } else {
            rng.range(-2.0, 3.0)
        };
        let cycle = if g.cycle.is_finite() { g.cycle } else { 1.0 };
        let horizon = match rng.below(10) {
            0 => -1.0,
            1 => 0.0,
            2 => rng.range(1e-4, 0.03),
            _ => cycle * rng.range(0.2, 3.0),
        };
        let min_seg = if rng.below(10) == 0 {
            0.0
        } else {
            rng.range(0.0, 0.05)
        };

        // The JSON reader sees the same gait.
        let json = Gait::from_json(&g.to_json());
        assert_eq!(json.is_ok(), g.validate().is_ok(), "{:?}", g);

        let valid = g.validate().is_ok();
        match ContactSchedule::new(&g, start, horizon, min_seg) {
            Ok(s) => {
                assert!(valid && start.is_finite() && horizon > 0.0);
                check_schedule(&g, &s, false);
                scheduled += 1;
                let fh: [Vec<Vector2<f64>>; 4] = std::array::from_fn(|leg| {
                    (0..s.touchdowns_needed(leg))
                        .map(|_| v(rng.range(-1.0, 1.0), rng.range(-1.0, 1.0)))
                        .collect()
                });
                let cur = std::array::from_fn(|_| v(rng.range(-1.0, 1.0), rng.range(-1.0, 1.0)));
                let seq = SupportSequence::new(&s, cur, &fh, &PolygonOptions::default())
                    .expect("enough finite footholds");
                assert_eq!(seq.len(), s.segments().len());
                for k in 0..seq.len() {
                    let seg = &seq.segments()[k];
                    assert_eq!(seg.polygon.kind == SupportKind::Flight, s.is_flight(k));
                    let _ = seq.acceleration_may_jump(k);
                }
            }
            Err(e) => {
                assert!(!e.to_string().is_empty());
                assert!(
                    !valid || !start.is_finite() || horizon <= 0.0 || horizon > 100.0 * g.cycle,
                    "unexpected error {e}"
                );
            }
        }
    }
    assert!(scheduled > 200, "only {scheduled} schedules built");
}

#[test]
fn fuzz_edited_json_text_never_panics() {
    let mut rng = Rng(5);
    let alphabet: Vec<char> = "{}[]\":,.-+e0123456789 NaLFRHtrue".chars().collect();
    for i in 0..1000 {
        let mut text: Vec<char> = Gait::preset(GaitPreset::ALL[i % 7])
            .to_json()
            .chars()
            .collect();
        for _ in 0..1 + rng.below(4) {
            let pos = rng.below(text.len());
            match rng.below(3) {
                0 => {
                    text.remove(pos);
                }
                1 => text.insert(pos, alphabet[rng.below(alphabet.len())]),
                _ => text[pos] = alphabet[rng.below(alphabet.len())],
            }
        }
        let s: String = text.into_iter().collect();
        if let Ok(g) = Gait::from_json(&s) {
            assert!(g.validate().is_ok());
        }
    }
}

#[test]
fn fuzz_random_feet_polygons_are_convex_and_contain_their_feet() {
    let mut rng = Rng(11);
    let opts = no_margin();
    for _ in 0..1000 {
        let n = rng.below(6);
        let feet: Vec<Vector2<f64>> = (0..n)
            .map(|_| {
                if rng.below(4) == 0 {
                    v(0.1, 0.1) // duplicates and collinear points are common
                } else {
                    v(rng.range(-1.0, 1.0), rng.range(-1.0, 1.0))
                }
            })
            .collect();
        let p = SupportPolygon::from_feet(&feet, &opts);
        if n == 0 {
            assert_eq!(p.kind, SupportKind::Flight);
            continue;
        }
        assert!(signed_area(&p.vertices) > 0.0);
        for f in &feet {
            assert!(
                p.signed_distance(f) >= -1e-12,
                "{f:?} outside {:?}",
                p.vertices
            );
        }
        let c = p.centroid().expect("centroid");
        assert!(p.contains(&c));
        assert!(p.overlaps(&p));
    }
}

/// A walk from four feet starts at the liftoff that opens the longest
/// stretch without another liftoff (the first of equals), and each leg stays
/// down until its own first liftoff from there: worked out from the timings.
#[test]
fn a_walk_from_standing_starts_where_no_foot_lifts_for_longest() {
    let entry = |p| Gait::preset(p).entry_phase();
    let near = |a: f64, b: f64| (a - b).abs() < 1e-12;
    // Static walk: liftoffs at 0, 0.25, 0.5, 0.75 (LH, LF, RH, RF).
    assert!(near(entry(GaitPreset::StaticWalk), 0.0));
    // Trot: pairs lift at 0 and 0.5; pace at 0.1 and 0.6; bound at 0.4 and 0.9.
    assert!(near(entry(GaitPreset::Trot), 0.0));
    assert!(near(entry(GaitPreset::Pace), 0.1));
    assert!(near(entry(GaitPreset::Bound), 0.4));
    // Pronk: all four lift at 0.6, a whole cycle apart.
    assert!(near(entry(GaitPreset::Pronk), 0.6));
    // Gallop: liftoffs at 0.38, 0.48, 0.88, 0.98; gaps of 0.4 open at 0.48
    // and 0.98.
    assert!(near(entry(GaitPreset::Gallop), 0.48));
    let first = Gait::preset(GaitPreset::Gallop).first_liftoffs(0.48);
    for (got, want) in first.iter().zip([0.5, 0.4, 0.9, 1.0]) {
        assert!(near(*got, want), "{first:?}");
    }
    // A gallop with a three-legged interval a thousandth of its cycle long
    // (where the old rule, the most legs down, entered): the hind pair lifts
    // 0.003 apart, and the longest gap, 0.515, opens at LF's liftoff.
    let g = Gait::new(
        "thin three",
        0.33,
        [
            LegPhases::new(0.678, 0.968),
            LegPhases::new(0.482, 0.826),
            LegPhases::new(0.069, 0.486),
            LegPhases::new(0.045, 0.483),
        ],
    )
    .expect("valid");
    assert!(near(g.entry_phase(), 0.968), "{}", g.entry_phase());
    let first = g.first_liftoffs(0.968);
    for (got, want) in first.iter().zip([1.0, 0.858, 0.518, 0.515]) {
        assert!((got - want).abs() < 1e-9, "{first:?}");
    }
}

/// Held legs stay down over their holds and follow the clock from their
/// liftoff on: a trot from phase 0 (its entry) holds the pair lifting there
/// for a cycle, so the walk stands on four feet until the other pair lifts.
#[test]
fn held_legs_stay_down_until_their_first_liftoff() {
    let gait = Gait::preset(GaitPreset::Trot);
    let held = gait.first_liftoffs(0.0).map(|d| d * gait.cycle);
    assert_eq!(held, [0.4, 0.8, 0.8, 0.4]);
    let s = ContactSchedule::with_held_legs(&gait, 0.0, 1.2, DEFAULT_MIN_SEGMENT, &held)
        .expect("a schedule");
    let seg: Vec<_> = s.segments().iter().map(|g| (g.start, g.stance)).collect();
    assert_eq!(
        seg,
        vec![
            (0.0, [true; 4]),
            (0.4, [false, true, true, false]),
            (0.8, [true, false, false, true]),
        ],
        "{seg:?}"
    );
    // The held pair's clock touchdown at 0.4 is gone; the others' remain.
    assert!(s.touchdown_times(1).is_empty() && s.touchdown_times(2).is_empty());
    assert_eq!(s.touchdown_times(0), &[0.8]);
    // Held past the horizon: down throughout, no event.
    let s = ContactSchedule::with_held_legs(&gait, 0.0, 0.3, DEFAULT_MIN_SEGMENT, &held)
        .expect("a schedule");
    assert_eq!(s.segments().len(), 1);
    assert_eq!(s.segments()[0].stance, [true; 4]);
    assert!(s.events().is_empty());
    // No hold: the clock's schedule.
    let free = ContactSchedule::with_held_legs(&gait, 0.0, 1.2, DEFAULT_MIN_SEGMENT, &[0.0; 4])
        .expect("a schedule");
    assert_eq!(
        free,
        ContactSchedule::new(&gait, 0.0, 1.2, DEFAULT_MIN_SEGMENT).unwrap()
    );
    assert_eq!(free.segments()[0].stance, [true, false, false, true]);
}
