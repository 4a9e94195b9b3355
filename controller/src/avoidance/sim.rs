//! A closed-loop simulation harness (no I/O, injected clock): the inner
//! loop of each task coordinate is `G(s) = b/(s² + a·s + b)` (docs/method.md §7),
//! the avoidance controller closes the outer loop, and the paper's
//! Simulations 1 and 2 and the orientation run of its Fig. 15c
//! (docs/method.md §9) are canned drivers over it.
//!
//! Time is a step counter times Δt: a run is a pure function of its
//! configuration, so it replays bit-for-bit.
//!
//! The drivers record traces (they allocate: they are test and plotting
//! harnesses, not the servo path); the avoidance step inside does not.

use super::{ArmPoints, Avoidance, AvoidanceError, AvoidanceParams};
use crate::Vec3;
use crate::config_control::TaskTarget;
use crate::detection::{Category, Proximity, Zone, Zones};
use crate::kinematics::Segment;
use crate::trajectory::Trapezoid;
use nalgebra::Matrix3;

/// One coordinate's closed inner loop: `ẍ = b·(u − x) − a·ẋ`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AxisPlant {
    /// Damping of the closed inner loop (s⁻¹): `a = 2ξω`.
    pub a: f64,
    /// Stiffness of the closed inner loop (s⁻²): `b = ω²`.
    pub b: f64,
    /// The achieved coordinate (m or rad).
    pub x: f64,
    /// Its rate (m/s or rad/s).
    pub v: f64,
}

impl AxisPlant {
    /// At rest at `x`.
    pub fn new(a: f64, b: f64, x: f64) -> Self {
        AxisPlant { a, b, x, v: 0.0 }
    }

    /// Advance by `dt` holding the command `u` (RK4, 4 sub-steps).
    pub fn step(&mut self, u: f64, dt: f64) {
        let f = |x: f64, v: f64| (v, self.b * (u - x) - self.a * v);
        let h = dt / 4.0;
        for _ in 0..4 {
            let (k1x, k1v) = f(self.x, self.v);
            let (k2x, k2v) = f(self.x + 0.5 * h * k1x, self.v + 0.5 * h * k1v);
            let (k3x, k3v) = f(self.x + 0.5 * h * k2x, self.v + 0.5 * h * k2v);
            let (k4x, k4v) = f(self.x + h * k3x, self.v + h * k3v);
            self.x += h / 6.0 * (k1x + 2.0 * k2x + 2.0 * k3x + k4x);
            self.v += h / 6.0 * (k1v + 2.0 * k2v + 2.0 * k3v + k4v);
        }
    }
}

/// The injected clock: step k is at time k·Δt.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Clock {
    /// The period (s).
    pub dt: f64,
    /// The steps taken so far.
    pub step: u64,
}

impl Clock {
    /// At step 0, ticking at `rate_hz`.
    pub fn new(rate_hz: f64) -> Self {
        Clock { dt: 1.0 / rate_hz, step: 0 }
    }

    /// The time of the current step (s).
    pub fn now(&self) -> f64 {
        self.step as f64 * self.dt
    }

    /// Advance one period.
    pub fn tick(&mut self) {
        self.step += 1;
    }
}

/// A recorded run: one row per iteration.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Trace {
    /// Time of each row (s).
    pub t: Vec<f64>,
    /// The reference coordinate (m or rad).
    pub reference: Vec<f64>,
    /// The commanded (perturbed) coordinate.
    pub commanded: Vec<f64>,
    /// The achieved coordinate (the inner loop's output).
    pub achieved: Vec<f64>,
    /// Intrusion e = d_r − d_m (m; < 0 clear).
    pub intrusion: Vec<f64>,
    /// Spring and damper parts of the perturbation (m; the elbow's as arc length).
    pub spring: Vec<f64>,
    /// The damper part, as `spring`.
    pub damper: Vec<f64>,
}

impl Trace {
    /// The largest intrusion (m), 0 if it never intruded.
    pub fn max_intrusion(&self) -> f64 {
        self.intrusion.iter().fold(0.0f64, |m, e| m.max(*e))
    }

    /// The largest intrusion from time `t0` on.
    pub fn max_intrusion_after(&self, t0: f64) -> f64 {
        self.t.iter().zip(&self.intrusion).filter(|(t, _)| **t >= t0).fold(0.0f64, |m, (_, e)| m.max(*e))
    }

    /// The largest change of the commanded coordinate between iterations.
    pub fn max_command_step(&self) -> f64 {
        self.commanded.windows(2).map(|w| (w[1] - w[0]).abs()).fold(0.0, f64::max)
    }

