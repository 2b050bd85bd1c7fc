//! The controller thread (one whole-body QP a tick) and the planner thread
//! it starts, and what the tick thread and they hand each other.

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc::{channel, Receiver, Sender};
use std::sync::{Arc, Condvar, Mutex};
use std::time::Instant;

use nalgebra::Vector3;
use quadcore::control::{JointCommand, Locomotion, Measurement, Mode, PlanJob};
use quadcore::plan::motion::{MotionPlan, VelocityCommand};

/// A request to the controller thread.
pub struct Request {
    pub id: u64,
    pub m: Measurement,
    pub v: VelocityCommand,
    pub walk: bool,
}

pub struct Reply {
    pub id: u64,
    pub cmd: Result<JointCommand, String>,
    /// The loop was still in its stand-up after this tick.
    pub standing_up: bool,
    pub compute_us: f64,
    pub replanned: bool,
    /// For the log: the controller's contact forces and references, and
    /// the plan when a new one is tracked (shared, not copied).
    pub forces: [[f64; 3]; 4],
    pub com_reference: [f64; 3],
    pub zmp_reference: Option<[f64; 2]>,
    pub plan: Option<Arc<MotionPlan>>,
}

#[derive(Default)]
pub struct Shared {
    pub request: Mutex<Option<Request>>,
    pub request_cv: Condvar,
    pub reply: Mutex<Option<Reply>>,
    pub reply_cv: Condvar,
    pub quit: AtomicBool,
}

/// The planner thread: solves the jobs the controller poses, newest first
/// (a job queued behind a newer one is stale); returns its CPU seconds.
fn planner(
    robot: quadcore::model::Quadruped,
    jobs: Receiver<PlanJob>,
    plans: Sender<PlanResult>,
    rt: bool,
) -> f64 {
    if rt {
        crate::link::realtime(58);
    }
    while let Ok(mut job) = jobs.recv() {
        while let Ok(newer) = jobs.try_recv() {
            job = newer;
        }
        let t0 = Instant::now();
        let plan = job.solve(&robot);
        let solve_us = t0.elapsed().as_secs_f64() * 1e6;
        if plans.send((job.id, plan, solve_us)).is_err() {
            break;
        }
    }
    crate::link::cpu_seconds(true)
}

type PlanResult = (
    u64,
    Result<quadcore::plan::motion::MotionPlan, quadcore::plan::motion::PlanError>,
    f64,
);

/// What the controller thread leaves behind: its CPU seconds and the planner's
/// (thread CPU seconds, solve times in us).
pub struct ControllerEnd {
    pub cpu: f64,
    pub planner_cpu: f64,
    pub solve_us: Vec<f64>,
}

/// The controller thread, with the planner thread it starts.
pub fn controller(
    mut loco: Locomotion,
    shared: Arc<Shared>,
    rt: bool,
    mut stand_up: bool,
) -> ControllerEnd {
    if rt {
        crate::link::realtime(59);
    }
    loco.set_external_planning(true);
    let (job_tx, job_rx) = channel::<PlanJob>();
    let (plan_tx, plan_rx) = channel::<PlanResult>();
    let planner_thread = {
        let robot = loco.robot.clone();
        std::thread::spawn(move || planner(robot, job_rx, plan_tx, rt))
    };
    let mut solve_us = Vec::with_capacity(1 << 14);
    let end = |solve_us: Vec<f64>, job_tx: Sender<PlanJob>, t: std::thread::JoinHandle<f64>| {
        drop(job_tx);
        ControllerEnd {
            cpu: crate::link::cpu_seconds(true),
            planner_cpu: t.join().unwrap_or(f64::NAN),
            solve_us,
        }
    };
    let mut walking = false;
    loop {
        let req = {
            let mut g = shared.request.lock().unwrap_or_else(|e| e.into_inner());
            loop {
                if shared.quit.load(Ordering::SeqCst) {
                    drop(g);
                    return end(solve_us, job_tx, planner_thread);
                }
                if let Some(r) = g.take() {
                    break r;
                }
                g = shared.request_cv.wait(g).unwrap_or_else(|e| e.into_inner());
            }
        };
        if stand_up {
            // From the pose of the first measurement, whatever it is.
            loco.stand_up(&req.m);
            stand_up = false;
        }
        if req.walk && !walking {
            loco.walk(&req.m);
            walking = true;
        }
        let t0 = Instant::now();
        let mut replanned = false;
        while let Ok((id, plan, us)) = plan_rx.try_recv() {
            replanned |= loco.accept_plan(id, plan);
            if solve_us.len() < solve_us.capacity() {
                solve_us.push(us);
            }
        }
        let cmd = loco.step(&req.m, &req.v).map_err(|e| e.to_string());
        let replanned = replanned || loco.last.replanned;
        let xyz = |f: &Vector3<f64>| [f.x, f.y, f.z];
        let reply = Reply {
            id: req.id,
            cmd,
            standing_up: loco.mode() == Mode::StandUp,
            compute_us: t0.elapsed().as_secs_f64() * 1e6,
            replanned,
            forces: loco.last.forces.each_ref().map(xyz),
            com_reference: xyz(&loco.last.com_reference),
            zmp_reference: loco.last.zmp_reference.map(|z| [z.x, z.y]),
            plan: if replanned { loco.shared_plan() } else { None },
        };
        *shared.reply.lock().unwrap_or_else(|e| e.into_inner()) = Some(reply);
        shared.reply_cv.notify_all();
        // Posed after the answer went out: the planner never delays a tick.
        if let Some(job) = loco.take_plan_job() {
            let _ = job_tx.send(job);
        }
    }
}
