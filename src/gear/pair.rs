//! A rolling pair: the law plus the centre distance C, both pitch curves with
//! analytic derivatives (MODEL.md §1: r1 = Cn/(1+n), r2 = C/(1+n)), the angle
//! maps θ1 ↔ θ2, and every geometric check as a number.

use super::law::{Law, Param, RatioPoint};
use crate::num::{find_root, minimise_scan, Gl8};
use serde::{Deserialize, Serialize};

/// Both curves at one instant; primes are derivatives with respect to each
/// gear's own angle (r1′ = dr1/dθ1, r2′ = dr2/dθ2).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PairPoint {
    pub theta1: f64,
    pub theta2: f64,
    pub n: f64,
    /// dn/dθ2, the derivative the actuator model needs (MODEL.md §2).
    pub dn_dtheta2: f64,
    pub r1: f64,
    pub dr1: f64,
    pub d2r1: f64,
    pub r2: f64,
    pub dr2: f64,
    pub d2r2: f64,
}

/// Signed curvature of a polar curve r(φ) (MODEL.md §1).
pub fn polar_curvature(r: f64, dr: f64, d2r: f64) -> f64 {
    (r * r + 2.0 * dr * dr - r * d2r) / (r * r + dr * dr).powf(1.5)
}

/// Cumulative integral of the other angle, for laws without a closed form:
/// panels of ≤ 0.01 rad integrated by 8-point Gauss–Legendre, with a panel
/// edge at every knot of the law (a table law is only C¹ there), so the
/// integrand is smooth inside every panel and the error is near round-off.
#[derive(Clone, Debug)]
struct AngleTable {
    /// Panel edges, ascending.
    edges: Vec<f64>,
    /// The integral from edges[0] to each edge.
    cum: Vec<f64>,
    zero: f64,
}

/// Panel edges over [lo, hi]: the knots inside split it into pieces, each
/// cut into equal panels of at most `width`.
fn panel_edges(lo: f64, hi: f64, knots: &[f64], width: f64) -> Vec<f64> {
    let mut breaks = vec![lo];
    breaks.extend(knots.iter().copied().filter(|&k| k > lo && k < hi));
    breaks.push(hi);
    let mut edges = vec![lo];
    for w in breaks.windows(2) {
        let n = (((w[1] - w[0]) / width).ceil() as usize).max(1);
        for i in 1..=n {
            edges.push(if i == n {
                w[1]
            } else {
                w[0] + (w[1] - w[0]) * i as f64 / n as f64
            });
        }
    }
    edges
}

/// A noncircular (or circular) gear pair.
#[derive(Clone, Debug)]
pub struct GearPair {
    pub c: f64,
    pub law: Law,
    table: Option<AngleTable>,
    gl: Gl8,
}

impl GearPair {
    /// A pair whose law is evaluated over parameter values in [lo, hi] (the
    /// span is used only by laws that need a numerical angle map).
    pub fn new(c: f64, law: Law, lo: f64, hi: f64) -> Self {
        let mut pair = GearPair {
            c,
            law,
            table: None,
            gl: Gl8::new(),
        };
        if pair.law.other_angle_closed(0.0).is_none() {
            let (lo, hi) = (lo.min(0.0), hi.max(0.0));
            let edges = panel_edges(lo, hi, pair.law.knots(), 0.01);
            let gl = pair.gl.clone();
            let mut cum = Vec::with_capacity(edges.len());
            cum.push(0.0);
            let mut acc = 0.0;
            for w in edges.windows(2) {
                acc += gl.panel(&mut |s| pair.other_rate(s), w[0], w[1]);
                cum.push(acc);
            }
            let mut t = AngleTable {
                edges,
                cum,
                zero: 0.0,
            };
            t.zero = table_value(&t, &gl, &|s| pair.other_rate(s), 0.0);
            pair.table = Some(t);
        }
        pair
    }

    /// d(other angle)/ds: 1/n for driven-parameter laws, n otherwise.
    fn other_rate(&self, s: f64) -> f64 {
        let n = self.law.ratio(s, self.c).n;
        match self.law.param() {
            Param::Driven => 1.0 / n,
            Param::Driving => n,
        }
    }

