//! Swing-leg trajectories (docs/ALGORITHMS.md section 5).
//!
//! A swing goes from the liftoff position `p0` at time `t0` to the target
//! foothold `p1` at the touchdown time `t1`, with zero velocity and zero
//! acceleration at both ends, all in the world frame.
//!
//! - Horizontal (x, y): one quintic per axis, the minimum-jerk rest-to-rest
//!   profile, so the foot moves on the straight line from `p0` to `p1`.
//! - Vertical (z): two quintic pieces, up from `z0` to the apex
//!   `max(z0, z1) + apex_height` at mid-swing `(t0 + t1) / 2` and down to `z1`,
//!   each rest-to-rest (zero vertical velocity and acceleration at the apex
//!   too). Each piece is monotone, so the apex is the highest point and it is
//!   reached exactly at mid-swing.
//! - Touchdown speed: [`SwingTrajectory::with_touchdown_speed`] ends the
//!   descent at `z1` moving down at that speed (zero acceleration) instead of
//!   at rest; the seed's rest-to-rest swing (docs/ALGORITHMS.md 5.2) is speed 0 (what
//!   [`SwingTrajectory::new`] plans). A foot that comes to rest on its target
//!   reaches the last millimetre over the last ~10 ms of the swing, so a
//!   millimetre of tracking error or contact margin moves the touchdown by that
//!   much; landing at a speed `v`, a height error `e` moves it by `e / v`.
//!
//! [`SwingTrajectory::retarget`] moves the foothold (and the touchdown time)
//! during the swing: it re-plans the horizontal quintics from the current
//! state `(p, v, a)` to the new target, and the vertical part the same way
//! (up to the new apex then down while the foot is still rising, straight down
//! once it is past the apex). Each new piece starts from the state the old
//! plan has at that instant, so position, velocity and acceleration are
//! continuous. The earlier part of the swing stays as it was, so `eval` of a
//! past time still gives what the foot did then.
//!
//! Off-nominal touchdown:
//! - early: [`SwingTrajectory::touchdown_early`] marks the swing done at the
//!   contact time; from then on `eval` holds the contact position at rest;
//! - late: without contact the foot holds `p1` at rest after `t1`, unless
//!   [`SwingTrajectory::extend_downward`] was called: then it keeps moving down
//!   at a small constant speed (reached and left through smooth ramps, so the
//!   acceleration stays continuous) down to a maximum depth, while the
//!   controller searches for the ground. With a touchdown speed the descent
//!   starts at that speed, at `t1`, so the foot keeps moving down through the
//!   planned touchdown without stopping.
//!
//! Times are absolute (the caller's clock, seconds). Outside `[t0, t1]` the
//! trajectory is clamped: before `t0` the foot is at `p0` at rest. A NaN time
//! evaluates as "before the swing" (`p0` at rest), never as a panic.

use nalgebra::Vector3;

/// Shortest allowed swing (and shortest remaining time after a re-target), s.
pub const MIN_SWING_DURATION: f64 = 1e-3;
/// Largest accepted absolute coordinate, m; beyond it the input is absurd.
pub const MAX_COORDINATE: f64 = 1e6;
/// Largest accepted apex height above the higher end point, m.
pub const MAX_APEX_HEIGHT: f64 = 10.0;
/// Largest accepted absolute time, s.
pub const MAX_TIME: f64 = 1e9;
/// Duration of each smooth speed ramp of the late-touchdown descent, s.
pub const LATE_DESCENT_RAMP: f64 = 0.05;
/// Largest accepted touchdown speed, m/s.
pub const MAX_TOUCHDOWN_SPEED: f64 = 10.0;
/// A late descent asked for within this time after the planned touchdown
/// still starts at it (at the touchdown speed); later, it starts when asked.
pub const DESCENT_CATCH_UP: f64 = 0.01;

/// Position, velocity and acceleration of the foot (world frame).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SwingPoint {
    pub p: Vector3<f64>,
    pub v: Vector3<f64>,
    pub a: Vector3<f64>,
}

impl SwingPoint {
    fn at_rest(p: Vector3<f64>) -> Self {
        Self {
            p,
            v: Vector3::zeros(),
            a: Vector3::zeros(),
        }
    }
}

