//! The velocity command on its way from what a person asks for to what the
//! planner aims at: clamped (the loop's [`super::CommandLimits`]), rate
//! limited into the reference the walk tracks, and corrected by the integral
//! of the cycle-averaged velocity error; and the base velocity the footholds
//! react to. One type owns the state all of that needs: the reference, the
//! commanded distance, the base's recent track and the correction.

use nalgebra::{Vector2, Vector3};

use super::locomotion::Measurement;
use crate::gait::Gait;
use crate::math::heading_yaw as yaw_of;
use crate::plan::motion::{oscillating_axes, VelocityCommand};

/// Ticks of base position kept for the cycle-averaged velocity (2.56 s at 400 Hz).
const HISTORY: usize = 1024;

/// How close (m/s) the cycle-averaged command must be to the command for the
/// command to count as steady (see [`CommandShaper::update_correction`]).
const STEADY_COMMAND: f64 = 1e-3;

/// Base and command displacement over the last gait cycle.
struct CycleDisplacement {
    /// Base displacement (world, horizontal, m).
    base: Vector2<f64>,
    /// Commanded displacement (yaw frame, m).
    commanded: Vector2<f64>,
    /// Its duration (s).
    span: f64,
    /// Base yaw at its start (rad).
    yaw_at_start: f64,
}

/// How the planner's velocity correction integrates
/// ([`CommandShaper::update_correction`]): its rate (1/s), its limit as a
/// share of the commanded speed, and the least speed that share is taken of.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CorrectionGains {
    pub rate: f64,
    pub limit_share: f64,
    pub min_speed: f64,
}

/// The command-shaping state of one walk (sized once: a tick allocates nothing).
#[derive(Clone, Debug)]
pub struct CommandShaper {
    /// The command the walk tracks, moving toward the given one at the limited rate.
    reference: VelocityCommand,
    /// Time, base x, y, yaw and the commanded distance (yaw frame x, y) of the
    /// last ticks (ring buffer, newest at `head - 1`), for the velocities
    /// averaged over a gait cycle.
    history: Box<[[f64; 6]; HISTORY]>,
    head: usize,
    len: usize,
    /// Integral of the (rate-limited) command's planar velocity since walking
    /// began (yaw frame, m): what the cycle averages are compared with.
    commanded_distance: Vector2<f64>,
    /// What the planner's velocity reference adds to the command (yaw frame),
    /// the integral of the cycle-averaged velocity error.
    correction: Vector2<f64>,
}

impl Default for CommandShaper {
    fn default() -> Self {
        Self::new()
    }
}

impl CommandShaper {
    pub fn new() -> Self {
        Self {
            reference: VelocityCommand::default(),
            history: Box::new([[0.0; 6]; HISTORY]),
            head: 0,
            len: 0,
            commanded_distance: Vector2::zeros(),
            correction: Vector2::zeros(),
        }
    }

    /// A walk starts from standing: the reference from rest, no track, no correction.
    pub fn start_walk(&mut self) {
        self.len = 0;
        self.commanded_distance = Vector2::zeros();
        self.reference = VelocityCommand::default();
        self.correction = Vector2::zeros();
    }

    /// The reference at rest (standing).
    pub fn stop(&mut self) {
        self.reference = VelocityCommand::default();
    }

    /// Forgets the base's track (its averages start again from the next tick).
    pub fn forget_track(&mut self) {
        self.len = 0;
    }

    /// The command the walk tracks now.
    pub fn reference(&self) -> VelocityCommand {
        self.reference
    }

    /// The reference moved toward `command` by at most `acceleration * dt`
    /// (planar, m/s^2) and `yaw_acceleration * dt` (rad/s^2); a NaN or not
    /// positive rate leaves its part unlimited. A non-finite command passes
    /// as it is (the loop refuses it) and leaves the reference alone.
    pub fn rate_limited(
        &mut self,
        command: &VelocityCommand,
        dt: f64,
        acceleration: f64,
        yaw_acceleration: f64,
    ) -> VelocityCommand {
        if !(command.v.iter().all(|x| x.is_finite()) && command.omega_z.is_finite()) {
            return *command;
        }
        let unlimited = |a: f64| a.is_nan() || a <= 0.0;
        let r = &mut self.reference;
        let dv = command.v - r.v;
        let step = acceleration * dt;
        r.v = if unlimited(acceleration) || dv.norm() <= step {
            command.v
        } else {
            r.v + dv * (step / dv.norm())
        };
        let dw = command.omega_z - r.omega_z;
        let step = yaw_acceleration * dt;
        r.omega_z = if unlimited(yaw_acceleration) || dw.abs() <= step {
            command.omega_z
        } else {
            r.omega_z + step.copysign(dw)
        };
        *r
    }