    /// The other gear's angle at parameter s (θ1 for driven laws).
    pub fn other_angle(&self, s: f64) -> f64 {
        match (&self.table, self.law.other_angle_closed(s)) {
            (_, Some(v)) => v,
            (Some(t), None) => table_value(t, &self.gl, &|x| self.other_rate(x), s) - t.zero,
            (None, None) => f64::NAN,
        }
    }

    /// Both curves at law parameter s.
    pub fn point(&self, s: f64) -> PairPoint {
        let RatioPoint { n, dn, d2n } = self.law.ratio(s, self.c);
        // Derivatives of n with respect to θ1 and θ2 (d/dθ1 = n d/dθ2).
        let (n1, n11, n2, n22) = match self.law.param() {
            Param::Driven => (n * dn, n * (dn * dn + n * d2n), dn, d2n),
            Param::Driving => (dn, d2n, dn / n, (d2n / n - dn * dn / (n * n)) / n),
        };
        let c = self.c;
        let q = 1.0 + n;
        let (q2, q3) = (q * q, q * q * q);
        let other = self.other_angle(s);
        let (theta1, theta2) = match self.law.param() {
            Param::Driven => (other, s),
            Param::Driving => (s, other),
        };
        PairPoint {
            theta1,
            theta2,
            n,
            dn_dtheta2: n2,
            r1: c * n / q,
            dr1: c * n1 / q2,
            d2r1: -2.0 * c * n1 * n1 / q3 + c * n11 / q2,
            r2: c / q,
            dr2: -c * n2 / q2,
            d2r2: 2.0 * c * n2 * n2 / q3 - c * n22 / q2,
        }
    }

    /// Law parameter at which the other angle equals `o` (closed form where
    /// available, else a bracketed root search in [lo, hi]).
    pub fn param_from_other(&self, o: f64, lo: f64, hi: f64) -> Option<f64> {
        if let Some(s) = self.law.param_from_other_closed(o) {
            return Some(s);
        }
        find_root(|s| self.other_angle(s) - o, lo, hi, 1e-15)
    }

    /// The pair at driven angle θ2 (searching [lo, hi] of the driving angle
    /// for driving-parameter laws).
    pub fn at_driven(&self, theta2: f64, lo: f64, hi: f64) -> Option<PairPoint> {
        match self.law.param() {
            Param::Driven => Some(self.point(theta2)),
            Param::Driving => self.param_from_other(theta2, lo, hi).map(|s| self.point(s)),
        }
    }
}

fn table_value(t: &AngleTable, gl: &Gl8, rate: &dyn Fn(f64) -> f64, s: f64) -> f64 {
    // The panel holding s (the first or last one beyond the ends).
    let k = t
        .edges
        .partition_point(|&e| e <= s)
        .saturating_sub(1)
        .min(t.edges.len() - 2);
    t.cum[k] + gl.panel(&mut |x| rate(x), t.edges[k], s)
}

/// A value for each curve of the pair.
#[derive(Clone, Copy, Debug, Serialize, Deserialize, PartialEq)]
pub struct Both {
    #[serde(deserialize_with = "crate::num::f64_or_nan")]
    pub driving: f64,
    #[serde(deserialize_with = "crate::num::f64_or_nan")]
    pub driven: f64,
}

/// Limits a design must respect (MODEL.md §1, §7).
#[derive(Clone, Copy, Debug)]
pub struct GearLimits {
    /// Maximum cam extent (rad).
    pub band_limit: f64,
    /// Minimum radius as a fraction of C.
    pub min_radius_fraction: f64,
    /// Minimum convexity margin min κ·r_max.
    pub min_convexity_margin: f64,
}

impl Default for GearLimits {
    fn default() -> Self {
        GearLimits {
            band_limit: 300f64.to_radians(),
            min_radius_fraction: 0.1,
            min_convexity_margin: 0.0,
        }
    }
}

