//! The declared uncertainty of a problem (MODEL.md §9) as samples: an
//! Owen-scrambled Sobol sequence (seeded, so a study is reproducible),
//! each coordinate mapped through its parameter's distribution, and the
//! problem with a sample's values in place. Used by the Monte Carlo
//! evaluation and by the robust design's scenario set.

use super::{DistributionSpec, ProblemSpec};

/// Sobol samples per run at most (the sequence's index range).
pub const MAX_SAMPLES: usize = 1 << 16;

/// Inverse of the standard normal CDF (Acklam's rational approximation,
/// then one Halley step on erfc: ~1e-15 relative).
fn inverse_normal(p: f64) -> f64 {
    let a = [
        -3.969683028665376e1,
        2.209460984245205e2,
        -2.759285104469687e2,
        1.383_577_518_672_69e2,
        -3.066479806614716e1,
        2.506628277459239,
    ];
    let b = [
        -5.447609879822406e1,
        1.615858368580409e2,
        -1.556989798598866e2,
        6.680131188771972e1,
        -1.328068155288572e1,
    ];
    let c = [
        -7.784894002430293e-3,
        -3.223964580411365e-1,
        -2.400758277161838,
        -2.549732539343734,
        4.374664141464968,
        2.938163982698783,
    ];
    let d = [
        7.784695709041462e-3,
        3.224671290700398e-1,
        2.445134137142996,
        3.754408661907416,
    ];
    let p = p.clamp(1e-300, 1.0 - 1e-16);
    let x = if p < 0.02425 {
        let q = (-2.0 * p.ln()).sqrt();
        (((((c[0] * q + c[1]) * q + c[2]) * q + c[3]) * q + c[4]) * q + c[5])
            / ((((d[0] * q + d[1]) * q + d[2]) * q + d[3]) * q + 1.0)
    } else if p <= 1.0 - 0.02425 {
        let q = p - 0.5;
        let r = q * q;
        (((((a[0] * r + a[1]) * r + a[2]) * r + a[3]) * r + a[4]) * r + a[5]) * q
            / (((((b[0] * r + b[1]) * r + b[2]) * r + b[3]) * r + b[4]) * r + 1.0)
    } else {
        let q = (-2.0 * (1.0 - p).ln()).sqrt();
        -(((((c[0] * q + c[1]) * q + c[2]) * q + c[3]) * q + c[4]) * q + c[5])
            / ((((d[0] * q + d[1]) * q + d[2]) * q + d[3]) * q + 1.0)
    };
    let e = 0.5 * libm::erfc(-x / std::f64::consts::SQRT_2) - p;
    let u = e * (2.0 * std::f64::consts::PI).sqrt() * (x * x / 2.0).exp();
    x - u / (1.0 + x * u / 2.0)
}

fn normal_cdf(x: f64) -> f64 {
    0.5 * libm::erfc(-x / std::f64::consts::SQRT_2)
}

/// The value of a distribution at the quantile u ∈ [0, 1).
pub fn quantile(d: &DistributionSpec, u: f64) -> f64 {
    match *d {
        DistributionSpec::Uniform { lo, hi } => lo + u * (hi - lo),
        DistributionSpec::Normal { mean, std, lo, hi } => {
            let (a, b) = (normal_cdf((lo - mean) / std), normal_cdf((hi - mean) / std));
            // A window that holds less than 1e-8 of Φ's value there cannot
            // be resolved by Φ (a std of 1e300 put every sample on the
            // mean); across it the density is flat to first order, so it
            // is sampled uniformly. (The mean lies in the window, so b ≥ ½:
            // this is a window narrower than ~1e-8 σ.)
            if !(b - a > 1e-8 * b) {
                return lo + u * (hi - lo);
            }
            (mean + std * inverse_normal(a + u * (b - a))).clamp(lo, hi)
        }
    }
}

/// The parameter vectors of `n` samples: Owen-scrambled Sobol points
/// (sobol_burley, seeded), mapped through each distribution.
pub fn sample_parameters(p: &ProblemSpec, n: usize, seed: u32) -> Vec<Vec<f64>> {
    (0..n.min(MAX_SAMPLES))
        .map(|i| {
            p.uncertainty
                .iter()
                .enumerate()
                .map(|(d, u)| {
                    let x = f64::from(sobol_burley::sample(i as u32, d as u32, seed));
                    quantile(&u.distribution, x)
                })
                .collect()
        })
        .collect()
}

/// The problem with one sample's parameters in place (relative ones
/// multiply the nominal value); validated like any problem file.
pub fn perturbed(p: &ProblemSpec, values: &[f64]) -> Result<ProblemSpec, String> {
    // A sample is a plain problem: no uncertainty, no scenario set.
    let mut plain = p.clone();
    plain.uncertainty.clear();
    if let Some(d) = plain.design.as_mut() {
        d.robust = None;
    }
    let mut v = serde_json::to_value(&plain).map_err(|e| e.to_string())?;
    for (u, &x) in p.uncertainty.iter().zip(values) {
        let ptr = super::pointer(&u.path).ok_or_else(|| format!("bad path `{}`", u.path))?;
        let slot = v
            .pointer_mut(&ptr)
            .ok_or_else(|| format!("`{}` names no number", u.path))?;
        let nominal = slot
            .as_f64()
            .ok_or_else(|| format!("`{}` is not a number", u.path))?;
        let value = if u.relative { nominal * x } else { x };
        *slot = serde_json::Value::from(value);
    }
    let text = serde_json::to_string(&v).map_err(|e| e.to_string())?;
    super::parse(&text).map_err(|errors| {
        errors
            .iter()
            .map(|e| e.to_string())
            .collect::<Vec<_>>()
            .join("; ")
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_truncated_normal_inverts_its_cdf() {
        for p in [1e-6, 0.01, 0.3, 0.5, 0.77, 0.99, 1.0 - 1e-9] {
            let x = inverse_normal(p);
            assert!((normal_cdf(x) - p).abs() < 1e-12 * p.max(1e-3), "{p}: {x}");
        }
        let d = DistributionSpec::Normal {
            mean: 1.0,
            std: 0.1,
            lo: 0.9,
            hi: 1.3,
        };
        assert!((quantile(&d, 0.0) - 0.9).abs() < 1e-12);
        assert!((quantile(&d, 1.0 - 1e-15) - 1.3).abs() < 1e-6);
        // The median of N(1, 0.1) truncated to [0.9, 1.3]: Φ⁻¹ of the mid
        // mass, above the mean because more is cut below.
        let m = quantile(&d, 0.5);
        let (a, b) = (normal_cdf(-1.0), normal_cdf(3.0));
        assert!((normal_cdf((m - 1.0) / 0.1) - (a + b) / 2.0).abs() < 1e-12);
    }

    #[test]
    fn windows_the_cdf_cannot_resolve_are_still_spread_over() {
        // std 1e300 on [0, 0.5]: flat, so uniform (every sample was 0.25).
        let flat = DistributionSpec::Normal {
            mean: 0.25,
            std: 1e300,
            lo: 0.0,
            hi: 0.5,
        };
        for u in [0.0, 0.1, 0.5, 0.9] {
            assert!((quantile(&flat, u) - 0.5 * u).abs() < 1e-15, "{u}");
        }
    }
}
