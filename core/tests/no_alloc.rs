//! The hot paths allocate nothing once `Data` exists: counted by a global
//! allocator that tallies the allocations of the measuring thread only.

#[path = "support/alloc_count.rs"]
mod alloc_count;
use alloc_count::count;

#[test]
fn dynamics_and_kinematics_do_not_allocate() {
    use quadcore::model::default_robot::default_robot;
    use quadcore::model::{
        aba, center_of_mass, crba, nonlinear_effects, rnea, Data, FootKinematics,
    };
    let robot = default_robot();
    let model = &robot.model;
    let mut data = Data::new(model);
    let mut feet = FootKinematics::new(model);
    let mut q = vec![0.1; model.nq()];
    q[3] = 1.0;
    let n = q[3..7].iter().map(|x| x * x).sum::<f64>().sqrt();
    q[3..7].iter_mut().for_each(|x| *x /= n);
    let u = vec![0.3; model.nv()];
    let du = vec![-0.2; model.nv()];
    // Sanity: the counter does see allocations.
    assert!(count(|| drop(std::hint::black_box(vec![1u8; 16]))) >= 1);
    let n = count(|| {
        for _ in 0..10 {
            rnea(model, &mut data, &q, &u, &du);
            nonlinear_effects(model, &mut data, &q, &u);
            crba(model, &mut data, &q);
            aba(model, &mut data, &q, &u, &du);
            center_of_mass(model, &mut data, &q);
            feet.update(&robot, &mut data, &q, &u);
        }
    });
    assert_eq!(n, 0, "the hot paths allocated {n} times");
}
