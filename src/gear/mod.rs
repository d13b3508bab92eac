//! Noncircular gear geometry (MODEL.md §1): ratio laws in the four design
//! cases ([`law`]), rolling pairs with their checks ([`pair`]), the classic
//! closed and open gear types ([`classic`]), and the slewing pair that a
//! problem file describes ([`SlewGear`]): law, design range, limits.

pub mod classic;
pub mod export;
pub mod law;
pub mod pair;

pub use law::{DrivingCurve, Law, Param, Poly, RatioPoint, Transmission};
pub use pair::{polar_curvature, Both, CheckRange, GearLimits, GearPair, GearReport, PairPoint};

use crate::num::{find_root, Pchip};
use crate::problem::{JointSlewSpec, LawSpec, PairSpec};

/// A slewing gear pair: the law is written in the slew's progress angle
/// p = s·(θs − θ0), s = sign(θd − θ0), so that the same cam design serves
/// positive and negative slews (MODEL.md §1 measures θ from the slew start;
/// the sign convention for negative slews is ours: the pair is mirrored).
#[derive(Clone, Debug)]
pub struct SlewGear {
    pub pair: GearPair,
    /// Slew start θ0 and target θd of the driven joint (rad).
    pub start: f64,
    pub target: f64,
    /// Design margin m (rad): the pair exists for p ∈ [−m, |θd − θ0| + m].
    pub margin: f64,
    pub limits: GearLimits,
}

impl SlewGear {
    pub fn new(law: Law, c: f64, start: f64, target: f64, margin: f64, limits: GearLimits) -> Self {
        let span = (target - start).abs();
        let pair = GearPair::new(c, law, -margin - 0.5, span + margin + 0.5);
        SlewGear {
            pair,
            start,
            target,
            margin,
            limits,
        }
    }

    /// The pair a problem file describes, with its law (or the circular
    /// baseline n0 when `circular`).
    pub fn from_spec(spec: &PairSpec, slew: &JointSlewSpec, circular: bool) -> Self {
        let law = if circular {
            Law::Constant {
                n0: spec.baseline_ratio,
            }
        } else {
            law_from_spec(&spec.law)
        };
        let l = &spec.limits;
        SlewGear::new(
            law,
            spec.center_distance_m,
            slew.start.rad(),
            slew.target.rad(),
            spec.design_margin.rad(),
            GearLimits {
                band_limit: l.band_limit.rad(),
                min_radius_fraction: l.min_radius_fraction,
                min_convexity_margin: l.min_convexity_margin,
            },
        )
    }

    /// Same pair with another law (used by design runs for new c1, c2).
    pub fn with_law(&self, law: Law) -> Self {
        SlewGear::new(
            law,
            self.pair.c,
            self.start,
            self.target,
            self.margin,
            self.limits,
        )
    }

    /// s = sign(θd − θ0).
    pub fn direction(&self) -> f64 {
        if self.target >= self.start {
            1.0
        } else {
            -1.0
        }
    }

    /// |θd − θ0|.
    pub fn span(&self) -> f64 {
        (self.target - self.start).abs()
    }

    /// The designed range of the joint angle θs: [lo, hi].
    pub fn joint_range(&self) -> (f64, f64) {
        let s = self.direction();
        let a = self.start - s * self.margin;
        let b = self.target + s * self.margin;
        (a.min(b), a.max(b))
    }

    /// The checks of MODEL.md §1 over the design range.
    pub fn check(&self) -> GearReport {
        let (lo, hi) = (-self.margin, self.span() + self.margin);
        let (lo, hi, from, to) = match self.pair.law.param() {
            Param::Driven => (lo, hi, 0.0, self.span()),
            Param::Driving => {
                // Map the driven design range to the driving angle.
                let find = |t2: f64| {
                    self.pair
                        .param_from_other(t2, -10.0 * (hi + 1.0), 10.0 * (hi + 1.0))
                        .unwrap_or(f64::NAN)
                };
                (find(lo), find(hi), 0.0, find(self.span()))
            }
        };
        self.pair.check(
            &CheckRange {
                lo,
                hi,
                slew_from: from,
                slew_to: to,
                closure_turns: None,
            },
            &self.limits,
        )
    }

    /// The buildability numbers a design constrains, cheaply (MODEL.md §7):
    /// convexity margins, cam extent and minimum radii as fractions of C,
    /// from `samples` points refined by golden section. The full
    /// [`SlewGear::check`] adds the numerical checks and the verdict.
    /// Remembered per thread for the closed-form laws: a design run's
    /// difference columns of the gains repeat their base point's pairs, and
    /// the scans cost as much as a fifth of a slew's samples.
    pub fn design_checks(&self, samples: usize) -> DesignChecks {
        let Some(key) = self.checks_key(samples) else {
            return self.scan_design_checks(samples);
        };
        RECENT_CHECKS.with(|cell| {
            let mut recent = cell.borrow_mut();
            if let Some((_, c)) = recent.iter().find(|(k, _)| *k == key) {
                return *c;
            }
            let c = self.scan_design_checks(samples);
            if recent.len() >= RECENT_CHECKS_KEPT {
                recent.remove(0);
            }
            recent.push((key, c));
            c
        })
    }

    /// Everything [`SlewGear::design_checks`] depends on, bit for bit,
    /// for a closed-form law (`None` for the others).
    fn checks_key(&self, samples: usize) -> Option<ChecksKey> {
        let (tag, a, b) = match self.pair.law {
            Law::Hyperbolic { c1, c2 } => (0, c1, c2),
            Law::Constant { n0 } => (1, n0, 0.0),
            _ => return None,
        };
        let bits = [a, b, self.pair.c, self.start, self.target, self.margin].map(f64::to_bits);
        Some((tag, samples, bits))
    }

