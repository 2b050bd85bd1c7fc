//! `--flag value` command lines read one flag at a time, with the command's
//! name in every error, and the ranges numeric flags are held to. The rules
//! `plan`, `sim` and `bridge` share (the velocity command, the control rate,
//! the stand and walk times) live here once, so that a value one of them
//! takes the others take too, and `--help` prints the range that is checked.

use std::fmt;

use quadcore::control::CommandLimits;

use crate::gait_arg::GaitArg;

/// The interval a numeric flag must lie in, and its unit.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Range {
    pub lo: f64,
    pub hi: f64,
    /// `lo` itself is refused (a period of zero seconds means nothing).
    pub lo_open: bool,
    pub unit: &'static str,
}

impl Range {
    /// `[lo, hi]`.
    pub const fn closed(lo: f64, hi: f64, unit: &'static str) -> Self {
        Self {
            lo,
            hi,
            lo_open: false,
            unit,
        }
    }

    /// `(lo, hi]`.
    pub const fn above(lo: f64, hi: f64, unit: &'static str) -> Self {
        Self {
            lo,
            hi,
            lo_open: true,
            unit,
        }
    }

    /// `[-limit, limit]`.
    pub const fn symmetric(limit: f64, unit: &'static str) -> Self {
        Self::closed(-limit, limit, unit)
    }

    /// False for NaN and the infinities too.
    pub fn contains(&self, x: f64) -> bool {
        let above_lo = if self.lo_open {
            x > self.lo
        } else {
            x >= self.lo
        };
        x.is_finite() && above_lo && x <= self.hi
    }

    /// `x`, or the error naming `flag` and this range.
    pub fn check(&self, command: &str, flag: &str, x: f64) -> Result<f64, String> {
        if self.contains(x) {
            Ok(x)
        } else {
            Err(format!("{command}: {flag} must be in {self}, not {x}"))
        }
    }
}

impl fmt::Display for Range {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let open = if self.lo_open { '(' } else { '[' };
        write!(f, "{open}{}, {}]", self.lo, self.hi)?;
        if !self.unit.is_empty() {
            write!(f, " {}", self.unit)?;
        }
        Ok(())
    }
}

/// The velocity command's flags and the largest command each takes:
/// forward and lateral (m/s), yaw rate (rad/s) in the heading frame, the
/// loop's one set of limits (the page's sliders and the bridge's keys end
/// there too, and the loop clamps to it whatever it is given).
pub const COMMAND: [(&str, &str, Range); 3] = [
    (
        "--vx",
        "forward speed",
        Range::symmetric(LIMITS.forward, "m/s"),
    ),
    (
        "--vy",
        "lateral speed",
        Range::symmetric(LIMITS.lateral, "m/s"),
    ),
    (
        "--wz",
        "yaw rate",
        Range::symmetric(LIMITS.yaw_rate, "rad/s"),
    ),
];
/// The loop's one set of command limits (`quadcore::control::CommandLimits`).
const LIMITS: CommandLimits = CommandLimits::DEFAULT;

/// The control loop's rate (`sim`, `bridge`); the plant steps at 1 kHz.
pub const CONTROL_RATE: Range = Range::closed(50.0, 2000.0, "Hz");
/// Standing at zero command before walking (`sim`, `bridge`).
pub const STAND: Range = Range::closed(0.0, 3600.0, "s");
/// Walking after the stand (`sim`, `bridge`; `emulate`'s whole run).
pub const DURATION: Range = Range::closed(0.0, 3600.0, "s");
/// A serial port's speed (`emulate`, `bridge`; a pseudo-terminal ignores it).
pub const BAUD: Range = Range::closed(1200.0, 12_000_000.0, "baud");

/// The velocity command (`--vx`, `--vy`, `--wz`, or a share link's), held to
/// [`COMMAND`]: checked after all the flags are read, since `--link` sets it too.
pub fn check_command(command: &str, v: [f64; 3]) -> Result<(), String> {
    for ((flag, what, range), x) in COMMAND.iter().zip(v) {
        if !range.contains(x) {
            return Err(format!(
                "{command}: the {what} {flag} must be in {range}, not {x}"
            ));
        }
    }
    Ok(())
}

/// A run of `stand` then `duration` seconds that simulates or commands
/// something.
pub fn check_run_length(command: &str, stand: f64, duration: f64) -> Result<(), String> {
    if stand + duration > 0.0 {
        Ok(())
    } else {
        Err(format!(
            "{command}: --stand and --duration are both 0: there is nothing to run"
        ))
    }
}