    #[allow(clippy::too_many_arguments)] // one row of seven columns
    fn push(&mut self, t: f64, r: f64, c: f64, x: f64, e: f64, sp: f64, dm: f64) {
        self.t.push(t);
        self.reference.push(r);
        self.commanded.push(c);
        self.achieved.push(x);
        self.intrusion.push(e);
        self.spring.push(sp);
        self.damper.push(dm);
    }
}

/// A trapezoid out and back: `start → peak` (move), hold, `peak → start`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OutAndBack {
    /// Where the move starts and ends (m or rad).
    pub start: f64,
    /// Where it turns back.
    pub peak: f64,
    /// Cruise speed (per second).
    pub v_max: f64,
    /// Acceleration (per second²).
    pub a_max: f64,
    /// Rest before the move (s).
    pub lead: f64,
    /// Hold at the peak (s).
    pub hold: f64,
}

impl OutAndBack {
    /// The reference at time `t` (s).
    pub fn sample(&self, t: f64) -> f64 {
        let out = Trapezoid::new(self.start, self.peak, self.v_max, self.a_max);
        let back = Trapezoid::new(self.peak, self.start, self.v_max, self.a_max);
        let t1 = self.lead + out.duration();
        let t2 = t1 + self.hold;
        if t < self.lead {
            self.start
        } else if t < t1 {
            out.sample(t - self.lead).0
        } else if t < t2 {
            self.peak
        } else {
            back.sample(t - t2).0
        }
    }

    /// When the hold at the peak ends.
    pub fn hold_end(&self) -> f64 {
        self.lead + Trapezoid::new(self.start, self.peak, self.v_max, self.a_max).duration() + self.hold
    }

    /// When the back move ends.
    pub fn end(&self) -> f64 {
        self.lead + 2.0 * Trapezoid::new(self.start, self.peak, self.v_max, self.a_max).duration() + self.hold
    }

    /// When the reference, on its way back, leaves the zone beyond `boundary`.
    pub fn leaves(&self, boundary: f64) -> f64 {
        let back_starts =
            self.lead + Trapezoid::new(self.start, self.peak, self.v_max, self.a_max).duration() + self.hold;
        let mut t = back_starts;
        while t < self.end() {
            if (self.sample(t) - boundary) * (self.peak - boundary) < 0.0 {
                return t;
            }
            t += 1e-3;
        }
        self.end()
    }
}

/// Simulation 1 (docs/method.md §9): the tool's x driven at a bounding-box wall.
///
/// The paper gives the wall (x = 107 cm), the safety boundary including the
/// link radius (99.65 cm), the intrusion without avoidance (3.15 cm) and the
/// move limit (0.04 cm per iteration); not the inner loop, the gains or the
/// speed. Ours, stated: ξ = 1, ω = 20 rad/s (a = 40, b = 400: the
/// configuration-controlled arm settles in 10/a = 0.25 s); k_p = 0.2 as in
/// the paper; k_i = 30 s⁻¹ (Popov: k_max = a/(k_i − a·k_p) = 1.8 > 1);
/// d_k = 2 mm, G_max = 50 (so the spring part reaches 10 cm); the reference
/// moves at 1 cm/s.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sim1 {
    /// The wall's plane, x = wall_x (m).
    pub wall_x: f64,
    /// The safety boundary's plane: the wall less d_r and the link radius (m).
    pub boundary_x: f64,
    /// The link's radius (m).
    pub link_radius: f64,
    /// The tool's x reference.
    pub reference: OutAndBack,
    /// Inner-loop damping `a` (s⁻¹).
    pub a: f64,
    /// Inner-loop stiffness `b` (s⁻²).
    pub b: f64,
    /// Iteration rate (Hz).
    pub rate_hz: f64,
    /// The avoidance parameters (d_r, k_p, k_i, the nonlinear gain).
    pub params: AvoidanceParams,
}

impl Default for Sim1 {
    fn default() -> Self {
        let mut params =
            AvoidanceParams { gains: super::Gains::uniform(0.2, 30.0), ..AvoidanceParams::default() };
        params.loops.d_k = 0.002;
        params.loops.rate_limit = 0.0004;
        Sim1 {
            wall_x: 1.07,
            boundary_x: 0.9965,
            link_radius: 0.0335,
            reference: OutAndBack {
                start: 0.90,
                peak: 0.9965 + 0.0315,
                v_max: 0.01,
                a_max: 0.05,
                lead: 0.5,
                hold: 4.0,
            },
            a: 40.0,
            b: 400.0,
            rate_hz: 400.0,
            params,
        }
    }
}

