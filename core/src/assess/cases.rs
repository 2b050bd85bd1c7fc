//! The seeded set of gaits and commands the agreement is measured on: what a
//! designer might draw on the page, from the presets as they are, through
//! presets nudged by hand, to timings drawn freely.
//!
//! The set is a pure function of the seed, the count and the robots, and
//! identical on every platform (wasm included): the random numbers come from a
//! SplitMix64 generator of this module's own, integer arithmetic only, and
//! every drawn number is rounded (cycles to 10 ms, phases to 0.001, commands
//! to 0.01) so that a case reads back exactly from its printed line.

use serde::Serialize;

use crate::gait::pattern::wrap01;
use crate::gait::{Gait, GaitPreset, LegPhases};

/// A SplitMix64 generator: 64-bit state, wrapping integer arithmetic, the
/// same sequence everywhere. Small and good enough for drawing test cases;
/// not for anything that needs unpredictability.
#[derive(Clone, Debug)]
pub struct SplitMix64 {
    state: u64,
}

impl SplitMix64 {
    pub fn new(seed: u64) -> Self {
        Self { state: seed }
    }

    /// The next 64 random bits.
    pub fn next_u64(&mut self) -> u64 {
        self.state = self.state.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.state;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^ (z >> 31)
    }

    /// Uniform in [0, 1): the top 53 bits as a double (exact, no rounding).
    pub fn unit(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
    }

    /// Uniform in [lo, hi).
    pub fn uniform(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.unit()
    }

    /// Uniform over 0..n (n > 0); the modulo bias is below 2^-60 for small n.
    pub fn below(&mut self, n: usize) -> usize {
        (self.next_u64() % n.max(1) as u64) as usize
    }
}

/// Which robot a case walks: the embedded default robot, or a URDF of
/// example-robot-data named by its path relative to that package's `robots`
/// folder (e.g. `go1_description/urdf/go1.urdf`). The core does no I/O: the
/// caller reads the file.
#[derive(Clone, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum RobotChoice {
    Default,
    ExampleRobotData(String),
}

impl RobotChoice {
    /// `default`, or the path relative to the robots folder.
    pub fn label(&self) -> &str {
        match self {
            RobotChoice::Default => "default",
            RobotChoice::ExampleRobotData(p) => p,
        }
    }
}

impl Serialize for RobotChoice {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.serialize_str(self.label())
    }
}

/// One case: a robot, a gait and a velocity command.
#[derive(Clone, Debug, PartialEq)]
pub struct Case {
    /// Position in the generated set (0-based).
    pub index: usize,
    pub robot: RobotChoice,
    pub gait: Gait,
    /// Forward (m/s), lateral (m/s) and yaw rate (rad/s), in the heading frame.
    pub command: [f64; 3],
}

impl Case {
    /// The gait's family: the preset it came from (`trot` for `trot` and
    /// `trot~12`), or `free` for freely drawn timings.
    pub fn family(&self) -> &str {
        self.gait.name.split('~').next().unwrap_or("")
    }
}

impl Serialize for Case {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        #[derive(Serialize)]
        struct Leg {
            touchdown: f64,
            liftoff: f64,
        }
        #[derive(Serialize)]
        struct GaitOut<'a> {
            name: &'a str,
            cycle_s: f64,
            legs: [Leg; 4],
            duty: [f64; 4],
        }
        #[derive(Serialize)]
        struct Out<'a> {
            index: usize,
            robot: &'a RobotChoice,
            family: &'a str,
            gait: GaitOut<'a>,
            command: [f64; 3],
        }
        let g = &self.gait;
        Out {
            index: self.index,
            robot: &self.robot,
            family: self.family(),
            gait: GaitOut {
                name: &g.name,
                cycle_s: g.cycle,
                legs: std::array::from_fn(|i| Leg {
                    touchdown: g.legs[i].touchdown,
                    liftoff: g.legs[i].liftoff,
                }),
                duty: std::array::from_fn(|i| g.duty_factor(i)),
            },
            command: self.command,
        }
        .serialize(s)
    }
}

/// The ranges the generator draws from, public so that the tests and the
/// reports can name them.
pub const FORWARD_MAX: f64 = 1.2;
/// Forward speed of the commands that also turn or strafe (m/s).
pub const MIXED_FORWARD_MAX: f64 = 0.8;
pub const LATERAL_MAX: f64 = 0.5;
pub const YAW_RATE_MAX: f64 = 1.0;

/// `x` rounded to `1 / per_unit` (the double nearest the decimal: 0.57,
/// not 0.5700000000000001).
fn round_to(x: f64, per_unit: f64) -> f64 {
    let r = (x * per_unit).round() / per_unit;
    // -0.0 prints as "-0.00": keep zero positive.
    if r == 0.0 {
        0.0
    } else {
        r
    }
}

