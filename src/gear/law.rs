//! Ratio laws: the one specified function from which a pair's two pitch
//! curves follow (MODEL.md §1, the four design cases). Each law states which
//! angle it is a function of and gives n and its first two derivatives with
//! respect to that angle analytically.

use crate::num::Pchip;

/// Which gear's angle a law is written in.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Param {
    /// θ1, the driving gear (cases 1–3).
    Driving,
    /// θ2, the driven gear (case 4; the slewing laws).
    Driven,
}

/// n = dθ2/dθ1 and its derivatives with respect to the law's own parameter.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RatioPoint {
    pub n: f64,
    pub dn: f64,
    pub d2n: f64,
}

/// Case 1 driving pitch curves r1 = f(θ1) with closed forms (the classic
/// closed and open gear types).
#[derive(Clone, Debug, PartialEq)]
pub enum DrivingCurve {
    /// (a) ellipse pivoted at a focus: r1 = a(1−e²)/(1 − e cos θ1); mates an
    /// identical ellipse at C = 2a.
    FocalEllipse { a: f64, e: f64 },
    /// (b) second-order ellipse about its centre: r1 = a(1−e²)/(1 − e cos 2θ1);
    /// two lobes, mates an identical one at C = 2a.
    SecondOrderEllipse { a: f64, e: f64 },
    /// (c) circle of radius r pivoted at eccentricity e:
    /// r1 = −e cos θ1 + √(r² − e² sin²θ1).
    EccentricCircle { r: f64, e: f64 },
    /// (d) logarithmic spiral r1 = a e^{kθ1} (open gear).
    LogSpiral { a: f64, k: f64 },
}

impl DrivingCurve {
    /// (f, f′, f″) with respect to θ1.
    pub fn eval(&self, t: f64) -> (f64, f64, f64) {
        // Conic form p/D(t): f′ = −pD′/D², f″ = −p(D″D − 2D′²)/D³.
        let conic = |p: f64, d: f64, d1: f64, d2: f64| {
            (
                p / d,
                -p * d1 / (d * d),
                -p * (d2 * d - 2.0 * d1 * d1) / d.powi(3),
            )
        };
        match *self {
            DrivingCurve::FocalEllipse { a, e } => {
                let (s, c) = t.sin_cos();
                conic(a * (1.0 - e * e), 1.0 - e * c, e * s, e * c)
            }
            DrivingCurve::SecondOrderEllipse { a, e } => {
                let (s, c) = (2.0 * t).sin_cos();
                conic(a * (1.0 - e * e), 1.0 - e * c, 2.0 * e * s, 4.0 * e * c)
            }
            DrivingCurve::EccentricCircle { r, e } => {
                let (s, c) = t.sin_cos();
                let sq = r * r - e * e * s * s;
                let s1 = -e * e * (2.0 * t).sin();
                let s2 = -2.0 * e * e * (2.0 * t).cos();
                let rt = sq.sqrt();
                (
                    -e * c + rt,
                    e * s + s1 / (2.0 * rt),
                    e * c + s2 / (2.0 * rt) - s1 * s1 / (4.0 * sq * rt),
                )
            }
            DrivingCurve::LogSpiral { a, k } => {
                let f = a * (k * t).exp();
                (f, k * f, k * k * f)
            }
        }
    }
}

/// Polynomial Σ aᵢ tⁱ with analytic derivatives and antiderivative.
#[derive(Clone, Debug, PartialEq)]
pub struct Poly(pub Vec<f64>);

impl Poly {
    /// (p, p′, p″, p‴).
    pub fn eval(&self, t: f64) -> [f64; 4] {
        let mut out = [0.0; 4];
        for (i, &a) in self.0.iter().enumerate() {
            for (k, o) in out.iter_mut().enumerate() {
                if i >= k {
                    let fall: f64 = ((i - k + 1)..=i).map(|j| j as f64).product();
                    *o += a * fall * t.powi((i - k) as i32);
                }
            }
        }
        out
    }
    /// ∫₀ᵗ p.
    pub fn integral(&self, t: f64) -> f64 {
        self.0
            .iter()
            .enumerate()
            .map(|(i, &a)| a * t.powi(i as i32 + 1) / (i as f64 + 1.0))
            .sum()
    }
}

/// Case 2 transmission functions θ2 = g(θ1), g′ > 0.
#[derive(Clone, Debug, PartialEq)]
pub enum Transmission {
    /// (e) sine-function gear θ2 = k sin θ1 over |θ1| < π/2, n = k cos θ1.
    Sine { k: f64 },
    /// A user polynomial g(θ1) (g(0) should be 0).
    Polynomial(Poly),
}