/// Why a swing could not be planned or changed.
#[derive(Clone, Debug, PartialEq)]
pub enum SwingError {
    /// A NaN or infinite number in the named input.
    NonFinite(&'static str),
    /// A number beyond the accepted range ([`MAX_COORDINATE`], [`MAX_TIME`],
    /// [`MAX_APEX_HEIGHT`]), or a negative apex height / descent rate.
    OutOfRange(&'static str),
    /// The touchdown is not at least [`MIN_SWING_DURATION`] after the start
    /// (liftoff, or the re-target time).
    TooShort { start: f64, touchdown: f64 },
    /// The swing is over (touched down, or past its touchdown time): it cannot
    /// be re-targeted any more.
    Finished,
}

impl std::fmt::Display for SwingError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            SwingError::NonFinite(what) => write!(f, "non-finite swing input: {what}"),
            SwingError::OutOfRange(what) => write!(f, "swing input out of range: {what}"),
            SwingError::TooShort { start, touchdown } => write!(
                f,
                "touchdown at {touchdown} s is not at least {MIN_SWING_DURATION} s after {start} s"
            ),
            SwingError::Finished => write!(f, "the swing is already over"),
        }
    }
}

impl std::error::Error for SwingError {}

/// One quintic in local time `tau = t - start`: `sum c[i] tau^i`, valid from
/// `start` until the next piece starts.
#[derive(Clone, Copy, Debug)]
struct Piece {
    start: f64,
    c: [f64; 6],
}

impl Piece {
    /// The quintic from `(p0, v0, a0)` at `start` to `(p1, 0, 0)` at `start + dur`.
    fn to_rest(start: f64, dur: f64, p0: f64, v0: f64, a0: f64, p1: f64) -> Self {
        Self::to_state(start, dur, p0, v0, a0, p1, 0.0)
    }

    /// The quintic from `(p0, v0, a0)` at `start` to `(p1, v1, 0)` at `start + dur`.
    fn to_state(start: f64, dur: f64, p0: f64, v0: f64, a0: f64, p1: f64, v1: f64) -> Self {
        let (t, d) = (dur, p1 - p0);
        let (t2, t3) = (t * t, t * t * t);
        Self {
            start,
            c: [
                p0,
                v0,
                0.5 * a0,
                (20.0 * d - (8.0 * v1 + 12.0 * v0) * t - 3.0 * a0 * t2) / (2.0 * t3),
                (-30.0 * d + (14.0 * v1 + 16.0 * v0) * t + 3.0 * a0 * t2) / (2.0 * t3 * t),
                (12.0 * d - 6.0 * (v1 + v0) * t - a0 * t2) / (2.0 * t3 * t2),
            ],
        }
    }

    /// (position, velocity, acceleration) at absolute time `t`.
    fn eval(&self, t: f64) -> (f64, f64, f64) {
        let s = t - self.start;
        let c = &self.c;
        let p = c[0] + s * (c[1] + s * (c[2] + s * (c[3] + s * (c[4] + s * c[5]))));
        let v = c[1] + s * (2.0 * c[2] + s * (3.0 * c[3] + s * (4.0 * c[4] + s * 5.0 * c[5])));
        let a = 2.0 * c[2] + s * (6.0 * c[3] + s * (12.0 * c[4] + s * 20.0 * c[5]));
        (p, v, a)
    }
}

/// The pieces of one trajectory, sorted by start, never empty, stored inline:
/// a swing is re-aimed at every re-plan and starts at every liftoff, on the
/// control tick, which must not allocate. When full, the oldest piece goes
/// (the trajectory before the second-oldest start then reads that one; a swing
/// lasts a few re-plans, so only a long one re-aimed often loses any).
#[derive(Clone, Copy, Debug)]
struct Pieces<P: Copy> {
    items: [P; MAX_PIECES],
    len: usize,
}

/// Pieces kept per axis group: the start, then up to two per re-aim (every
/// 50 ms re-plan), which a swing of 0.4 s with pieces cut at each re-aim stays
/// well within.
const MAX_PIECES: usize = 16;

impl<P: Copy> Pieces<P> {
    fn new(first: P) -> Self {
        Self {
            items: [first; MAX_PIECES],
            len: 1,
        }
    }