fn phase(x: f64) -> f64 {
    wrap01(round_to(wrap01(x), 1000.0))
}

/// A gait whose leg `i` touches down at `touchdown[i]` and stands for
/// `stance[i]` of the cycle, rounded.
fn timed_gait(name: String, cycle: f64, touchdown: [f64; 4], stance: [f64; 4]) -> Gait {
    Gait {
        name,
        cycle: round_to(cycle, 100.0),
        legs: std::array::from_fn(|i| {
            let td = phase(touchdown[i]);
            LegPhases::new(td, phase(td + stance[i]))
        }),
    }
}

fn draw_gait(rng: &mut SplitMix64, index: usize) -> Gait {
    let family = rng.unit();
    if family < 0.2 {
        // A preset as it is.
        return Gait::preset(GaitPreset::ALL[rng.below(GaitPreset::ALL.len())]);
    }
    if family < 0.7 {
        // A preset nudged: the cycle scaled, each leg's stance and touchdown moved.
        let p = GaitPreset::ALL[rng.below(GaitPreset::ALL.len())];
        let g = Gait::preset(p);
        let cycle = g.cycle * rng.uniform(0.8, 1.25);
        let mut touchdown = [0.0; 4];
        let mut stance = [0.0; 4];
        for i in 0..4 {
            stance[i] = (g.stance_fraction(i) + rng.uniform(-0.1, 0.1)).clamp(0.1, 0.95);
            touchdown[i] = g.legs[i].touchdown + rng.uniform(-0.08, 0.08);
        }
        return timed_gait(format!("{}~{index}", p.name()), cycle, touchdown, stance);
    }
    // Free timings: any cycle, one duty for all legs or one per leg, any phases.
    let cycle = rng.uniform(0.3, 1.5);
    let mut stance = [rng.uniform(0.2, 0.9); 4];
    if rng.unit() < 0.5 {
        for s in stance.iter_mut() {
            *s = rng.uniform(0.2, 0.9);
        }
    }
    let touchdown = std::array::from_fn(|_| rng.unit());
    timed_gait(format!("free~{index}"), cycle, touchdown, stance)
}

fn draw_command(rng: &mut SplitMix64) -> [f64; 3] {
    let c = |x: f64| round_to(x, 100.0);
    let kind = rng.unit();
    if kind < 0.08 {
        // Standing in the gait.
        [0.0; 3]
    } else if kind < 0.55 {
        [c(rng.uniform(0.0, FORWARD_MAX)), 0.0, 0.0]
    } else if kind < 0.7 {
        [0.0, c(rng.uniform(-LATERAL_MAX, LATERAL_MAX)), 0.0]
    } else if kind < 0.85 {
        let v = c(rng.uniform(0.0, MIXED_FORWARD_MAX));
        [v, 0.0, c(rng.uniform(-YAW_RATE_MAX, YAW_RATE_MAX))]
    } else {
        let v = c(rng.uniform(0.0, MIXED_FORWARD_MAX));
        let l = c(rng.uniform(-LATERAL_MAX, LATERAL_MAX));
        [v, l, c(rng.uniform(-YAW_RATE_MAX, YAW_RATE_MAX))]
    }
}

