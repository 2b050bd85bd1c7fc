//! The 3D view's drawing resolution, lowered when frames come too slowly.
//!
//! A browser without GPU acceleration (SwiftShader: headless Chromium, a
//! blocklisted driver, a remote desktop) pays for every pixel on the CPU, in
//! our draws and in its own present and compositing: at 960x640 on two cores
//! that alone takes about 13 ms a frame. Drawing fewer pixels, scaled up by
//! the browser, keeps the view live there; a GPU never leaves full resolution.
//! The user can also fix the scale.
//!
//! Auto mode measures the frame rate over half-second windows of `frame`
//! calls: a few slow windows lower the scale one step; a long run of fast
//! windows tries the next step up, and a try that soon has to come back down
//! doubles the wait before the next (so a scale that cannot hold the rate is
//! not retried every few seconds). A lowering that does not make frames come
//! faster (the browser's compositing, not our pixels, is the bottleneck, as
//! with WebGPU on SwiftShader) is undone, and not tried again for a minute.

/// The scales auto mode steps through, full resolution first.
pub const AUTO_SCALES: [f32; 4] = [1.0, 0.85, 0.7, 0.5];
/// The smallest scale a user may fix.
pub const MIN_SCALE: f32 = 0.25;

/// Measuring window, seconds of frames.
const WINDOW_S: f64 = 0.5;
/// Below this rate a window is slow (under the 50 Hz some displays run at).
const SLOW_FPS: f64 = 48.0;
/// At or above this rate a window is fast (a 60 Hz display gives about 60).
const FAST_FPS: f64 = 57.0;
/// Consecutive slow windows before the scale is lowered.
const SLOW_WINDOWS: u32 = 3;
/// Seconds of fast windows before the first try of a higher scale.
const FIRST_RAISE_WAIT_S: f64 = 4.0;
/// The longest wait between tries.
const MAX_RAISE_WAIT_S: f64 = 64.0;
/// A lowering this soon after a raise counts the raise as failed.
const FAILED_RAISE_S: f64 = 4.0;
/// A lowering must raise the frame rate by this factor to be kept.
const LOWER_MUST_GAIN: f64 = 1.1;
/// How long lowering stays off after one that did not help.
const USELESS_LOWER_BLOCK_S: f64 = 60.0;
/// Frame intervals longer than this (a hidden tab, a debugger) are not frames
/// to judge by: they start a new window.
const MAX_FRAME_GAP_S: f64 = 0.25;

/// How the scale is chosen.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum ResolutionMode {
    /// Follows the frame rate through [`AUTO_SCALES`].
    Auto,
    /// A fixed fraction of full resolution, in `[MIN_SCALE, 1]`.
    Fixed(f32),
}

impl ResolutionMode {
    /// "auto", or a scale such as "1", "0.75" or "0.5".
    pub fn parse(s: &str) -> Result<Self, String> {
        let t = s.trim();
        if t.eq_ignore_ascii_case("auto") {
            return Ok(Self::Auto);
        }
        match t.parse::<f32>() {
            Ok(x) if (MIN_SCALE..=1.0).contains(&x) => Ok(Self::Fixed(x)),
            _ => Err(format!(
                "resolution '{s}': expected auto or a scale from {MIN_SCALE} to 1"
            )),
        }
    }
}

/// Chooses the drawing resolution from the frame intervals it is shown.
#[derive(Clone, Debug)]
pub struct ResolutionGovernor {
    mode: ResolutionMode,
    /// Index into [`AUTO_SCALES`] in auto mode.
    level: usize,
    window_s: f64,
    window_frames: u32,
    /// The first window after a change measures the change itself (a resized
    /// canvas, shaders warming up): it is not judged.
    settling: bool,
    slow_windows: u32,
    fast_s: f64,
    raise_wait_s: f64,
    /// Seconds since the last raise, while it may still turn out to fail.
    since_raise_s: Option<f64>,
    /// Sum of the frame rates of the current run of slow windows.
    slow_fps_sum: f64,
    /// After a lowering: whether it helps.
    trial: Option<LowerTrial>,
    /// Seconds left during which lowering is off.
    lower_blocked_s: f64,
}

/// A lowering on trial: the rate before it and the windows seen since.
#[derive(Clone, Copy, Debug)]
struct LowerTrial {
    from_level: usize,
    fps_before: f64,
    windows: u32,
    fps_sum: f64,
}

impl Default for ResolutionGovernor {
    fn default() -> Self {
        Self::new(ResolutionMode::Auto)
    }
}

impl ResolutionGovernor {
    pub fn new(mode: ResolutionMode) -> Self {
        Self {
            mode,
            level: 0,
            window_s: 0.0,
            window_frames: 0,
            settling: true,
            slow_windows: 0,
            fast_s: 0.0,
            raise_wait_s: FIRST_RAISE_WAIT_S,
            since_raise_s: None,
            slow_fps_sum: 0.0,
            trial: None,
            lower_blocked_s: 0.0,
        }
    }