    fn as_slice(&self) -> &[P] {
        &self.items[..self.len]
    }

    fn push(&mut self, p: P) {
        if self.len == MAX_PIECES {
            self.items.rotate_left(1);
            self.len -= 1;
        }
        self.items[self.len] = p;
        self.len += 1;
    }

    fn last_mut(&mut self) -> &mut P {
        &mut self.items[self.len - 1]
    }

    /// The piece in force at `t` (the first one before its start).
    fn at(&self, t: f64, start: impl Fn(&P) -> f64) -> &P {
        let s = self.as_slice();
        s.iter().rev().find(|p| start(p) <= t).unwrap_or(&s[0])
    }

    /// Keeps the pieces that start before `t`; the caller pushes the
    /// replacement at once (the list may be empty until then).
    fn truncate_from(&mut self, t: f64, start: impl Fn(&P) -> f64) {
        self.len = self.as_slice().iter().take_while(|p| start(p) < t).count();
    }
}

/// Late-touchdown search: straight down after `start` with a smooth
/// trapezoidal speed profile from `v0` to the top speed `rate` down to `depth`
/// below `p1`.
#[derive(Clone, Copy, Debug)]
struct Descent {
    start: f64,
    /// Downward speed at `start` (the swing's touchdown speed, or 0).
    v0: f64,
    rate: f64,
    depth: f64,
}

impl Descent {
    /// (depth below p1, downward speed, downward acceleration) at `t`.
    fn eval(&self, t: f64) -> (f64, f64, f64) {
        // Ramp duration r; the two ramps cover (v0 / 2 + rate) r together, so a
        // short depth lowers the top speed instead of shortening the ramps (and
        // the descent goes at least v0 r / 2 deep, slowing from v0 to rest).
        let r = LATE_DESCENT_RAMP;
        let v0 = self.v0;
        let rate = self.rate.min(self.depth / r - 0.5 * v0).max(0.0);
        if rate <= 0.0 && v0 <= 0.0 {
            return (0.0, 0.0, 0.0);
        }
        let up = 0.5 * r * (v0 + rate);
        let down = 0.5 * r * rate;
        let cruise = if rate > 0.0 {
            ((self.depth - up - down) / rate).max(0.0)
        } else {
            0.0
        };
        let total = up + rate * cruise + down;
        let s = t - self.start;
        // Smoothstep ramp from speed a to b: a + (b - a) (3x^2 - 2x^3), x in [0, 1].
        let ramp = |x: f64, a: f64, b: f64| {
            (
                r * (a * x + (b - a) * (x * x * x - 0.5 * x * x * x * x)),
                a + (b - a) * (3.0 * x * x - 2.0 * x * x * x),
                (b - a) / r * (6.0 * x - 6.0 * x * x),
            )
        };
        if s.is_nan() || s <= 0.0 {
            (0.0, v0, 0.0)
        } else if s < r {
            ramp(s / r, v0, rate)
        } else if s < r + cruise {
            (up + rate * (s - r), rate, 0.0)
        } else if s < 2.0 * r + cruise {
            // Mirror image of a ramp from rest about the end of the descent.
            let (d, v, a) = ramp((2.0 * r + cruise - s) / r, 0.0, rate);
            (total - d, v, -a)
        } else {
            (total, 0.0, 0.0)
        }
    }
}

/// A swing-foot trajectory; see the module documentation.
#[derive(Clone, Debug)]
pub struct SwingTrajectory {
    p0: Vector3<f64>,
    t0: f64,
    p1: Vector3<f64>,
    t1: f64,
    apex_height: f64,
    /// Downward foot speed at the planned touchdown (0: at rest).
    touchdown_speed: f64,
    /// Time at which the current plan reaches its apex (past it: descending).
    t_apex: f64,
    /// x and y pieces share their start times.
    horizontal: Pieces<[Piece; 2]>,
    vertical: Pieces<Piece>,
    touchdown: Option<(f64, Vector3<f64>)>,
    descent: Option<Descent>,
}