    /// Records the base at `m` and integrates the tracked `command`.
    pub fn record(&mut self, m: &Measurement, command: &VelocityCommand, dt: f64) {
        if command.v.iter().all(|x| x.is_finite()) {
            self.commanded_distance += command.v * dt;
        }
        let c = self.commanded_distance;
        self.history[self.head] = [m.time, m.q[0], m.q[1], yaw_of(&m.q), c.x, c.y];
        self.head = (self.head + 1) % HISTORY;
        self.len = (self.len + 1).min(HISTORY);
    }

    /// Base velocity averaged over the last `cycle` (world, horizontal), or
    /// `None` before a whole cycle has been recorded.
    pub fn cycle_velocity(&self, m: &Measurement, cycle: f64) -> Option<Vector2<f64>> {
        self.cycle_displacement(m, cycle).map(|c| c.base / c.span)
    }

    /// Base displacement over the last `cycle` (world, horizontal), with
    /// the command's over the same span, or `None` before a whole cycle has
    /// been recorded.
    fn cycle_displacement(&self, m: &Measurement, cycle: f64) -> Option<CycleDisplacement> {
        for i in 1..=self.len {
            let s = self.history[(self.head + HISTORY - i) % HISTORY];
            if m.time - s[0] >= cycle - 1e-9 {
                return Some(CycleDisplacement {
                    base: Vector2::new(m.q[0] - s[1], m.q[1] - s[2]),
                    commanded: self.commanded_distance - Vector2::new(s[4], s[5]),
                    span: m.time - s[0],
                    yaw_at_start: s[3],
                });
            }
        }
        None
    }

    /// The command averaged over the last `cycle` (yaw frame): what the
    /// cycle-averaged base velocity should be. While the command ramps it
    /// lags the command by half a cycle times the ramp; comparing the
    /// average with the command itself would read that lag as an error
    /// (0.4 m/s for the 0.8 s trot ramping to 1 m/s) and wind the velocity
    /// correction up.
    pub fn cycle_command(
        &self,
        m: &Measurement,
        command: &VelocityCommand,
        cycle: f64,
    ) -> Vector2<f64> {
        self.cycle_displacement(m, cycle)
            .map(|c| c.commanded / c.span)
            .unwrap_or(command.v)
    }

    /// Integrates the cycle-averaged velocity error into the planner's
    /// velocity correction with `gains` ([`CorrectionGains`]): at its `rate`
    /// (1/s), each axis within `limit_share` of the commanded speed, or of
    /// `min_speed` where the command is
    /// slower (a walk in place drifts too, and a zero share of zero would
    /// leave it uncorrected). The average is taken in the yaw frame of the
    /// cycle's middle heading (the chord of a circular arc points there), so
    /// a walk on a curve compares like with like.
    pub fn update_correction(
        &mut self,
        m: &Measurement,
        command: &VelocityCommand,
        dt: f64,
        cycle: f64,
        gains: CorrectionGains,
    ) {
        let CorrectionGains {
            rate,
            limit_share,
            min_speed,
        } = gains;
        let Some(CycleDisplacement {
            base: d,
            commanded,
            span,
            yaw_at_start: yaw0,
        }) = self.cycle_displacement(m, cycle)
        else {
            return;
        };
        let expected = commanded / span;
        // Only a command held for a whole cycle is integrated against: while it
        // ramps, and for a cycle after, the base lags it the way any body
        // accelerated by its legs does, and integrating that lag winds the
        // correction up (the 0.8 s trot ramped to 1 m/s then overshoots to
        // 1.3 m/s and falls). The correction is for a steady shortfall.
        if (expected - command.v).norm() > STEADY_COMMAND {
            return;
        }
        let turn = (yaw_of(&m.q) - yaw0 + std::f64::consts::PI).rem_euclid(std::f64::consts::TAU)
            - std::f64::consts::PI;
        let (sn, cs) = (yaw0 + 0.5 * turn).sin_cos();
        let average = Vector2::new(cs * d.x + sn * d.y, -sn * d.x + cs * d.y) / span;
        let rate = rate * dt;
        for ax in 0..2 {
            // max / min rather than clamp: a NaN or negative limit must not panic.
            let limit = (limit_share * command.v.norm().max(min_speed)).max(0.0);
            let c = self.correction[ax] + (expected[ax] - average[ax]) * rate;
            // A non-finite command leaves no correction.
            self.correction[ax] = if c.is_finite() {
                c.max(-limit).min(limit)
            } else {
                0.0
            };
        }
    }