    pub fn mode(&self) -> ResolutionMode {
        self.mode
    }

    /// Changes the mode; auto starts again from full resolution.
    pub fn set_mode(&mut self, mode: ResolutionMode) {
        *self = Self::new(mode);
    }

    /// The fraction of full resolution to draw at.
    pub fn scale(&self) -> f32 {
        match self.mode {
            ResolutionMode::Auto => AUTO_SCALES[self.level],
            ResolutionMode::Fixed(s) => s,
        }
    }

    /// Counts one frame that came `wall_dt` seconds after the previous one.
    /// Returns true when the scale changed.
    pub fn frame(&mut self, wall_dt: f64) -> bool {
        let is_interval = wall_dt.is_finite() && wall_dt > 0.0;
        if self.mode != ResolutionMode::Auto || !is_interval {
            return false;
        }
        if wall_dt > MAX_FRAME_GAP_S {
            self.window_s = 0.0;
            self.window_frames = 0;
            return false;
        }
        if let Some(t) = self.since_raise_s.as_mut() {
            *t += wall_dt;
        }
        self.lower_blocked_s = (self.lower_blocked_s - wall_dt).max(0.0);
        self.window_s += wall_dt;
        self.window_frames += 1;
        if self.window_s < WINDOW_S {
            return false;
        }
        let fps = f64::from(self.window_frames) / self.window_s;
        let length = self.window_s;
        self.window_s = 0.0;
        self.window_frames = 0;
        if std::mem::take(&mut self.settling) {
            return false;
        }
        if let Some(mut trial) = self.trial.take() {
            trial.windows += 1;
            trial.fps_sum += fps;
            if trial.windows < SLOW_WINDOWS {
                self.trial = Some(trial);
                return false;
            }
            let fps_after = trial.fps_sum / f64::from(trial.windows);
            if fps_after < LOWER_MUST_GAIN * trial.fps_before {
                self.lower_blocked_s = USELESS_LOWER_BLOCK_S;
                self.since_raise_s = None;
                return self.change(trial.from_level);
            }
        }
        if self.since_raise_s.is_some_and(|t| t > FAILED_RAISE_S) {
            // The last raise held: the next one may come as soon as the first.
            self.since_raise_s = None;
            self.raise_wait_s = FIRST_RAISE_WAIT_S;
        }
        if fps < SLOW_FPS {
            self.fast_s = 0.0;
            self.slow_windows += 1;
            self.slow_fps_sum += fps;
            if self.slow_windows >= SLOW_WINDOWS
                && self.level + 1 < AUTO_SCALES.len()
                && self.lower_blocked_s <= 0.0
            {
                if self.since_raise_s.take().is_some() {
                    self.raise_wait_s = (2.0 * self.raise_wait_s).min(MAX_RAISE_WAIT_S);
                }
                let trial = LowerTrial {
                    from_level: self.level,
                    fps_before: self.slow_fps_sum / f64::from(self.slow_windows),
                    windows: 0,
                    fps_sum: 0.0,
                };
                let changed = self.change(self.level + 1);
                self.trial = Some(trial);
                return changed;
            }
        } else {
            self.slow_windows = 0;
            self.slow_fps_sum = 0.0;
            if fps >= FAST_FPS {
                self.fast_s += length;
                if self.fast_s >= self.raise_wait_s && self.level > 0 {
                    self.since_raise_s = Some(0.0);
                    return self.change(self.level - 1);
                }
            } else {
                self.fast_s = 0.0;
            }
        }
        false
    }

    fn change(&mut self, level: usize) -> bool {
        self.level = level;
        self.settling = true;
        self.slow_windows = 0;
        self.slow_fps_sum = 0.0;
        self.fast_s = 0.0;
        self.trial = None;
        true
    }
}

