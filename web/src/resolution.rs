//! The 3D view's drawing resolution, lowered when frames come too slowly.
//!
//! A browser without GPU acceleration (SwiftShader: headless Chromium, a
//! blocklisted driver, a remote desktop) pays for every pixel on the CPU, in
//! our draws and in its own present and compositing. Drawing fewer pixels,
//! scaled up by the browser, keeps the view at the display's rate there; a GPU
//! never leaves full resolution. The user can also fix the scale.
//!
//! Auto mode aims at 60 frames a second, measured over half-second windows of
//! `frame` calls: a few slow windows lower the scale one step; a long run of
//! fast windows tries the next step up, and a try whose first window is slow
//! comes straight back down and doubles the wait before the next (so a scale
//! that cannot hold the rate is shown for a second, and not retried every few
//! seconds). A lowering that neither speeds frames up nor reaches the aim is
//! undone and not tried again for 15 s, twice as long after each further one
//! (up to two minutes): the browser, not our pixels, sets the rate then (a
//! 50 Hz display; WebGPU on SwiftShader, bound by its compositing), unless
//! the trial was unlucky. Rates before and after a change are compared by their median
//! window, so one long frame (a garbage collection, a slow plan) does not
//! decide.

/// The scales auto mode steps through, full resolution first.
pub const AUTO_SCALES: [f32; 4] = [1.0, 0.85, 0.7, 0.5];
/// The smallest scale a user may fix.
pub const MIN_SCALE: f32 = 0.25;
/// The frame rate auto mode aims at (a 60 Hz display; faster displays are
/// not chased with lower resolutions).
pub const TARGET_FPS: f64 = 60.0;

/// Measuring window, seconds of frames.
const WINDOW_S: f64 = 0.5;
/// A window under this rate is slow (two frames of 30 missed).
const SLOW_FPS: f64 = 0.95 * TARGET_FPS;
/// A window at or above this rate is fast (no frame missed).
const FAST_FPS: f64 = 0.975 * TARGET_FPS;
/// Consecutive slow windows before the scale is lowered, and the windows a
/// lowering is judged by.
const SLOW_WINDOWS: usize = 3;
/// Seconds of fast windows before the first try of a higher scale.
const FIRST_RAISE_WAIT_S: f64 = 4.0;
/// The longest wait between tries.
const MAX_RAISE_WAIT_S: f64 = 64.0;
/// A slow window this soon after a raise counts the raise as failed.
const FAILED_RAISE_S: f64 = 4.0;
/// A lowering is kept when it raises the frame rate by this factor (or
/// reaches the aim).
const LOWER_MUST_GAIN: f64 = 1.05;
/// How long lowering stays off after one that did not help; each further
/// useless lowering doubles it (a noisy trial costs 15 s, a browser that
/// lowering never helps is tried less and less often).
const FIRST_USELESS_BLOCK_S: f64 = 15.0;
/// The longest time lowering stays off.
const MAX_USELESS_BLOCK_S: f64 = 120.0;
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
    /// The current run of slow windows' rates.
    slow: Rates,
    fast_s: f64,
    raise_wait_s: f64,
    /// Seconds since the last raise, while it may still turn out to fail.
    since_raise_s: Option<f64>,
    /// After a lowering: whether it helps.
    trial: Option<LowerTrial>,
    /// Seconds left during which lowering is off.
    lower_blocked_s: f64,
    /// How long the next useless lowering turns lowering off.
    useless_block_s: f64,
}

/// The last (up to) [`SLOW_WINDOWS`] window rates, and their median.
#[derive(Clone, Copy, Debug, Default)]
struct Rates {
    fps: [f64; SLOW_WINDOWS],
    n: usize,
}

impl Rates {
    /// Adds a window's rate, dropping the oldest when full (slow windows go
    /// on while lowering is blocked; the lowering after should judge by the
    /// latest).
    fn push(&mut self, fps: f64) {
        if self.n == SLOW_WINDOWS {
            self.fps.rotate_left(1);
            self.n -= 1;
        }
        self.fps[self.n] = fps;
        self.n += 1;
    }