/// The range a pair is checked over, in its law's parameter.
#[derive(Clone, Copy, Debug)]
pub struct CheckRange {
    /// Design range [lo, hi] of the law parameter.
    pub lo: f64,
    pub hi: f64,
    /// Slew start and end in the law parameter (driver travel is measured
    /// between them); for closed gears the whole revolution.
    pub slew_from: f64,
    pub slew_to: f64,
    /// For full-revolution gears: 2π of θ1 must map to 2π·k of θ2.
    pub closure_turns: Option<f64>,
}

/// Every check of MODEL.md §1, each as a number, plus the verdict.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct GearReport {
    /// θ1(θd) − θ1(0), the driving gear's turn for the slew (rad).
    #[serde(deserialize_with = "crate::num::f64_or_nan")]
    pub driver_travel: f64,
    /// The driving cam's turn over the whole design range (rad).
    #[serde(deserialize_with = "crate::num::f64_or_nan")]
    pub cam_extent: f64,
    /// The driven gear's turn over the design range (rad).
    #[serde(deserialize_with = "crate::num::f64_or_nan")]
    pub driven_extent: f64,
    /// min κ · r_max of each curve (dimensionless, ≥ 0 when convex).
    pub convexity_margin: Both,
    /// Minimum pitch radius of each curve (m).
    pub min_radius: Both,
    /// Minimum pitch radius as a fraction of C.
    pub min_radius_fraction: Both,
    pub max_radius: Both,
    /// Arc lengths a (driving) and b (driven) over the design range (m).
    pub arc_length: Both,
    /// |a − b|/a.
    #[serde(deserialize_with = "crate::num::f64_or_nan")]
    pub arc_length_mismatch: f64,
    /// max |atan(r′/r)| of each curve (rad).
    pub max_transmission_angle: Both,
    /// |θ2(θ1 + 2π) − θ2(θ1) − 2πk| for full-revolution gears (rad).
    pub closure_error: Option<f64>,
    /// Gear ratio range over the design range (min, max of n).
    #[serde(deserialize_with = "crate::num::f64_or_nan")]
    pub ratio_min: f64,
    #[serde(deserialize_with = "crate::num::f64_or_nan")]
    pub ratio_max: f64,
    pub feasible: bool,
    /// One line per failed check, starting with the check's name.
    pub violations: Vec<String>,
}

/// Samples for the dense scans of minima (then refined by golden section).
const SCAN: usize = 2001;
/// Panels per curve for the arc-length quadrature.
const ARC_PANELS: usize = 400;
/// Numerics tolerance of the arc-length identity (a failure is a bug, but
/// it is reported like any other check).
const ARC_TOL: f64 = 1e-7;

/// Minimum curvature and radius range of both curves over a parameter range.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CurveExtremes {
    /// [driving, driven].
    pub kappa_min: [f64; 2],
    pub r_min: [f64; 2],
    pub r_max: [f64; 2],
}

impl GearPair {
    /// min κ, min r and max r of both curves over [lo, hi], from `samples`
    /// points refined by golden section (curvature from the analytic
    /// derivatives, MODEL.md §1).
    pub fn extremes(&self, lo: f64, hi: f64, samples: usize) -> CurveExtremes {
        let kappa1 = |s: f64| {
            let p = self.point(s);
            polar_curvature(p.r1, p.dr1, p.d2r1)
        };
        let kappa2 = |s: f64| {
            let p = self.point(s);
            polar_curvature(p.r2, p.dr2, p.d2r2)
        };
        let (_, k1) = minimise_scan(kappa1, lo, hi, samples);
        let (_, k2) = minimise_scan(kappa2, lo, hi, samples);
        let (_, rmin1) = minimise_scan(|s| self.point(s).r1, lo, hi, samples);
        let (_, rmin2) = minimise_scan(|s| self.point(s).r2, lo, hi, samples);
        let (_, rmax1) = minimise_scan(|s| -self.point(s).r1, lo, hi, samples);
        let (_, rmax2) = minimise_scan(|s| -self.point(s).r2, lo, hi, samples);
        CurveExtremes {
            kappa_min: [k1, k2],
            r_min: [rmin1, rmin2],
            r_max: [-rmax1, -rmax2],
        }
    }