/// `n` cases drawn from `seed`: about 20 % presets as they are, 50 % presets
/// perturbed (cycle x U(0.8, 1.25), each leg's stance fraction +-0.1 clamped
/// to [0.1, 0.95], each touchdown +-0.08), 30 % free timings (cycle
/// U(0.3, 1.5) s, a duty U(0.2, 0.9) for all legs or one per leg, touchdowns
/// uniform); commands: about 8 % zero, 47 % forward only U(0, 1.2) m/s, and
/// in equal shares sideways U(-0.5, 0.5) m/s, forward U(0, 0.8) m/s with a
/// turn U(-1, 1) rad/s, and all three mixed. The robots take turns (case `i`
/// walks `robots[i % len]`); no robots given means the default robot. Every
/// gait passes [`Gait::validate`] (a draw that does not is drawn again).
pub fn generate_cases(seed: u64, n: usize, robots: &[RobotChoice]) -> Vec<Case> {
    let mut rng = SplitMix64::new(seed);
    let default = [RobotChoice::Default];
    let robots = if robots.is_empty() { &default } else { robots };
    (0..n)
        .map(|index| {
            let gait = loop {
                let g = draw_gait(&mut rng, index);
                if g.validate().is_ok() {
                    break g;
                }
            };
            Case {
                index,
                robot: robots[index % robots.len()].clone(),
                gait,
                command: draw_command(&mut rng),
            }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn robots() -> Vec<RobotChoice> {
        vec![
            RobotChoice::Default,
            RobotChoice::ExampleRobotData("go1_description/urdf/go1.urdf".into()),
            RobotChoice::ExampleRobotData("anymal_c_simple_description/urdf/anymal.urdf".into()),
        ]
    }

    #[test]
    fn splitmix_is_the_reference_sequence() {
        // The first outputs for seed 1234567 as the algorithm defines them
        // (checked against an independent implementation).
        let mut r = SplitMix64::new(1234567);
        let first: Vec<u64> = (0..3).map(|_| r.next_u64()).collect();
        assert_eq!(
            first,
            [
                6457827717110365317,
                3203168211198807973,
                9817491932198370423
            ]
        );
        let mut r = SplitMix64::new(7);
        for _ in 0..1000 {
            let u = r.unit();
            assert!((0.0..1.0).contains(&u));
        }
    }

    #[test]
    fn the_same_seed_gives_the_same_cases_and_another_seed_others() {
        let a = generate_cases(1, 100, &robots());
        let b = generate_cases(1, 100, &robots());
        assert_eq!(a, b);
        let c = generate_cases(2, 100, &robots());
        assert_ne!(a, c);
        let differing = a
            .iter()
            .zip(&c)
            .filter(|(x, y)| x.gait != y.gait || x.command != y.command)
            .count();
        assert!(differing > 80, "{differing} of 100 differ");
        // A prefix of a longer set is the shorter set.
        assert_eq!(generate_cases(1, 40, &robots())[..], a[..40]);
    }

    #[test]
    fn every_gait_validates_and_is_named_for_its_family() {
        for seed in 0..5 {
            for case in generate_cases(seed, 300, &robots()) {
                let g = &case.gait;
                assert!(g.validate().is_ok(), "{g:?}");
                assert!((0.3 * 0.8 - 1e-9..=1.5 + 1e-9).contains(&g.cycle), "{g:?}");
                let family = case.family();
                assert!(
                    family == "free" || GaitPreset::from_name(family).is_ok(),
                    "{}",
                    g.name
                );
                if g.name.contains('~') {
                    assert_eq!(g.name, format!("{family}~{}", case.index));
                    for i in 0..4 {
                        let s = g.stance_fraction(i);
                        assert!((0.1 - 1e-9..=0.95 + 1e-9).contains(&s), "{g:?}");
                    }
                } else {
                    assert_eq!(g, &Gait::preset(GaitPreset::from_name(family).unwrap()));
                }
            }
        }
    }

    #[test]
    fn the_families_come_in_about_their_shares() {
        let cases = generate_cases(1, 1000, &[RobotChoice::Default]);
        let count = |f: &dyn Fn(&Case) -> bool| cases.iter().filter(|c| f(c)).count();
        let presets = count(&|c| !c.gait.name.contains('~'));
        let free = count(&|c| c.family() == "free");
        let perturbed = cases.len() - presets - free;
        assert!((150..250).contains(&presets), "{presets}");
        assert!((420..580).contains(&perturbed), "{perturbed}");
        assert!((230..370).contains(&free), "{free}");
    }

    #[test]
    fn commands_stay_in_their_ranges_and_every_kind_occurs() {
        let cases = generate_cases(1, 200, &robots());
        let (mut zero, mut forward, mut sideways, mut turning) = (0, 0, 0, 0);
        for c in &cases {
            let [v, l, w] = c.command;
            assert!((0.0..=FORWARD_MAX).contains(&v), "{c:?}");
            assert!((-LATERAL_MAX..=LATERAL_MAX).contains(&l), "{c:?}");
            assert!((-YAW_RATE_MAX..=YAW_RATE_MAX).contains(&w), "{c:?}");
            if w != 0.0 || l != 0.0 {
                assert!(v <= MIXED_FORWARD_MAX, "{c:?}");
            }
            for x in c.command {
                assert_eq!(round_to(x, 100.0), x, "{c:?}");
            }
            zero += usize::from(c.command == [0.0; 3]);
            forward += usize::from(v > 0.0 && l == 0.0 && w == 0.0);
            sideways += usize::from(l != 0.0);
            turning += usize::from(w != 0.0);
        }
        assert!(
            zero > 0 && forward > 60 && sideways > 20 && turning > 20,
            "zero {zero}, forward {forward}, sideways {sideways}, turning {turning}"
        );
    }

    #[test]
    fn every_robot_given_takes_its_turn() {
        let r = robots();
        let cases = generate_cases(3, 30, &r);
        for robot in &r {
            assert_eq!(cases.iter().filter(|c| &c.robot == robot).count(), 10);
        }
        assert_eq!(cases[4].robot, r[1]);
        let none = generate_cases(3, 5, &[]);
        assert!(none.iter().all(|c| c.robot == RobotChoice::Default));
        assert!(generate_cases(3, 0, &r).is_empty());
    }
}