    fn full(&self) -> bool {
        self.n == SLOW_WINDOWS
    }

    /// The median (the lower middle of an even count); 0 when empty.
    fn median(&self) -> f64 {
        let mut v = self.fps;
        let v = &mut v[..self.n];
        v.sort_by(f64::total_cmp);
        v.get(self.n.saturating_sub(1) / 2).copied().unwrap_or(0.0)
    }
}

/// A lowering on trial: the rate before it and the windows seen since.
#[derive(Clone, Copy, Debug)]
struct LowerTrial {
    from_level: usize,
    fps_before: f64,
    after: Rates,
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
            slow: Rates::default(),
            fast_s: 0.0,
            raise_wait_s: FIRST_RAISE_WAIT_S,
            since_raise_s: None,
            trial: None,
            lower_blocked_s: 0.0,
            useless_block_s: FIRST_USELESS_BLOCK_S,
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
            trial.after.push(fps);
            if !trial.after.full() {
                self.trial = Some(trial);
                return false;
            }
            let fps_after = trial.after.median();
            if fps_after < LOWER_MUST_GAIN * trial.fps_before && fps_after < FAST_FPS {
                self.lower_blocked_s = self.useless_block_s;
                self.useless_block_s = (2.0 * self.useless_block_s).min(MAX_USELESS_BLOCK_S);
                self.since_raise_s = None;
                return self.change(trial.from_level);
            }
            self.useless_block_s = FIRST_USELESS_BLOCK_S;
        }
        let raise_on_trial = self.since_raise_s.is_some_and(|t| t <= FAILED_RAISE_S);
        if !raise_on_trial && self.since_raise_s.take().is_some() {
            // The last raise held: the next one may come as soon as the first.
            self.raise_wait_s = FIRST_RAISE_WAIT_S;
        }
        if fps < SLOW_FPS {
            self.fast_s = 0.0;
            self.slow.push(fps);
            // A raise is judged by its first window, and undoing our own try
            // is never blocked.
            let lower = raise_on_trial || (self.slow.full() && self.lower_blocked_s <= 0.0);
            if lower && self.level + 1 < AUTO_SCALES.len() {
                if raise_on_trial {
                    self.since_raise_s = None;
                    self.raise_wait_s = (2.0 * self.raise_wait_s).min(MAX_RAISE_WAIT_S);
                }
                let trial = LowerTrial {
                    from_level: self.level,
                    fps_before: self.slow.median(),
                    after: Rates::default(),
                };
                let changed = self.change(self.level + 1);
                self.trial = Some(trial);
                return changed;
            }
        } else {
            self.slow = Rates::default();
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
        self.slow = Rates::default();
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

    /// Seconds of frames at `fps(scale)` until the scale changes.
    fn until_change(g: &mut ResolutionGovernor, fps: impl Fn(f32) -> f64) -> f64 {
        let mut t = 0.0;
        loop {
            let dt = 1.0 / fps(g.scale());
            t += dt;
            if g.frame(dt) {
                return t;
            }
            assert!(t < 600.0, "no change in 10 minutes");
        }
    }

    #[test]
    fn a_fast_display_stays_at_full_resolution() {
        let mut g = ResolutionGovernor::default();
        assert!(run(&mut g, |_| 60.0, 30.0).is_empty());
        assert!(run(&mut g, |_| 144.0, 30.0).is_empty());
        // A frame missed now and then (one in 60) is not slow.
        let mut t = 0.0;
        let mut n = 0u32;
        while t < 30.0 {
            n += 1;
            let dt = if n.is_multiple_of(60) {
                2.0 / 60.0
            } else {
                1.0 / 60.0
            };
            t += dt;
            assert!(!g.frame(dt));
        }
        assert_eq!(g.scale(), 1.0);
    }

    #[test]
    fn slow_frames_lower_the_scale_step_by_step_to_the_floor() {
        let mut g = ResolutionGovernor::default();
        // 12 fps at full scale: every step helps, none reaches the aim.
        assert_eq!(run(&mut g, fill_bound(1000.0 / 12.0), 2.5), vec![0.85]);
        assert_eq!(run(&mut g, fill_bound(1000.0 / 12.0), 20.0), vec![0.7, 0.5]);
        assert_eq!(g.scale(), *AUTO_SCALES.last().unwrap());
        // The floor is kept, however slow: there is no lower step to try.
        assert!(run(&mut g, fill_bound(1000.0 / 12.0), 60.0).is_empty());
    }

    #[test]
    fn a_fill_bound_page_reaches_the_display_rate_and_stays_there() {
        // 25 fps at full scale, 51 at 0.7, the display's 60 only at 0.5 (the
        // WebGL2 path on SwiftShader behaves like this).
        let fps = fill_bound(40.0);
        let mut g = ResolutionGovernor::default();
        assert_eq!(run(&mut g, &fps, 10.0), vec![0.85, 0.7, 0.5]);
        // Over the next two minutes it tries 0.7 again now and then, each
        // time for about a second: the frame rate stays at the display's.
        let (mut t, mut frames) = (0.0, 0u32);
        let mut raised_s = 0.0;
        while t < 120.0 {
            let dt = 1.0 / fps(g.scale());
            t += dt;
            frames += 1;
            if g.scale() > 0.5 {
                raised_s += dt;
            }
            g.frame(dt);
        }
        let mean = f64::from(frames) / t;
        assert!(mean > 59.5, "mean {mean} fps");
        assert!(
            raised_s < 6.0,
            "{raised_s} s at a scale that cannot hold 60 fps"
        );
        assert_eq!(g.scale(), 0.5);
    }

    #[test]
    fn a_lowering_that_does_not_help_is_undone_and_retried_less_and_less_often() {
        // 30 fps whatever the scale (the browser's compositing is the bottleneck),
        // and a 50 Hz display.
        for rate in [30.0, 50.0] {
            let mut g = ResolutionGovernor::default();
            assert!(until_change(&mut g, |_| rate) < 2.2);
            assert_eq!(g.scale(), 0.85, "{rate} fps");
            // Undone after its trial (settling and three windows) ...
            assert!(until_change(&mut g, |_| rate) < 2.2);
            assert_eq!(g.scale(), 1.0, "{rate} fps");
            // ... and lowering blocked for 15, 30, 60, 120, 120 s: each try
            // comes when its block ends, and goes the same way.
            for block in [15.0, 30.0, 60.0, 120.0, 120.0] {
                let t = until_change(&mut g, |_| rate);
                assert_eq!(g.scale(), 0.85, "{rate} fps");
                assert!(
                    (t - block).abs() < 0.6,
                    "{rate} fps: tried after {t} s, blocked {block} s"
                );
                assert!(until_change(&mut g, |_| rate) < 2.2);
                assert_eq!(g.scale(), 1.0, "{rate} fps");
            }
        }
    }

    #[test]
    fn a_useless_lowering_judged_by_noise_is_tried_again_soon() {
        // A noisy trial: one lowering from 0.85 seemed useless (blocked 15 s);
        // the next works, and the block after a later useless one is 15 s again.
        let mut g = ResolutionGovernor::default();
        let fps = fill_bound(40.0);
        assert_eq!(run(&mut g, &fps, 2.5), vec![0.85]);
        g.useless_block_s = 30.0;
        assert_eq!(run(&mut g, &fps, 10.0), vec![0.7, 0.5]);
        assert_eq!(g.useless_block_s, FIRST_USELESS_BLOCK_S);
    }

    #[test]
    fn one_long_frame_does_not_undo_a_lowering_that_helps() {
        // 55 fps at full scale, 60 at 0.85; one 150 ms frame (a garbage
        // collection, a slow plan) in the first window that judges 0.85
        // (a mean of the three would call the lowering useless).
        let fps = |scale: f32| if scale > 0.9 { 55.0 } else { 60.0 };
        let mut g = ResolutionGovernor::default();
        assert_eq!(run(&mut g, fps, 2.5), vec![0.85]);
        let mut stalled = false;
        let mut t = 0.0;
        while t < 20.0 {
            let dt = if !stalled && t > 0.1 {
                stalled = true;
                0.15
            } else {
                1.0 / fps(g.scale())
            };
            t += dt;
            g.frame(dt);
            // (A try of 1.0 after the wait may come and go; never a lowering undone.)
            assert!(g.scale() < 0.9 || t > 4.0, "undone at {t} s");
        }
        assert_eq!(g.scale(), 0.85);
    }

    #[test]
    fn a_failed_raise_comes_back_even_while_lowering_is_blocked() {
        // 0.85 holds 60 fps and 1.0 does not; lowering is blocked (a
        // lowering from 0.85 did not help, say).
        let fps = |scale: f32| if scale > 0.9 { 40.0 } else { 60.0 };
        let mut g = ResolutionGovernor::default();
        assert_eq!(run(&mut g, fps, 2.5), vec![0.85]);
        // As if a lowering from here had just been undone.
        g.lower_blocked_s = MAX_USELESS_BLOCK_S;
        assert!(until_change(&mut g, fps) < 10.0);
        assert_eq!(g.scale(), 1.0);
        assert!(until_change(&mut g, fps) < 1.1);
        assert_eq!(g.scale(), 0.85);
    }

    #[test]
    fn a_raise_that_fails_comes_back_at_once_and_waits_longer_before_the_next() {
        let mut g = ResolutionGovernor::default();
        let fps = |scale: f32| if scale > 0.9 { 40.0 } else { 60.0 };
        assert_eq!(run(&mut g, fps, 2.5), vec![0.85]);
        // Fast at 0.85 (counting from the lowering's settling window, 0.5 s
        // into its trial of three windows): it tries 1.0 ...
        let mut waits = Vec::new();
        let mut since_lowering = 0.5;
        for _ in 0..4 {
            let t = until_change(&mut g, fps);
            assert_eq!(g.scale(), 1.0);
            // The fast time counted starts with the trial's third window.
            waits.push(since_lowering + t - 1.5);
            // ... where the first window after settling is slow: back down.
            let shown = until_change(&mut g, fps);
            assert_eq!(g.scale(), 0.85);
            assert!(shown < 1.1, "the failed scale was shown {shown} s");
            since_lowering = 0.0;
        }
        // Each failed try doubles the wait: 4, 8, 16, 32 s of fast frames.
        for (w, want) in waits.iter().zip([4.0, 8.0, 16.0, 32.0]) {
            assert!((w - want).abs() < 0.6, "{waits:?}");
        }
    }

    #[test]
    fn a_raise_that_holds_lets_the_next_come_soon() {
        let mut g = ResolutionGovernor::default();
        run(&mut g, fill_bound(40.0), 10.0);
        assert_eq!(g.scale(), 0.5);
        // The machine got faster (another tab closed): back up in quick steps.
        assert_eq!(run(&mut g, |_| 60.0, 20.0), vec![0.7, 0.85, 1.0]);
    }

    #[test]
    fn rates_keep_the_latest_windows_and_give_their_median() {
        let mut r = Rates::default();
        assert_eq!(r.median(), 0.0);
        r.push(30.0);
        assert_eq!(r.median(), 30.0);
        r.push(50.0);
        assert_eq!(r.median(), 30.0);
        r.push(40.0);
        assert!(r.full());
        assert_eq!(r.median(), 40.0);
        // 30 drops out: 50, 40, 55.
        r.push(55.0);
        assert_eq!(r.median(), 50.0);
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