    /// The velocity the planner aims at, the `v_ref` of the path regularizer
    /// [2-2] and of the foothold references [2-20]: the command plus the
    /// integral of the cycle-averaged velocity error. A plan only ever aims at
    /// its own horizon, and where its ZMP constraints slow the CoM (a static
    /// walk's three-foot triangles) the footholds follow the slower base and
    /// nothing else brings the average speed back to the command.
    pub fn planner_command(&self, command: &VelocityCommand) -> VelocityCommand {
        VelocityCommand {
            v: command.v + self.correction,
            omega_z: command.omega_z,
        }
    }

    /// The base velocity the footholds' inverted-pendulum term reacts to: the
    /// measured one, except along the axes where `gait`'s own motion swings
    /// within the cycle (see [`oscillating_axes`]): there the cycle average, so
    /// the feet correct drift but do not chase the gait's natural sway (a pace
    /// crosses between its support lines at 0.5 to 0.85 m/s sideways every half
    /// cycle), with `gain` on the error.
    pub fn stepping_velocity(
        &self,
        m: &Measurement,
        command: &VelocityCommand,
        gait: &Gait,
        gain: f64,
    ) -> Vector3<f64> {
        let measured = Vector3::new(m.u[0], m.u[1], m.u[2]);
        let axes = oscillating_axes(gait);
        if !(axes[0] || axes[1]) {
            return measured;
        }
        let yaw = yaw_of(&m.q);
        let (sn, cs) = yaw.sin_cos();
        let to_yaw = |v: Vector2<f64>| Vector2::new(cs * v.x + sn * v.y, -sn * v.x + cs * v.y);
        let mut v = to_yaw(measured.xy());
        // Before a whole cycle is recorded, the command stands in for the average.
        let avg = self.cycle_velocity(m, gait.cycle).map(to_yaw);
        let expected = self.cycle_command(m, command, gait.cycle);
        for (ax, &osc) in axes.iter().enumerate() {
            if osc {
                let error = avg.map(|a| a[ax] - expected[ax]).unwrap_or(0.0);
                v[ax] = command.v[ax] + gain * error;
            }
        }
        Vector3::new(cs * v.x - sn * v.y, sn * v.x + cs * v.y, measured.z)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn at(time: f64, x: f64) -> Measurement {
        let mut q = [0.0; 19];
        q[0] = x;
        q[3] = 1.0;
        Measurement {
            time,
            q,
            u: [0.0; 18],
            contacts: [true; 4],
        }
    }

    /// The reference ramps at the given rate; a base that makes half the
    /// command winds the correction up toward the other half, held to its
    /// share of the speed.
    #[test]
    fn ramps_then_corrects_a_steady_shortfall() {
        let mut s = CommandShaper::new();
        let cmd = VelocityCommand {
            v: Vector2::new(1.0, 0.0),
            omega_z: 0.0,
        };
        let r = s.rate_limited(&cmd, 0.1, 1.0, 2.0);
        assert!((r.v.x - 0.1).abs() < 1e-12);
        for _ in 0..20 {
            s.rate_limited(&cmd, 0.1, 1.0, 2.0);
        }
        assert_eq!(s.reference().v, cmd.v);
        let dt = 0.01;
        for k in 0..400 {
            let t = k as f64 * dt;
            let m = at(t, 0.5 * t);
            s.record(&m, &cmd, dt);
            s.update_correction(
                &m,
                &cmd,
                dt,
                0.5,
                CorrectionGains {
                    rate: 0.5,
                    limit_share: 0.3,
                    min_speed: 0.0,
                },
            );
        }
        let c = s.planner_command(&cmd).v - cmd.v;
        assert!((c.x - 0.3).abs() < 1e-9, "held to 0.3 of the speed: {c}");
        assert_eq!(c.y, 0.0);
        s.start_walk();
        assert_eq!(s.planner_command(&cmd).v, cmd.v);
        assert_eq!(s.reference(), VelocityCommand::default());
    }
}