    /// Runs every check over `range` against `limits`.
    pub fn check(&self, range: &CheckRange, limits: &GearLimits) -> GearReport {
        let (lo, hi) = (range.lo, range.hi);
        let c = self.c;
        let p0 = self.point(lo);
        let p1 = self.point(hi);
        let driver_travel = self.theta1_at(range.slew_to) - self.theta1_at(range.slew_from);
        let cam_extent = (p1.theta1 - p0.theta1).abs();
        let driven_extent = (p1.theta2 - p0.theta2).abs();

        let CurveExtremes {
            kappa_min: [k1, k2],
            r_min: [rmin1, rmin2],
            r_max: [rmax1, rmax2],
        } = self.extremes(lo, hi, SCAN);
        let (_, psi1) = minimise_scan(
            |s| {
                let p = self.point(s);
                -(p.dr1 / p.r1).atan().abs()
            },
            lo,
            hi,
            SCAN,
        );
        let (_, psi2) = minimise_scan(
            |s| {
                let p = self.point(s);
                -(p.dr2 / p.r2).atan().abs()
            },
            lo,
            hi,
            SCAN,
        );
        let (_, nmin) = minimise_scan(|s| self.point(s).n, lo, hi, SCAN);
        let (_, nmax) = minimise_scan(|s| -self.point(s).n, lo, hi, SCAN);

        let (a, b) = self.arc_lengths(lo, hi);
        let mismatch = (a - b).abs() / a;
        let closure_error = range.closure_turns.map(|k| {
            let t = std::f64::consts::TAU;
            match self.law.param() {
                Param::Driving => (self.point(lo + t).theta2 - p0.theta2 - t * k).abs(),
                Param::Driven => (self.point(lo + t * k).theta1 - p0.theta1 - t).abs(),
            }
        });

        let mut violations = Vec::new();
        let deg = f64::to_degrees;
        let cm = Both {
            driving: k1 * rmax1,
            driven: k2 * rmax2,
        };
        for (name, v) in [("driving", cm.driving), ("driven", cm.driven)] {
            if !(v >= limits.min_convexity_margin) {
                violations.push(format!(
                    "convexity.{name}: margin {v:.4} below {} (the {name} pitch curve is not convex)",
                    limits.min_convexity_margin
                ));
            }
        }
        if !(cam_extent <= limits.band_limit) {
            violations.push(format!(
                "cam_extent: the driving cam turns {:.1}° over the design range, above the band limit {:.1}°",
                deg(cam_extent),
                deg(limits.band_limit)
            ));
        }
        if !(cam_extent < std::f64::consts::TAU) {
            violations.push(format!(
                "full_revolution: the driving cam turns {:.1}°, more than one revolution (no band-wrapped pair can)",
                deg(cam_extent)
            ));
        }
        // The driven cam is band-wrapped too: it turns the whole design
        // range, the slew plus both margins, whatever the law. (A closed
        // pair, checked with its closure, turns whole revolutions by
        // design and is no band-wrapped pair.)
        if range.closure_turns.is_none() {
            if !(driven_extent <= limits.band_limit * (1.0 + 1e-12)) {
                violations.push(format!(
                    "driven_extent: the driven cam turns {:.1}° over the design range, above the band limit {:.1}°",
                    deg(driven_extent),
                    deg(limits.band_limit)
                ));
            }
            if !(driven_extent < std::f64::consts::TAU) {
                violations.push(format!(
                    "full_revolution.driven: the driven cam turns {:.1}°, more than one revolution (no band-wrapped pair can)",
                    deg(driven_extent)
                ));
            }
        }
        let frac = Both {
            driving: rmin1 / c,
            driven: rmin2 / c,
        };
        for (name, v) in [("driving", frac.driving), ("driven", frac.driven)] {
            if !(v >= limits.min_radius_fraction) {
                violations.push(format!(
                    "min_radius.{name}: {:.2} % of C, below {:.2} %",
                    100.0 * v,
                    100.0 * limits.min_radius_fraction
                ));
            }
        }
        if !(mismatch <= ARC_TOL) {
            violations.push(format!(
                "arc_length: driving and driven arcs differ by {mismatch:.2e} (relative)"
            ));
        }
        if let Some(e) = closure_error {
            if !(e <= 1e-8) {
                violations.push(format!("closure: the pair misses closure by {e:.3e} rad"));
            }
        }
        if !(nmin > 0.0) {
            violations.push(format!(
                "ratio: n reaches {nmin:.4}, not positive over the design range"
            ));
        }
        GearReport {
            driver_travel,
            cam_extent,
            driven_extent,
            convexity_margin: cm,
            min_radius: Both {
                driving: rmin1,
                driven: rmin2,
            },
            min_radius_fraction: frac,
            max_radius: Both {
                driving: rmax1,
                driven: rmax2,
            },
            arc_length: Both {
                driving: a,
                driven: b,
            },
            arc_length_mismatch: mismatch,
            max_transmission_angle: Both {
                driving: -psi1,
                driven: -psi2,
            },
            closure_error,
            ratio_min: nmin,
            ratio_max: -nmax,
            feasible: violations.is_empty(),
            violations,
        }
    }

