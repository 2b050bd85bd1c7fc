//! The heap set-up of `heap.rs`, tested where it applies (glibc): a
//! re-plan reuses what the one before freed. A file of its own because the
//! plan bench includes `heap.rs` as it is.

use crate::heap::keep_freed_memory;
use nalgebra::Vector2;
use quadcore::gait::{Gait, GaitPreset};
use quadcore::model::default_robot::{default_robot, DEFAULT_STANDING_JOINTS};
use quadcore::plan::motion::{plan_motion, PlannerSettings, VelocityCommand};
use quadcore::plan::verdict::settle;

/// Minor page faults of the calling thread so far.
fn page_faults() -> i64 {
    // SAFETY: getrusage writes the struct it is given, which is plain data.
    let mut usage: libc::rusage = unsafe { std::mem::zeroed() };
    let ok = unsafe { libc::getrusage(libc::RUSAGE_THREAD, &mut usage) } == 0;
    assert!(ok, "getrusage");
    usage.ru_minflt
}

#[test]
fn a_replan_reuses_the_memory_the_one_before_freed() {
    keep_freed_memory();
    let robot = default_robot();
    let gait = Gait::preset(GaitPreset::StaticWalk);
    let command = VelocityCommand {
        v: Vector2::new(0.1, 0.0),
        omega_z: 0.0,
    };
    let settings = PlannerSettings::for_robot(&robot, &DEFAULT_STANDING_JOINTS);
    let walk = settle(&robot, &DEFAULT_STANDING_JOINTS, &gait, &command, &settings)
        .expect("the static walk settles");
    let replan = || {
        plan_motion(
            &robot,
            &gait,
            &walk.start,
            &command,
            &settings,
            Some((&walk.previous, walk.shift)),
        )
        .expect("a re-plan")
    };
    replan();
    let before = page_faults();
    for _ in 0..20 {
        std::hint::black_box(replan());
    }
    // By glibc's defaults these 20 re-plans faulted in about 6700 pages
    // (the heap's top handed back, big blocks mapped afresh); kept, a few.
    // The bound leaves room for what the other test threads' allocations
    // may do to a shared arena.
    let faults = page_faults() - before;
    assert!(faults < 200, "{faults} page faults in 20 re-plans");
}