fn check_vec(v: &Vector3<f64>, what: &'static str) -> Result<(), SwingError> {
    if !v.iter().all(|x| x.is_finite()) {
        return Err(SwingError::NonFinite(what));
    }
    if v.amax() > MAX_COORDINATE {
        return Err(SwingError::OutOfRange(what));
    }
    Ok(())
}

fn check_time(t: f64, what: &'static str) -> Result<(), SwingError> {
    if !t.is_finite() {
        return Err(SwingError::NonFinite(what));
    }
    if t.abs() > MAX_TIME {
        return Err(SwingError::OutOfRange(what));
    }
    Ok(())
}

impl SwingTrajectory {
    /// Plans the swing from `p0` at `t0` to `p1` at `t1`, with the apex
    /// `apex_height` above the higher of the two end points.
    ///
    /// Errors: non-finite or absurd numbers, a negative apex height, or
    /// `t1 <= t0 + MIN_SWING_DURATION`.
    pub fn new(
        p0: Vector3<f64>,
        t0: f64,
        p1: Vector3<f64>,
        t1: f64,
        apex_height: f64,
    ) -> Result<Self, SwingError> {
        check_vec(&p0, "liftoff position")?;
        check_vec(&p1, "target foothold")?;
        check_time(t0, "liftoff time")?;
        check_time(t1, "touchdown time")?;
        if !apex_height.is_finite() {
            return Err(SwingError::NonFinite("apex height"));
        }
        if !(0.0..=MAX_APEX_HEIGHT).contains(&apex_height) {
            return Err(SwingError::OutOfRange("apex height"));
        }
        if t1 <= t0 + MIN_SWING_DURATION {
            return Err(SwingError::TooShort {
                start: t0,
                touchdown: t1,
            });
        }
        let dur = t1 - t0;
        let t_apex = t0 + 0.5 * dur;
        let z_apex = p0.z.max(p1.z) + apex_height;
        let horizontal = Pieces::new([
            Piece::to_rest(t0, dur, p0.x, 0.0, 0.0, p1.x),
            Piece::to_rest(t0, dur, p0.y, 0.0, 0.0, p1.y),
        ]);
        let mut vertical = Pieces::new(Piece::to_rest(t0, t_apex - t0, p0.z, 0.0, 0.0, z_apex));
        vertical.push(Piece::to_rest(t_apex, t1 - t_apex, z_apex, 0.0, 0.0, p1.z));
        Ok(Self {
            p0,
            t0,
            p1,
            t1,
            apex_height,
            touchdown_speed: 0.0,
            t_apex,
            horizontal,
            vertical,
            touchdown: None,
            descent: None,
        })
    }

    /// The same swing ending at its target moving down at `speed` (m/s, zero
    /// acceleration) instead of at rest; re-targets keep that speed, and a late
    /// descent starts from it (see the module documentation). Errors on a
    /// non-finite, negative or absurd speed ([`MAX_TOUCHDOWN_SPEED`]).
    pub fn with_touchdown_speed(mut self, speed: f64) -> Result<Self, SwingError> {
        if !speed.is_finite() {
            return Err(SwingError::NonFinite("touchdown speed"));
        }
        if !(0.0..=MAX_TOUCHDOWN_SPEED).contains(&speed) {
            return Err(SwingError::OutOfRange("touchdown speed"));
        }
        self.touchdown_speed = speed;
        // The descent piece is the last vertical one (new: there is no other).
        let last = self.vertical.last_mut();
        let (z, v, a) = last.eval(last.start);
        *last = Piece::to_state(last.start, self.t1 - last.start, z, v, a, self.p1.z, -speed);
        Ok(self)
    }

    /// Downward speed at the planned touchdown (m/s).
    pub fn touchdown_speed(&self) -> f64 {
        self.touchdown_speed
    }

    pub fn liftoff_position(&self) -> Vector3<f64> {
        self.p0
    }

    pub fn liftoff_time(&self) -> f64 {
        self.t0
    }

    /// The current target foothold.
    pub fn target(&self) -> Vector3<f64> {
        self.p1
    }

    /// The current planned touchdown time.
    pub fn touchdown_time(&self) -> f64 {
        self.t1
    }

    pub fn apex_height(&self) -> f64 {
        self.apex_height
    }