/// What one iteration of a simulation shows the controller: the zones,
/// the arm's points, the reference task target, and the intrusion
/// d_r − d_m for the trace.
struct View {
    zones: Zones,
    points: ArmPoints,
    reference: TaskTarget,
    intrusion: f64,
}

/// The simulations' shared loop: one coordinate x (a position, an arm
/// angle or a pitch) through the inner loop's plant, toward its
/// out-and-back reference, with avoidance on or off.
struct Sweep<'a> {
    params: &'a AvoidanceParams,
    rate_hz: f64,
    a: f64,
    b: f64,
    reference: &'a OutAndBack,
}

/// The [`Sweep`] of a simulation: every `SimN` holds the same five fields.
macro_rules! sweep_of {
    ($sim:expr) => {
        Sweep {
            params: &$sim.params,
            rate_hz: $sim.rate_hz,
            a: $sim.a,
            b: $sim.b,
            reference: &$sim.reference,
        }
    };
}

impl Sweep<'_> {
    /// Until 2 s after the reference is back: `view(x, x_ref)` says what
    /// the detector would at x, `read(cmd)` takes the commanded coordinate
    /// from the perturbed task target. One trace row per iteration, with
    /// the zone's spring and damper parts.
    fn go(
        &self,
        avoidance: bool,
        zone: Zone,
        view: impl Fn(f64, f64) -> View,
        read: impl Fn(&TaskTarget) -> f64,
    ) -> Result<Trace, AvoidanceError> {
        let mut av = Avoidance::new(AvoidanceParams { enabled: avoidance, ..*self.params })?;
        let zi = Zone::ALL.iter().position(|z| *z == zone).unwrap_or(0);
        let mut clock = Clock::new(self.rate_hz);
        let mut plant = AxisPlant::new(self.a, self.b, self.reference.start);
        let mut trace = Trace::default();
        let end = self.reference.end() + 2.0;
        while clock.now() <= end {
            let t = clock.now();
            let x = plant.x;
            let xr = self.reference.sample(t);
            let v = view(x, xr);
            let cmd = av.step(clock.dt, &v.zones, &v.points, &v.reference).map_or(xr, |c| read(&c));
            let st = av.status().zones[zi];
            trace.push(t, xr, cmd, x, v.intrusion, st.spring, st.damper);
            plant.step(cmd, clock.dt);
            clock.tick();
        }
        Ok(trace)
    }
}

/// A link's contact with a bar as the detector reports it: Q on the link,
/// P on the bar's surface toward Q.
#[allow(clippy::too_many_arguments)]
fn bar_contact(
    bar: Vec3,
    bar_radius: f64,
    q: Vec3,
    distance: f64,
    segment: Segment,
    zone: Zone,
    link_radius: f64,
    stand_off: f64,
) -> Proximity {
    let away = q - bar;
    Proximity {
        object: 0,
        feature: 0,
        category: Category::ArmVehicle,
        segment,
        s: 0.0,
        distance,
        p: bar + away * (bar_radius / away.norm()),
        q,
        link_radius,
        stand_off,
        zone,
    }
}

impl Sim1 {
    /// The stand-off distance d_r this geometry implies.
    pub fn stand_off(&self) -> f64 {
        self.wall_x - self.link_radius - self.boundary_x
    }

    /// Run with avoidance on or off.
    pub fn run(&self, avoidance: bool) -> Result<Trace, AvoidanceError> {
        let d_r = self.stand_off();
        let run = sweep_of!(self);
        run.go(
            avoidance,
            Zone::ToolTip,
            |x, xr| {
                let q = Vec3::new(x, 0.0, 1.0);
                let distance = self.wall_x - x - self.link_radius;
                let prox = Proximity {
                    object: 0,
                    feature: 1,
                    category: Category::ArmBoundingBox,
                    segment: Segment::Tool,
                    s: 1.0,
                    distance,
                    p: Vec3::new(self.wall_x, 0.0, 1.0),
                    q,
                    link_radius: self.link_radius,
                    stand_off: d_r,
                    zone: Zone::ToolTip,
                };
                View {
                    zones: Zones { tool_tip: Some(prox), ..Zones::default() },
                    points: ArmPoints {
                        s: Vec3::zeros(),
                        w: Vec3::new(x - 0.2, 0.0, 1.0),
                        t: q,
                        ..ArmPoints::default()
                    },
                    reference: TaskTarget {
                        position: Vec3::new(xr, 0.0, 1.0),
                        rotation: Matrix3::identity(),
                        phi: 0.0,
                    },
                    intrusion: d_r - distance,
                }
            },
            |c| c.position.x,
        )
    }
}