impl Transmission {
    /// (g, g′, g″, g‴).
    pub fn eval(&self, t: f64) -> [f64; 4] {
        match self {
            Transmission::Sine { k } => {
                let (s, c) = t.sin_cos();
                [k * s, k * c, -k * s, -k * c]
            }
            Transmission::Polynomial(p) => p.eval(t),
        }
    }
}

/// A ratio law in one of the four design cases.
#[derive(Clone, Debug)]
pub enum Law {
    /// Case 4, the slewing design: n(θ) = c2/(c1 + θ), θ the driven angle.
    Hyperbolic { c1: f64, c2: f64 },
    /// Circular gears, n = n0.
    Constant { n0: f64 },
    /// Case 4 with a table: n = p(θ2) by PCHIP.
    RatioTable(Pchip),
    /// Case 1: the driving pitch curve r1 = f(θ1).
    Driving(DrivingCurve),
    /// Case 2: the transmission function θ2 = g(θ1).
    Transmission(Transmission),
    /// Case 3: the ratio as a function of the input, n = h(θ1).
    InputRatio(Poly),
}

impl Law {
    /// Parameter values where the law is less smooth than elsewhere (a
    /// table's points): numerical integrals split there.
    pub fn knots(&self) -> &[f64] {
        match self {
            Law::RatioTable(t) => t.knots(),
            _ => &[],
        }
    }

    pub fn param(&self) -> Param {
        match self {
            Law::Hyperbolic { .. } | Law::Constant { .. } | Law::RatioTable(_) => Param::Driven,
            Law::Driving(_) | Law::Transmission(_) | Law::InputRatio(_) => Param::Driving,
        }
    }

    /// n and its derivatives with respect to the law's parameter; `c` is the
    /// centre distance (case 1 needs it: n = f/(C − f)).
    pub fn ratio(&self, s: f64, c: f64) -> RatioPoint {
        match self {
            Law::Hyperbolic { c1, c2 } => {
                let u = c1 + s;
                RatioPoint {
                    n: c2 / u,
                    dn: -c2 / (u * u),
                    d2n: 2.0 * c2 / (u * u * u),
                }
            }
            Law::Constant { n0 } => RatioPoint {
                n: *n0,
                dn: 0.0,
                d2n: 0.0,
            },
            Law::RatioTable(p) => {
                let (n, dn, d2n) = p.eval(s);
                RatioPoint { n, dn, d2n }
            }
            Law::Driving(curve) => {
                let (f, f1, f2) = curve.eval(s);
                let g = c - f;
                RatioPoint {
                    n: f / g,
                    dn: c * f1 / (g * g),
                    d2n: c * (f2 * g + 2.0 * f1 * f1) / (g * g * g),
                }
            }
            Law::Transmission(tr) => {
                let [_, g1, g2, g3] = tr.eval(s);
                RatioPoint {
                    n: g1,
                    dn: g2,
                    d2n: g3,
                }
            }
            Law::InputRatio(h) => {
                let [n, dn, d2n, _] = h.eval(s);
                RatioPoint { n, dn, d2n }
            }
        }
    }

    /// The other gear's angle at parameter s, measured from s = 0, where a
    /// closed form exists: θ1(θ2) for driven-parameter laws, θ2(θ1) otherwise.
    pub fn other_angle_closed(&self, s: f64) -> Option<f64> {
        match self {
            // θ1 = ∫₀^θ (c1 + t)/c2 dt = (c1 θ + θ²/2)/c2.
            Law::Hyperbolic { c1, c2 } => Some((c1 * s + 0.5 * s * s) / c2),
            Law::Constant { n0 } => Some(s / n0),
            Law::Transmission(tr) => Some(tr.eval(s)[0] - tr.eval(0.0)[0]),
            Law::InputRatio(h) => Some(h.integral(s)),
            Law::Driving(DrivingCurve::LogSpiral { .. }) | Law::Driving(_) | Law::RatioTable(_) => {
                None
            }
        }
    }

    /// Closed-form inverse of [`Law::other_angle_closed`] where one exists.
    pub fn param_from_other_closed(&self, o: f64) -> Option<f64> {
        match self {
            // Invert θ1 = (c1θ + θ²/2)/c2 on the branch θ > −c1.
            Law::Hyperbolic { c1, c2 } => {
                let disc = c1 * c1 + 2.0 * c2 * o;
                (disc >= 0.0).then(|| {
                    // Written to avoid cancellation for small θ1.
                    2.0 * c2 * o / (c1 + disc.sqrt())
                })
            }
            Law::Constant { n0 } => Some(o * n0),
            _ => None,
        }
    }
}