    fn scan_design_checks(&self, samples: usize) -> DesignChecks {
        let (lo, hi) = (-self.margin, self.span() + self.margin);
        let p = &self.pair;
        let e = p.extremes(lo, hi, samples);
        DesignChecks {
            convexity_driving: e.kappa_min[0] * e.r_max[0],
            convexity_driven: e.kappa_min[1] * e.r_max[1],
            cam_extent: (p.point(hi).theta1 - p.point(lo).theta1).abs(),
            min_radius_driving: e.r_min[0] / p.c,
            min_radius_driven: e.r_min[1] / p.c,
        }
    }

    /// Noncircular pair ratio n_g and dn_g/dθs at joint angle θs.
    #[inline]
    pub fn ratio(&self, theta_s: f64) -> (f64, f64) {
        let s = self.direction();
        let p = s * (theta_s - self.start);
        match &self.pair.law {
            // The hot path of every simulation: closed forms.
            Law::Hyperbolic { c1, c2 } => {
                let u = c1 + p;
                let n = c2 / u;
                (n, -s * n / u)
            }
            Law::Constant { n0 } => (*n0, 0.0),
            Law::RatioTable(t) => {
                let (n, dn, _) = t.eval(p);
                (n, s * dn)
            }
            _ => {
                let span = self.span() + self.margin + 1.0;
                match self.pair.at_driven(p, -10.0 * span, 10.0 * span) {
                    Some(pt) => (pt.n, s * pt.dn_dtheta2),
                    None => (f64::NAN, f64::NAN),
                }
            }
        }
    }

    /// The driving gear's angle θ1 (rad, from the slew start) when the joint
    /// is at θs, by the geometric angle map.
    pub fn driving_angle(&self, theta_s: f64) -> f64 {
        let p = self.direction() * (theta_s - self.start);
        self.direction() * self.pair.point(p).theta1
    }
}

/// A closed-form law's kind and the bits of what its checks depend on.
type ChecksKey = (u8, usize, [u64; 6]);

/// How many pairs' checks each thread remembers: a design run evaluates a
/// point's pairs, then its columns, one point at a time per thread.
const RECENT_CHECKS_KEPT: usize = 4;

thread_local! {
    static RECENT_CHECKS: std::cell::RefCell<Vec<(ChecksKey, DesignChecks)>> =
        const { std::cell::RefCell::new(Vec::new()) };
}

/// See [`SlewGear::design_checks`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DesignChecks {
    pub convexity_driving: f64,
    pub convexity_driven: f64,
    pub cam_extent: f64,
    pub min_radius_driving: f64,
    pub min_radius_driven: f64,
}

/// The law a problem file's `law` block describes.
pub fn law_from_spec(spec: &LawSpec) -> Law {
    match spec {
        LawSpec::Hyperbolic { c1, c2 } => Law::Hyperbolic {
            c1: c1.rad(),
            c2: c2.rad(),
        },
        LawSpec::Constant { ratio } => Law::Constant { n0: *ratio },
        LawSpec::RatioTable { angle_unit, points } => Law::RatioTable(Pchip::new(
            points.iter().map(|p| angle_unit.to_rad(p[0])).collect(),
            points.iter().map(|p| p[1]).collect(),
        )),
    }
}

/// On the line c2 = c1 + offset, the c1 in [lo, hi] at which the driving
/// curve's convexity margin over the design range crosses `target`
/// (bisection on the margin computed by [`GearPair::check`]).
pub fn convexity_crossing_c1(
    template: &SlewGear,
    offset: f64,
    lo: f64,
    hi: f64,
    target: f64,
) -> Option<f64> {
    let margin = |c1: f64| {
        let g = template.with_law(Law::Hyperbolic {
            c1,
            c2: c1 + offset,
        });
        g.check().convexity_margin.driving - target
    };
    find_root(margin, lo, hi, 1e-10)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn gear(law: Law, c: f64, target: f64, margin: f64) -> SlewGear {
        SlewGear::new(law, c, 0.0, target, margin, GearLimits::default())
    }

    /// The remembered checks are each pair's own: every input they depend
    /// on is in the key (a pair that differs in one of them alone, checked
    /// between two looks at another, gets its own scan's numbers).
    #[test]
    fn remembered_checks_are_each_pairs_own() {
        let hyperbolic = |c1: f64| Law::Hyperbolic { c1, c2: c1 + 0.8 };
        let base = gear(hyperbolic(1.2), 0.1, 1.5, 0.1);
        let others = [
            gear(hyperbolic(1.3), 0.1, 1.5, 0.1),
            gear(hyperbolic(1.2), 0.12, 1.5, 0.1),
            gear(hyperbolic(1.2), 0.1, 1.4, 0.1),
            gear(hyperbolic(1.2), 0.1, 1.5, 0.2),
            gear(Law::Constant { n0: 1.2 }, 0.1, 1.5, 0.1),
        ];
        let first = base.design_checks(201);
        assert_eq!(first, base.scan_design_checks(201));
        for other in &others {
            let c = other.design_checks(201);
            assert_eq!(c, other.scan_design_checks(201));
            assert_ne!(c, first);
            assert_eq!(base.design_checks(201), first);
        }
        assert_eq!(base.design_checks(11), base.scan_design_checks(11));
    }
}