    /// The apex level `max(z0, z1) + apex_height` of the current target.
    pub fn apex_z(&self) -> f64 {
        self.p0.z.max(self.p1.z) + self.apex_height
    }

    /// Time of the apex of the current plan.
    pub fn apex_time(&self) -> f64 {
        self.t_apex
    }

    /// The contact (time, position) recorded by [`Self::touchdown_early`].
    pub fn contact(&self) -> Option<(f64, Vector3<f64>)> {
        self.touchdown
    }

    /// Whether the swing is over at `t`: contact reported at or before `t`, or
    /// past the planned touchdown without a late descent in progress.
    pub fn is_finished(&self, t: f64) -> bool {
        if let Some((tc, _)) = self.touchdown {
            return t >= tc;
        }
        match self.descent {
            Some(_) => false,
            None => t >= self.t1,
        }
    }

    /// The nominal plan (no contact, no late descent) at `t`.
    fn eval_plan(&self, t: f64) -> SwingPoint {
        if t.is_nan() || t <= self.t0 {
            return SwingPoint::at_rest(self.p0);
        }
        if t >= self.t1 {
            return SwingPoint::at_rest(self.p1);
        }
        let [hx, hy] = self.horizontal.at(t, |h| h[0].start);
        let (x, vx, ax) = hx.eval(t);
        let (y, vy, ay) = hy.eval(t);
        let (z, vz, az) = self.vertical.at(t, |p| p.start).eval(t);
        SwingPoint {
            p: Vector3::new(x, y, z),
            v: Vector3::new(vx, vy, vz),
            a: Vector3::new(ax, ay, az),
        }
    }

    /// Foot position, velocity and acceleration at time `t` (see the module
    /// documentation for the behaviour outside the swing).
    pub fn eval(&self, t: f64) -> SwingPoint {
        if let Some((tc, pc)) = self.touchdown {
            if t >= tc {
                return SwingPoint::at_rest(pc);
            }
        }
        match self.descent {
            Some(d) if t > d.start => {
                let (depth, speed, acc) = d.eval(t);
                SwingPoint {
                    p: self.p1 - Vector3::z() * depth,
                    v: -Vector3::z() * speed,
                    a: -Vector3::z() * acc,
                }
            }
            _ => self.eval_plan(t),
        }
    }

    /// Moves the target foothold to `new_target` and the touchdown to `new_t1`
    /// from `t_now` on, keeping position, velocity and acceleration continuous
    /// at `t_now` and ending at rest at the new target.
    ///
    /// Horizontal: the quintics from the current `(p, v, a)` to the new target.
    /// Vertical: while the foot is still rising (before the current apex
    /// time), a quintic from the current state up to the new apex level
    /// `max(z0, z1') + apex_height` at rest, at time
    /// `max((t0 + new_t1) / 2, t_now + (new_t1 - t_now) / 3)` (mid-swing of
    /// the new swing unless that is too close), then down to `z1'`; if the
    /// foot is already past the apex, or already above the new apex level,
    /// one quintic straight to `z1'` at rest. A `t_now` before `t0` plans as if
    /// at `t0`. A late descent set before is cancelled.
    ///
    /// Errors (and the trajectory is left unchanged): non-finite or absurd
    /// input, the swing is finished (contact, or `t_now >= t1`), or
    /// `new_t1 <= t_now + MIN_SWING_DURATION`.
    pub fn retarget(
        &mut self,
        t_now: f64,
        new_target: Vector3<f64>,
        new_t1: f64,
    ) -> Result<(), SwingError> {
        check_time(t_now, "re-target time")?;
        check_time(new_t1, "new touchdown time")?;
        check_vec(&new_target, "new target foothold")?;
        if self.is_finished(t_now) || t_now >= self.t1 {
            return Err(SwingError::Finished);
        }
        let t_now = t_now.max(self.t0);
        if new_t1 <= t_now + MIN_SWING_DURATION {
            return Err(SwingError::TooShort {
                start: t_now,
                touchdown: new_t1,
            });
        }
        let now = self.eval_plan(t_now);
        let dur = new_t1 - t_now;
        self.horizontal.truncate_from(t_now, |p| p[0].start);
        self.horizontal.push([
            Piece::to_rest(t_now, dur, now.p.x, now.v.x, now.a.x, new_target.x),
            Piece::to_rest(t_now, dur, now.p.y, now.v.y, now.a.y, new_target.y),
        ]);

        let z_apex = self.p0.z.max(new_target.z) + self.apex_height;
        let rising = t_now < self.t_apex;
        self.vertical.truncate_from(t_now, |p| p.start);
        if rising && now.p.z < z_apex {
            let t_apex = (0.5 * (self.t0 + new_t1)).max(t_now + dur / 3.0);
            self.vertical.push(Piece::to_rest(
                t_now,
                t_apex - t_now,
                now.p.z,
                now.v.z,
                now.a.z,
                z_apex,
            ));
            self.vertical.push(Piece::to_state(
                t_apex,
                new_t1 - t_apex,
                z_apex,
                0.0,
                0.0,
                new_target.z,
                -self.touchdown_speed,
            ));
            self.t_apex = t_apex;
        } else {
            self.vertical.push(Piece::to_state(
                t_now,
                dur,
                now.p.z,
                now.v.z,
                now.a.z,
                new_target.z,
                -self.touchdown_speed,
            ));
            self.t_apex = self.t_apex.min(t_now);
        }
        self.p1 = new_target;
        self.t1 = new_t1;
        self.descent = None;
        Ok(())
    }