/// Simulation 2 (docs/method.md §9): an elbow obstacle limits the arm angle.
///
/// Geometry (ours, stated): S at the origin, W 1 m up the z axis, the elbow
/// E on a circle of radius 0.4 m about S–W at height 0.5 m, φ measured from
/// x about z. A vertical bar (radius 2 cm) stands at radius 0.4 m, placed so
/// the safety boundary (d_r = 10 cm, forearm radius 5 cm) is at
/// φ = 101.6°, the paper's limit. φ's inner loop and gains as Sim 1; the
/// reference sweeps 60° → 115° at 3°/s (2 cm/s at the elbow) and back.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sim2 {
    /// Radius of the elbow's circle about S–W (m).
    pub elbow_radius: f64,
    /// The forearm's radius (m).
    pub link_radius: f64,
    /// The bar's radius (m).
    pub bar_radius: f64,
    /// The stand-off d_r (m).
    pub stand_off: f64,
    /// The arm angle of the safety boundary (rad).
    pub phi_limit: f64,
    /// The arm angle's reference (rad).
    pub reference: OutAndBack,
    /// Inner-loop damping `a` (s⁻¹).
    pub a: f64,
    /// Inner-loop stiffness `b` (s⁻²).
    pub b: f64,
    /// Iteration rate (Hz).
    pub rate_hz: f64,
    /// The avoidance parameters (d_r, k_p, k_i, the nonlinear gain).
    pub params: AvoidanceParams,
}

impl Default for Sim2 {
    fn default() -> Self {
        let sim1 = Sim1::default();
        Sim2 {
            elbow_radius: 0.4,
            link_radius: 0.05,
            bar_radius: 0.02,
            stand_off: 0.10,
            phi_limit: 101.6f64.to_radians(),
            reference: OutAndBack {
                start: 60f64.to_radians(),
                peak: 115f64.to_radians(),
                v_max: 3f64.to_radians(),
                a_max: 20f64.to_radians(),
                lead: 0.5,
                hold: 3.0,
            },
            a: sim1.a,
            b: sim1.b,
            rate_hz: sim1.rate_hz,
            params: sim1.params,
        }
    }
}

impl Sim2 {
    fn elbow(&self, phi: f64) -> Vec3 {
        Vec3::new(self.elbow_radius * phi.cos(), self.elbow_radius * phi.sin(), 0.5)
    }

    /// The bar's axis point at the elbow's height: at the angle where the
    /// chord from the boundary elbow is d_r + link + bar radius.
    pub fn bar(&self) -> Vec3 {
        let chord = self.stand_off + self.link_radius + self.bar_radius;
        let dphi = 2.0 * (chord / (2.0 * self.elbow_radius)).asin();
        self.elbow(self.phi_limit + dphi)
    }

    /// Run the out-and-back sweep with avoidance on or off; one trace row per iteration.
    pub fn run(&self, avoidance: bool) -> Result<Trace, AvoidanceError> {
        let bar = self.bar();
        let points = ArmPoints {
            s: Vec3::zeros(),
            w: Vec3::new(0.0, 0.0, 1.0),
            t: Vec3::new(0.0, 0.0, 1.2),
            ..ArmPoints::default()
        };
        let run = sweep_of!(self);
        run.go(
            avoidance,
            Zone::Elbow,
            |phi, pr| {
                let q = self.elbow(phi);
                let distance = (q - bar).norm() - self.link_radius - self.bar_radius;
                let prox = bar_contact(
                    bar,
                    self.bar_radius,
                    q,
                    distance,
                    Segment::Forearm,
                    Zone::Elbow,
                    self.link_radius,
                    self.stand_off,
                );
                View {
                    zones: Zones { elbow: Some(prox), ..Zones::default() },
                    points,
                    reference: TaskTarget { position: points.t, rotation: Matrix3::identity(), phi: pr },
                    intrusion: self.stand_off - distance,
                }
            },
            |c| c.phi,
        )
    }
}

