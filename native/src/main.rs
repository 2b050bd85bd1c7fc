//! `quadctl`: the native command line of the quadruped locomotion stack.

mod agree;
mod bridge;
mod dynamics;
mod emulate;
mod flags;
mod gait_arg;
mod heap;
#[cfg(all(test, target_os = "linux", target_env = "gnu"))]
mod heap_tests;
mod inspect;
mod keyboard;
mod link;
#[cfg(feature = "live")]
mod live;
mod plan;
mod robot_arg;
mod search;
mod sim;
mod stop;
mod telemetry;

// The unit tests count allocations on the threads that ask (the recorder's
// hand-over must not allocate on a control tick).
#[cfg(test)]
#[path = "../../core/tests/support/alloc_count.rs"]
mod alloc_count;

use std::process::ExitCode;

/// A subcommand: its name, its line in the overview, its own `--help` text
/// and what runs it.
struct Subcommand {
    name: &'static str,
    summary: &'static str,
    usage: fn() -> String,
    run: fn(&[String]) -> Result<(), String>,
}

const SUBCOMMANDS: [Subcommand; 8] = [
    Subcommand {
        name: "inspect",
        summary: "legs, joints, limits, masses, feet, standing height of a robot",
        usage: inspect::usage,
        run: inspect::run,
    },
    Subcommand {
        name: "dynamics",
        summary: "JSON lines {q, u, du} on stdin -> M, h, tau, ddu, com, feet",
        usage: dynamics::usage,
        run: dynamics::run,
    },
    Subcommand {
        name: "plan",
        summary: "one planned horizon and its verdict (exit status 3 when infeasible)",
        usage: plan::usage,
        run: plan::run,
    },
    Subcommand {
        name: "sim",
        summary: "the closed loop in the physics plant (400 Hz control, 1 kHz physics)",
        usage: sim::usage,
        run: sim::run,
    },
    Subcommand {
        name: "agree",
        summary: "how often the planner's verdict agrees with the closed loop",
        usage: agree::usage,
        run: agree::run,
    },
    Subcommand {
        name: "search",
        summary: "the gait timing that walks a command with the least energy, by simulation",
        usage: search::usage,
        run: search::run,
    },
    Subcommand {
        name: "emulate",
        summary: "the robot behind the serial protocol (real-time plant, watchdog)",
        usage: emulate::usage,
        run: emulate::run,
    },
    Subcommand {
        name: "bridge",
        summary: "the controller over the serial link: Enable, stand, walk",
        usage: bridge::usage,
        run: bridge::run,
    },
];

fn usage() -> String {
    let mut s = String::from("quadctl: quadruped gait design and control\n\nUSAGE:\n");
    for c in &SUBCOMMANDS {
        s += &format!("    quadctl {:<10}{}\n", c.name, c.summary);
    }
    s += "\n\
`quadctl COMMAND --help` (or -h, or `quadctl help COMMAND`) gives a command's flags, their ranges
and defaults, and its exit status.

ROBOT is a URDF file, or `default` for the embedded ANYmal-C-class robot.
Conventions: q = [base position (3), quaternion w x y z (4), 12 joints in LF RF LH RH x HAA HFE KFE order];
u = [base linear velocity in the world frame (3), angular velocity in the base frame (3), 12 joint rates].
";
    s
}

fn is_help(arg: &str) -> bool {
    matches!(arg, "-h" | "--help")
}

/// Writes to stdout; a closed pipe (`quadctl inspect | head`) is not an error.
pub(crate) fn write_stdout(text: &str) -> Result<(), String> {
    use std::io::Write;
    match std::io::stdout().lock().write_all(text.as_bytes()) {
        Err(e) if e.kind() != std::io::ErrorKind::BrokenPipe => Err(format!("writing stdout: {e}")),
        _ => Ok(()),
    }
}

fn main() -> ExitCode {
    // Every subcommand that plans re-plans in a loop (the bridge in real
    // time); none needs its freed memory handed back while it runs.
    heap::keep_freed_memory();
    let args: Vec<String> = std::env::args().skip(1).collect();
    let find = |name: &str| SUBCOMMANDS.iter().find(|c| c.name == name);
    let result = match args.first().map(String::as_str) {
        None => Err(usage()),
        Some(first) if first == "help" || is_help(first) => match args.get(1) {
            None => crate::write_stdout(&usage()),
            Some(name) => match find(name) {
                Some(c) => crate::write_stdout(&(c.usage)()),
                None => Err(format!("help: unknown command '{name}'\n\n{}", usage())),
            },
        },
        Some(name) => match find(name) {
            // Before any flag is read: `--help` anywhere asks for the usage,
            // never for a run (nor for a robot file named `--help`).
            Some(c) if args[1..].iter().any(|a| is_help(a)) => crate::write_stdout(&(c.usage)()),
            Some(c) => (c.run)(&args[1..]),
            None => Err(format!("unknown command '{name}'\n\n{}", usage())),
        },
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