/// The `--help` lines of the flags `plan`, `sim` and `bridge` share: the
/// robot, the gait and the velocity command.
pub fn robot_gait_command_help() -> String {
    let presets: Vec<&str> = quadcore::gait::GaitPreset::ALL
        .iter()
        .map(|p| p.name())
        .collect();
    let mut s = String::new();
    s += &line(
        "--robot ROBOT",
        "a URDF file, or `default` (the embedded ANYmal-C-class robot; the default)",
    );
    s += &line(
        "--gait G",
        &format!(
            "a gait preset ({}; default trot) or a gait file saved by the page",
            presets.join(", ")
        ),
    );
    s += &line(
        "--link URL",
        "the page's share link: its gait and its command (a later --vx, --vy or --wz changes that part)",
    );
    for (flag, what, range) in COMMAND {
        s += &line(
            &format!("{flag} V"),
            &format!("{what}, in {range} (default 0)"),
        );
    }
    s
}

/// What `plan`, `sim` and `bridge` walk, from the flags
/// [`robot_gait_command_help`] lists: the robot, the gait and the velocity
/// command (forward, lateral, yaw rate).
pub struct Walk {
    pub robot: String,
    pub gait: GaitArg,
    pub v: [f64; 3],
}

impl Default for Walk {
    /// The default robot trotting in place.
    fn default() -> Self {
        Self {
            robot: "default".into(),
            gait: GaitArg::Named("trot".into()),
            v: [0.0; 3],
        }
    }
}

/// The `--help` line of `--foxglove`, which `sim` and `bridge` share.
pub fn live_help() -> String {
    line(
        "--foxglove [ADDR]",
        &format!(
            "serve the MCAP log's channels live over the Foxglove WebSocket protocol on ADDR \
             (HOST:PORT or PORT; default {})",
            crate::telemetry::DEFAULT_LIVE_ADDR
        ),
    )
}

/// One flag's line in a `--help` text, its words wrapped under the
/// description's column.
pub fn line(flag: &str, what: &str) -> String {
    const INDENT: usize = 28;
    const WIDTH: usize = 100;
    let mut s = format!("    {flag:<24}");
    if s.len() > INDENT {
        s.push('\n');
        s += &" ".repeat(INDENT);
    }
    let mut column = INDENT;
    for (i, word) in what.split_whitespace().enumerate() {
        if i > 0 && column + 1 + word.len() > WIDTH {
            s.push('\n');
            s += &" ".repeat(INDENT);
            column = INDENT;
        } else if i > 0 {
            s.push(' ');
            column += 1;
        }
        s += word;
        column += word.len();
    }
    s + "\n"
}

/// Reads `args` flag by flag: `take` reads each it knows (its value from
/// `f`) and says false for one it does not, which is refused.
pub fn each<'a>(
    command: &'static str,
    args: &'a [String],
    mut take: impl FnMut(&mut Flags<'a>, &'a str) -> Result<bool, String>,
) -> Result<(), String> {
    let mut f = Flags::new(command, args);
    while let Some(flag) = f.next_flag() {
        if !take(&mut f, flag)? {
            return Err(f.unknown(flag));
        }
    }
    Ok(())
}

pub struct Flags<'a> {
    command: &'static str,
    it: std::slice::Iter<'a, String>,
    flag: &'a str,
}

impl<'a> Flags<'a> {
    pub fn new(command: &'static str, args: &'a [String]) -> Self {
        Self {
            command,
            it: args.iter(),
            flag: "",
        }
    }