/// The orientation simulation of the paper's Fig. 15c (docs/method.md §9;
/// the paper shows its pitch trajectories and gives no figure, so the
/// geometry is ours, stated): the tool's pitch driven toward a bar beside
/// the wrist, the wrist zone's orientation perturbation (eqs. 4–9) turning
/// the tool about its tip T.
///
/// T is fixed at (0, 0, 1.2) m; the tool link W–T (30 cm, radius 4 cm)
/// hangs from it, W = T − L·R_y(θ)·ẑ, so the pitch θ swings W on a circle
/// of radius L in the x–z plane. A bar (radius 2 cm) along y stands on that
/// circle at θ = 50°; with d_r = 5 cm the safety boundary is at
/// [`Sim3::limit`] (28.49°). The reference sweeps 0 → 40° at 3°/s and back;
/// the pitch's inner loop and the gains as Sim 1.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sim3 {
    /// The tool link's length |W − T| (m).
    pub tool_length: f64,
    /// The tool link's radius (m).
    pub link_radius: f64,
    /// The bar's radius (m).
    pub bar_radius: f64,
    /// The pitch at which the bar stands on W's circle (rad).
    pub bar_angle: f64,
    /// The stand-off d_r (m).
    pub stand_off: f64,
    /// The pitch's reference (rad).
    pub reference: OutAndBack,
    /// Inner-loop damping `a` (s⁻¹).
    pub a: f64,
    /// Inner-loop stiffness `b` (s⁻²).
    pub b: f64,
    /// Iteration rate (Hz).
    pub rate_hz: f64,
    /// The avoidance parameters (d_r, k_p, k_i, the nonlinear gain).
    pub params: AvoidanceParams,
}

impl Default for Sim3 {
    fn default() -> Self {
        let sim1 = Sim1::default();
        Sim3 {
            tool_length: 0.30,
            link_radius: 0.04,
            bar_radius: 0.02,
            bar_angle: 50f64.to_radians(),
            stand_off: 0.05,
            reference: OutAndBack {
                start: 0.0,
                peak: 40f64.to_radians(),
                v_max: 3f64.to_radians(),
                a_max: 20f64.to_radians(),
                lead: 0.5,
                hold: 3.0,
            },
            a: sim1.a,
            b: sim1.b,
            rate_hz: sim1.rate_hz,
            params: sim1.params,
        }
    }
}

impl Sim3 {
    const TIP: Vec3 = Vec3::new(0.0, 0.0, 1.2);

    /// Rotation about world y by `theta`.
    fn rot(theta: f64) -> Matrix3<f64> {
        let (s, c) = theta.sin_cos();
        Matrix3::new(c, 0.0, s, 0.0, 1.0, 0.0, -s, 0.0, c)
    }

    /// The pitch of a rotation about y (the inverse of [`Sim3::rot`]).
    fn pitch(r: &Matrix3<f64>) -> f64 {
        r[(0, 2)].atan2(r[(2, 2)])
    }

    fn wrist(&self, theta: f64) -> Vec3 {
        Self::TIP - Self::rot(theta) * Vec3::z() * self.tool_length
    }

    /// The bar's axis point in the x–z plane (the axis runs along y).
    pub fn bar(&self) -> Vec3 {
        self.wrist(self.bar_angle)
    }

    /// The tool link's nearest approach to the bar at pitch `theta`: the
    /// point Q on W–T and the surface distance (m).
    fn nearest(&self, theta: f64) -> (Vec3, f64) {
        let (w, bar) = (self.wrist(theta), self.bar());
        let d = Self::TIP - w;
        let s = ((bar - w).dot(&d) / d.norm_squared()).clamp(0.0, 1.0);
        let q = w + d * s;
        (q, (q - bar).norm() - self.link_radius - self.bar_radius)
    }

    /// The pitch of the safety boundary (rad): where the distance is d_r,
    /// by bisection between the start and the bar.
    pub fn limit(&self) -> f64 {
        let (mut lo, mut hi) = (self.reference.start, self.bar_angle);
        for _ in 0..60 {
            let mid = 0.5 * (lo + hi);
            if self.nearest(mid).1 > self.stand_off { lo = mid } else { hi = mid }
        }
        0.5 * (lo + hi)
    }

    /// Run the out-and-back sweep with avoidance on or off; one trace row per iteration.
    pub fn run(&self, avoidance: bool) -> Result<Trace, AvoidanceError> {
        let bar = self.bar();
        let run = sweep_of!(self);
        run.go(
            avoidance,
            Zone::Wrist,
            |theta, pr| {
                let (q, distance) = self.nearest(theta);
                let prox = bar_contact(
                    bar,
                    self.bar_radius,
                    q,
                    distance,
                    Segment::Tool,
                    Zone::Wrist,
                    self.link_radius,
                    self.stand_off,
                );
                View {
                    zones: Zones { wrist: Some(prox), ..Zones::default() },
                    points: ArmPoints {
                        s: Vec3::new(0.0, 0.0, 0.0),
                        w: self.wrist(theta),
                        t: Self::TIP,
                        ..ArmPoints::default()
                    },
                    reference: TaskTarget { position: Self::TIP, rotation: Self::rot(pr), phi: 0.0 },
                    intrusion: self.stand_off - distance,
                }
            },
            |c| Self::pitch(&c.rotation),
        )
    }
}