    /// Early touchdown: contact detected at `t`. From `t` on, `eval` holds the
    /// position the trajectory had at `t`, at rest. A contact reported earlier
    /// is kept; a non-finite `t` is ignored. Returns the contact position.
    pub fn touchdown_early(&mut self, t: f64) -> Vector3<f64> {
        if let Some((_, pc)) = self.touchdown {
            return pc;
        }
        if !t.is_finite() {
            return self.eval(self.t1).p;
        }
        let p = self.eval(t).p;
        self.touchdown = Some((t, p));
        p
    }

    /// Late touchdown: no contact by `t1`. From `max(t_now, t1)` on, the foot
    /// moves straight down from `p1` at `rate` (m/s, reached through a
    /// [`LATE_DESCENT_RAMP`] smooth ramp) until it is `max_depth` below `p1`,
    /// where it stops (again through a smooth ramp) and holds, or until
    /// [`Self::touchdown_early`] reports the contact. Velocity and acceleration
    /// stay continuous. With a touchdown speed, a descent asked for by
    /// `t1 + DESCENT_CATCH_UP` starts at `t1` from that speed (the foot does
    /// not stop at `p1`). Errors on non-finite, negative or absurd numbers, or
    /// if the contact was already reported.
    pub fn extend_downward(
        &mut self,
        t_now: f64,
        rate: f64,
        max_depth: f64,
    ) -> Result<(), SwingError> {
        check_time(t_now, "descent start time")?;
        if !rate.is_finite() || !max_depth.is_finite() {
            return Err(SwingError::NonFinite("descent rate or depth"));
        }
        if !(0.0..=100.0).contains(&rate) || !(0.0..=MAX_APEX_HEIGHT).contains(&max_depth) {
            return Err(SwingError::OutOfRange("descent rate or depth"));
        }
        if self.touchdown.is_some() {
            return Err(SwingError::Finished);
        }
        // A descent already running keeps its start (moving it would jump).
        let (start, v0) = match self.descent {
            Some(d) if t_now > d.start => (d.start, d.v0),
            // Moving at touchdown, the foot goes on down from the touchdown on.
            _ if self.touchdown_speed > 0.0 && t_now <= self.t1 + DESCENT_CATCH_UP => {
                (self.t1, self.touchdown_speed)
            }
            _ => (t_now.max(self.t1), 0.0),
        };
        self.descent = Some(Descent {
            start,
            v0,
            rate,
            depth: max_depth,
        });
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn swing() -> SwingTrajectory {
        SwingTrajectory::new(
            Vector3::new(0.1, -0.2, 0.0),
            1.0,
            Vector3::new(0.3, -0.1, 0.05),
            1.4,
            0.08,
        )
        .unwrap()
    }

    #[test]
    fn quintic_piece_meets_its_end_conditions() {
        let p = Piece::to_rest(2.0, 0.7, 0.3, -1.2, 4.0, -0.5);
        let (x0, v0, a0) = p.eval(2.0);
        let (x1, v1, a1) = p.eval(2.7);
        assert!((x0 - 0.3).abs() < 1e-14 && (v0 + 1.2).abs() < 1e-14 && (a0 - 4.0).abs() < 1e-14);
        assert!((x1 + 0.5).abs() < 1e-12 && v1.abs() < 1e-11 && a1.abs() < 1e-10);
    }

    #[test]
    fn apex_at_mid_swing_and_clamping() {
        let s = swing();
        let mid = s.eval(1.2);
        assert!((mid.p.z - 0.13).abs() < 1e-12);
        assert!(mid.v.z.abs() < 1e-12);
        assert_eq!(s.eval(0.0).p, s.liftoff_position());
        assert_eq!(s.eval(f64::NAN).p, s.liftoff_position());
        assert_eq!(s.eval(5.0).p, s.target());
        assert!(s.is_finished(1.4) && !s.is_finished(1.3));
    }

    #[test]
    fn touchdown_speed_lands_moving_and_the_descent_goes_on_from_it() {
        let mut s = swing().with_touchdown_speed(0.3).unwrap();
        let td = s.eval(1.4 - 1e-9);
        assert!((td.p - s.target()).norm() < 1e-9);
        assert!(
            (td.v.z + 0.3).abs() < 1e-6 && td.v.xy().norm() < 1e-6,
            "{:?}",
            td.v
        );
        // Still the highest point at mid-swing, and monotone down after it.
        assert!((s.eval(1.2).p.z - 0.13).abs() < 1e-12);
        let mut z = s.eval(1.2).p.z;
        for k in 1..=200 {
            let zk = s.eval(1.2 + 0.001 * k as f64).p.z;
            assert!(zk <= z + 1e-12);
            z = zk;
        }
        // Asked for a tick after the touchdown, the descent starts at it, at that speed.
        s.extend_downward(1.4025, 0.3, 0.04).unwrap();
        let h = 1e-6;
        for k in 0..100 {
            let t = 1.3 + k as f64 * 0.002;
            let (m, c, p) = (s.eval(t - h), s.eval(t), s.eval(t + h));
            assert!(((p.p - m.p) / (2.0 * h) - c.v).norm() < 1e-5, "{t}");
            assert!(((p.v - m.v) / (2.0 * h) - c.a).norm() < 1e-2, "{t}");
        }
        assert!((s.eval(10.0).p.z - (0.05 - 0.04)).abs() < 1e-12);
        // Re-targets keep the speed.
        let mut r = swing().with_touchdown_speed(0.3).unwrap();
        r.retarget(1.1, Vector3::new(0.35, -0.1, 0.05), 1.45)
            .unwrap();
        assert!((r.eval(1.45 - 1e-9).v.z + 0.3).abs() < 1e-6);
        assert!(swing().with_touchdown_speed(f64::NAN).is_err());
        assert!(swing().with_touchdown_speed(-0.1).is_err());
    }

    #[test]
    fn late_descent_is_smooth_and_bounded() {
        let mut s = swing();
        s.extend_downward(1.0, 0.1, 0.03).unwrap();
        let at = |s: &SwingTrajectory, t: f64| s.eval(t);
        assert!((at(&s, 1.4).p - s.target()).norm() < 1e-12);
        let h = 1e-6;
        for k in 1..200 {
            let t = 1.4 + k as f64 * 0.003;
            let (m, c, p) = (at(&s, t - h), at(&s, t), at(&s, t + h));
            assert!(((p.p - m.p) / (2.0 * h) - c.v).norm() < 1e-6);
            assert!(((p.v - m.v) / (2.0 * h) - c.a).norm() < 1e-4);
            assert!(c.p.z <= s.target().z + 1e-12 && c.p.z >= s.target().z - 0.03 - 1e-12);
        }
        assert!((at(&s, 10.0).p.z - (0.05 - 0.03)).abs() < 1e-12);
        assert!(!s.is_finished(3.0));
        let pc = s.touchdown_early(1.5);
        assert!(s.is_finished(1.5));
        assert_eq!(at(&s, 2.0).p, pc);
    }
}
