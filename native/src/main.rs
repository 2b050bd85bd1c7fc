//! `quadctl`: the native command line of the quadruped locomotion stack.

mod agree;
mod bridge;
mod dynamics;
mod emulate;
mod flags;
mod gait_arg;
mod inspect;
mod keyboard;
mod link;
mod plan;
mod robot_arg;
mod sim;

use std::process::ExitCode;

const USAGE: &str = "\
quadctl: quadruped gait design and control

USAGE:
    quadctl inspect ROBOT [--json]    legs, joints, limits, masses, feet, standing height
    quadctl dynamics ROBOT            JSON lines {q, u, du} on stdin -> M, h, tau, ddu, com, feet
    quadctl plan [--robot ROBOT] [--gait PRESET|FILE.json | --link URL] [--vx V] [--vy V] [--wz W] [--state FILE.json] [--from-rest] [--json]
                                      one planned horizon and its verdict (feasible, or each reason: kind,
                                      leg, where in the cycle, by how much), then segments, polygons, CoM
                                      splines, footholds; planned moving at the command unless --from-rest;
                                      exit status 3 when the plan is infeasible
    quadctl sim [--robot ROBOT] [--gait G | --link URL] [--vx V] [--vy V] [--wz W] [--duration S] [--stand S]
                [--push T:FX,FY,FZ:DT] [--log FILE.jsonl] [--rate HZ]
                                      the closed loop in the physics plant (400 Hz control, 1 kHz physics)
    quadctl agree [--cases N] [--seed S] [--threads T] [--robots default,anymal_c,go1] [--erd DIR] [--jsonl FILE]
                                      how often the planner's verdict (feasible or not) agrees with the closed
                                      loop over N seeded gaits and commands (default 210, seed 1); --erd is the
                                      example-robot-data robots folder (default $QUADCORE_ERD_ROBOTS, else .venv's)
    quadctl emulate (--pty | --port PATH) [--robot ROBOT] [--noise] [--duration S] [--corrupt P] [--watchdog-ms MS] [--no-rt]
                                      the robot behind the serial protocol (real-time plant, watchdog);
                                      --pty prints `PTY <device>`; a JSON summary on exit (signal, stdin EOF)
    quadctl bridge --port PATH [--baud N] [--robot ROBOT] [--gait G | --link URL] [--rate HZ] [--vx V] [--vy V] [--wz W]
                [--stand S] [--duration S] [--log FILE.jsonl] [--max-missed N] [--max-error-rate R]
                [--max-tilt RAD] [--min-height M] [--joint-margin RAD] [--estop] [--no-rt]
                                      the controller over the serial link: Enable, stand, walk; keys on a
                                      terminal (w/s a/d q/e, space stop, x e-stop) or JSON lines on stdin
                                      ({\"vx\":0.3}); stops on link loss, bad frames, tilt, a fall, joint limits, Ctrl-C

ROBOT is a URDF file, or `default` for the embedded ANYmal-C-class robot.
G is a gait preset or a gait file saved by the page; --link URL takes the page's share link:
its gait and its velocity command (a --vx, --vy or --wz after it changes that part).
Conventions: q = [base position (3), quaternion w x y z (4), 12 joints in LF RF LH RH x HAA HFE KFE order];
u = [base linear velocity in the world frame (3), angular velocity in the base frame (3), 12 joint rates].
";

/// Writes to stdout; a closed pipe (`quadctl inspect | head`) is not an error.
pub(crate) fn write_stdout(text: &str) -> Result<(), String> {
    use std::io::Write;
    match std::io::stdout().lock().write_all(text.as_bytes()) {
        Err(e) if e.kind() != std::io::ErrorKind::BrokenPipe => Err(format!("writing stdout: {e}")),
        _ => Ok(()),
    }
}

fn main() -> ExitCode {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let result = match args.first().map(String::as_str) {
        Some("inspect") => inspect::run(&args[1..]),
        Some("dynamics") => dynamics::run(&args[1..]),
        Some("plan") => plan::run(&args[1..]),
        Some("sim") => sim::run(&args[1..]),
        Some("agree") => agree::run(&args[1..]),
        Some("emulate") => emulate::run(&args[1..]),
        Some("bridge") => bridge::run(&args[1..]),
        Some("-h") | Some("--help") | Some("help") => {
            print!("{USAGE}");
            Ok(())
        }
        Some(other) => Err(format!("unknown command '{other}'\n\n{USAGE}")),
        None => Err(USAGE.to_string()),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(msg) if msg == plan::INFEASIBLE => {
            eprintln!("quadctl: {msg}");
            ExitCode::from(3)
        }
        Err(msg) => {
            eprintln!("quadctl: {msg}");
            ExitCode::FAILURE
        }
    }
}