/// Drawing-buffer size for a full size and a scale (at least one pixel).
pub fn scaled_size(full: (u32, u32), scale: f32) -> (u32, u32) {
    let s = |n: u32| ((n as f32 * scale).round() as u32).max(1);
    (s(full.0), s(full.1))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Feeds `seconds` of frames coming at `fps(scale)`; returns the scales
    /// seen after each change.
    fn run(g: &mut ResolutionGovernor, fps: impl Fn(f32) -> f64, seconds: f64) -> Vec<f32> {
        let mut changes = Vec::new();
        let mut t = 0.0;
        while t < seconds {
            let dt = 1.0 / fps(g.scale());
            t += dt;
            if g.frame(dt) {
                changes.push(g.scale());
            }
        }
        changes
    }

    /// A browser whose frame time is `ms_per_megapixel` per million pixels
    /// drawn (960x640 at full scale), capped by a 60 Hz display.
    fn fill_bound(ms_per_full_frame: f64) -> impl Fn(f32) -> f64 {
        move |scale| (1000.0 / (ms_per_full_frame * f64::from(scale * scale))).min(60.0)
    }

    #[test]
    fn a_fast_display_stays_at_full_resolution() {
        let mut g = ResolutionGovernor::default();
        assert!(run(&mut g, |_| 60.0, 30.0).is_empty());
        assert!(run(&mut g, |_| 52.0, 30.0).is_empty());
        assert!(run(&mut g, |_| 144.0, 30.0).is_empty());
        assert_eq!(g.scale(), 1.0);
    }

    #[test]
    fn slow_frames_lower_the_scale_step_by_step_to_the_floor() {
        let mut g = ResolutionGovernor::default();
        // 12 fps at full scale: every step helps, only the floor reaches 48 fps.
        assert_eq!(run(&mut g, fill_bound(1000.0 / 12.0), 2.5), vec![0.85]);
        assert_eq!(run(&mut g, fill_bound(1000.0 / 12.0), 20.0), vec![0.7, 0.5]);
        assert_eq!(g.scale(), *AUTO_SCALES.last().unwrap());
        // A fill-bound 25 fps page settles where it is fast enough.
        let mut g = ResolutionGovernor::default();
        assert_eq!(run(&mut g, fill_bound(40.0), 30.0), vec![0.85, 0.7]);
    }

    #[test]
    fn a_lowering_that_does_not_help_is_undone_and_not_retried_for_a_minute() {
        let mut g = ResolutionGovernor::default();
        // 30 fps whatever the scale (the browser's compositing is the bottleneck).
        assert_eq!(run(&mut g, |_| 30.0, 5.0), vec![0.85, 1.0]);
        assert!(run(&mut g, |_| 30.0, 55.0).is_empty());
        assert_eq!(run(&mut g, |_| 30.0, 10.0), vec![0.85, 1.0]);
    }

    #[test]
    fn a_raise_that_fails_waits_longer_before_the_next_try() {
        let mut g = ResolutionGovernor::default();
        let fps = |scale: f32| if scale > 0.9 { 40.0 } else { 60.0 };
        assert_eq!(run(&mut g, fps, 2.5), vec![0.85]);
        // Fast at 0.85: after the first wait (4 s and a settling window) it tries 1.0 ...
        let mut t_raise = Vec::new();
        for _ in 0..3 {
            let mut waited = 0.0f64;
            while !g.frame(1.0 / 60.0) {
                waited += 1.0 / 60.0;
                assert!(waited < 100.0);
            }
            assert_eq!(g.scale(), 1.0);
            t_raise.push(waited);
            // ... where frames are slow again, so it comes back down.
            assert_eq!(run(&mut g, fps, 2.5), vec![0.85]);
        }
        // Each failed try doubles the wait (4, 8, 16 s of fast frames, after
        // the lowering's settling and trial windows).
        assert!((4.0..6.5).contains(&t_raise[0]), "{t_raise:?}");
        assert!((t_raise[1] - t_raise[0] - 4.0).abs() < 0.6, "{t_raise:?}");
        assert!((t_raise[2] - t_raise[1] - 8.0).abs() < 0.6, "{t_raise:?}");
    }

    #[test]
    fn a_raise_that_holds_lets_the_next_come_soon() {
        let mut g = ResolutionGovernor::default();
        run(&mut g, fill_bound(40.0), 10.0);
        assert_eq!(g.scale(), 0.7);
        // The machine got faster (another tab closed): back up in two quick steps.
        assert_eq!(run(&mut g, |_| 60.0, 12.0), vec![0.85, 1.0]);
    }

    #[test]
    fn gaps_and_bad_intervals_are_not_frames() {
        let mut g = ResolutionGovernor::default();
        // A hidden tab: one frame a second for a minute.
        assert!(run(&mut g, |_| 1.0, 60.0).is_empty());
        for dt in [f64::NAN, f64::INFINITY, -0.01, 0.0] {
            assert!(!g.frame(dt));
        }
        assert_eq!(g.scale(), 1.0);
    }

    #[test]
    fn a_fixed_scale_ignores_the_frame_rate() {
        let mut g = ResolutionGovernor::new(ResolutionMode::parse("0.5").unwrap());
        assert!(run(&mut g, |_| 10.0, 20.0).is_empty());
        assert_eq!(g.scale(), 0.5);
        g.set_mode(ResolutionMode::parse(" AUTO ").unwrap());
        assert_eq!(g.scale(), 1.0);
        for bad in ["", "0.1", "1.5", "NaN", "full"] {
            assert!(ResolutionMode::parse(bad).is_err(), "{bad}");
        }
        assert_eq!(scaled_size((960, 640), 0.7), (672, 448));
        assert_eq!(scaled_size((1, 1), 0.25), (1, 1));
    }
}