    /// The next flag, if any.
    pub fn next_flag(&mut self) -> Option<&'a str> {
        self.flag = self.it.next()?.as_str();
        Some(self.flag)
    }

    /// The current flag's value.
    pub fn value(&mut self) -> Result<String, String> {
        self.it
            .next()
            .cloned()
            .ok_or_else(|| format!("{}: {} needs a value", self.command, self.flag))
    }

    /// The current flag's value when it has one (the next word is not a
    /// flag): for a flag whose value may be left out.
    pub fn optional_value(&mut self) -> Option<String> {
        let next = self.it.as_slice().first()?;
        if next.starts_with("--") {
            return None;
        }
        self.it.next().cloned()
    }

    /// The current flag's value as a number in `range`.
    pub fn number_in(&mut self, range: Range) -> Result<f64, String> {
        let v = self.value()?;
        let x = v
            .trim()
            .parse::<f64>()
            .ok()
            .filter(|x| x.is_finite())
            .ok_or_else(|| {
                format!(
                    "{}: {} must be a finite number in {range}, not '{v}'",
                    self.command, self.flag
                )
            })?;
        range.check(self.command, self.flag, x)
    }

    /// The current flag's value as the velocity command's `axis` (0 forward,
    /// 1 lateral, 2 yaw rate), held to [`COMMAND`].
    pub fn command_axis(&mut self, axis: usize) -> Result<f64, String> {
        self.number_in(COMMAND[axis].2)
    }

    /// The current flag's value as a whole number in `range`.
    pub fn whole_in(&mut self, range: Range) -> Result<u64, String> {
        let v = self.value()?;
        let n = v.trim().parse::<u64>().map_err(|_| {
            format!(
                "{}: {} must be a whole number in {range}, not '{v}'",
                self.command, self.flag
            )
        })?;
        range.check(self.command, self.flag, n as f64)?;
        Ok(n)
    }

    /// The current flag's value as any whole number of `T` (a seed).
    pub fn whole<T: std::str::FromStr>(&mut self, what: &str) -> Result<T, String> {
        let v = self.value()?;
        v.trim()
            .parse::<T>()
            .map_err(|_| format!("{}: {} takes {what}, not '{v}'", self.command, self.flag))
    }

    /// Reads `flag` (the current one) into `walk` when it is one of the
    /// flags [`Walk`] holds; false when it is not.
    pub fn walk_flag(&mut self, flag: &str, walk: &mut Walk) -> Result<bool, String> {
        match flag {
            "--robot" => walk.robot = self.value()?,
            "--gait" => walk.gait = GaitArg::Named(self.value()?),
            "--link" => (walk.gait, walk.v) = GaitArg::from_link(&self.value()?)?,
            "--vx" => walk.v[0] = self.command_axis(0)?,
            "--vy" => walk.v[1] = self.command_axis(1)?,
            "--wz" => walk.v[2] = self.command_axis(2)?,
            _ => return Ok(false),
        }
        Ok(true)
    }

    /// `--foxglove [ADDR]`'s address, checked: the current flag's value,
    /// or the default address when it has none.
    pub fn live_addr(&mut self) -> Result<String, String> {
        let addr = self
            .optional_value()
            .unwrap_or_else(|| crate::telemetry::DEFAULT_LIVE_ADDR.into());
        crate::telemetry::parse_live_addr(&addr).map_err(|e| format!("{}: {e}", self.command))?;
        Ok(addr)
    }

    /// The error for a flag the command does not know.
    pub fn unknown(&self, flag: &str) -> String {
        format!(
            "{}: unknown option '{flag}' (quadctl {} --help lists them)",
            self.command, self.command
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ranges_refuse_what_lies_outside_and_say_so() {
        let r = Range::above(0.0, 10.0, "s");
        assert!(r.contains(10.0) && r.contains(1e-9));
        for x in [0.0, -1.0, 10.5, f64::NAN, f64::INFINITY] {
            assert!(!r.contains(x), "{x}");
        }
        assert_eq!(r.to_string(), "(0, 10] s");
        let e = r.check("sim", "--stand", 1e9).unwrap_err();
        assert_eq!(e, "sim: --stand must be in (0, 10] s, not 1000000000");
    }

    #[test]
    fn the_command_limit_names_the_axis() {
        let l = CommandLimits::DEFAULT;
        assert!(check_command("plan", [l.forward, -l.lateral, l.yaw_rate]).is_ok());
        let e = check_command("sim", [0.0, 0.0, -1.1 * l.yaw_rate]).unwrap_err();
        assert!(e.contains("--wz") && e.contains("[-1, 1] rad/s"), "{e}");
        let e = check_command("sim", [0.0, 0.6, 0.0]).unwrap_err();
        assert!(e.contains("--vy") && e.contains("[-0.5, 0.5] m/s"), "{e}");
        assert!(check_command("sim", [f64::NAN, 0.0, 0.0]).is_err());
    }

    /// The bridge's keys and JSON lines reach exactly the command every
    /// subcommand accepts: the loop's limits, no more, no less.
    #[test]
    fn the_bridge_keys_stay_within_the_command_limit() {
        for (limit, (_, _, range)) in crate::keyboard::LIMIT.iter().zip(COMMAND) {
            assert!(range.contains(*limit) && range.contains(-limit));
            assert!(!range.contains(limit * 1.01));
        }
    }
}