    /// θ1 at law parameter s.
    pub fn theta1_at(&self, s: f64) -> f64 {
        self.point(s).theta1
    }

    /// Arc lengths of both curves over parameter range [lo, hi] (on which the
    /// angle maps must be monotone, as on any valid design range), each
    /// integrated in its own gear's angle (so the identity a = b checks the
    /// angle maps and the analytic derivatives, not one integrand twice).
    pub fn arc_lengths(&self, lo: f64, hi: f64) -> (f64, f64) {
        // Piece by piece between the law's knots (where r′ has a kink), so
        // the quadrature sees a smooth integrand in every piece.
        let mut breaks = vec![lo];
        breaks.extend(
            self.law
                .knots()
                .iter()
                .copied()
                .filter(|&k| k > lo && k < hi),
        );
        breaks.push(hi);
        let (mut a, mut b) = (0.0, 0.0);
        for w in breaks.windows(2) {
            let (da, db) = self.arc_piece(w[0], w[1], lo, hi);
            a += da;
            b += db;
        }
        (a.abs(), b.abs())
    }

    /// Signed arc lengths of both curves over the parameter piece [u, v];
    /// [lo, hi] brackets the root searches of the other angle.
    fn arc_piece(&self, u: f64, v: f64, lo: f64, hi: f64) -> (f64, f64) {
        let gl = &self.gl;
        let (p0, p1) = (self.point(u), self.point(v));
        let speed = |r: f64, dr: f64| (r * r + dr * dr).sqrt();
        match self.law.param() {
            Param::Driven => {
                let b = gl.integrate(
                    |t2| {
                        let p = self.point(t2);
                        speed(p.r2, p.dr2)
                    },
                    u,
                    v,
                    ARC_PANELS,
                );
                let a = gl.integrate(
                    |t1| match self.param_from_other(t1, lo, hi) {
                        Some(s) => {
                            let p = self.point(s);
                            speed(p.r1, p.dr1)
                        }
                        None => f64::NAN,
                    },
                    p0.theta1,
                    p1.theta1,
                    ARC_PANELS,
                );
                (a, b)
            }
            Param::Driving => {
                let a = gl.integrate(
                    |t1| {
                        let p = self.point(t1);
                        speed(p.r1, p.dr1)
                    },
                    u,
                    v,
                    ARC_PANELS,
                );
                let b = gl.integrate(
                    |t2| match self.param_from_other(t2, lo, hi) {
                        Some(s) => {
                            let p = self.point(s);
                            speed(p.r2, p.dr2)
                        }
                        None => f64::NAN,
                    },
                    p0.theta2,
                    p1.theta2,
                    ARC_PANELS,
                );
                (a, b)
            }
        }
    }
}
