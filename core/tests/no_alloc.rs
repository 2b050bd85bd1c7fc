//! The hot paths allocate nothing once `Data` exists: counted by a global
//! allocator that tallies the allocations of the measuring thread only.

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::sync::atomic::{AtomicUsize, Ordering};

struct Counting;

static ALLOCATIONS: AtomicUsize = AtomicUsize::new(0);

thread_local! {
    static COUNTING: Cell<bool> = const { Cell::new(false) };
}

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        if COUNTING.with(|c| c.get()) {
            ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
        }
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        if COUNTING.with(|c| c.get()) {
            ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
        }
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

fn count<F: FnMut()>(mut f: F) -> usize {
    let before = ALLOCATIONS.load(Ordering::Relaxed);
    COUNTING.with(|c| c.set(true));
    f();
    COUNTING.with(|c| c.set(false));
    ALLOCATIONS.load(Ordering::Relaxed) - before
}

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
