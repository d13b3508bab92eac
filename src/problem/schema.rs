//! The JSON problem schema (serde types). Every quantity carries its unit in
//! the field name (`_m`, `_kg`, `_s`, …); angles are [`Angle`] objects that
//! name their unit (`{"deg": 90}` or `{"rad": 1.5708}`), never a bare number.
//! Unknown fields are rejected everywhere (`deny_unknown_fields`).

use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

/// An angle with an explicit unit. Stored in radians; read from
/// `{"rad": x}` or `{"deg": x}` (a bare number is rejected: no unit guessing).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Angle(pub f64);

impl Angle {
    pub fn rad(self) -> f64 {
        self.0
    }
    pub fn from_deg(d: f64) -> Self {
        Angle(d.to_radians())
    }
}

/// A closed interval of angles, `{"rad": [lo, hi]}` or `{"deg": [lo, hi]}`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct AngleRange {
    pub lo: f64,
    pub hi: f64,
}

/// Reads `{"rad": v}` / `{"deg": v}` for any value type `V`, converting degrees.
struct UnitVisitor<V>(std::marker::PhantomData<V>, &'static str);

trait ToRad: Sized {
    fn to_rad(self) -> Self;
}
impl ToRad for f64 {
    fn to_rad(self) -> Self {
        self.to_radians()
    }
}
impl ToRad for [f64; 2] {
    fn to_rad(self) -> Self {
        [self[0].to_radians(), self[1].to_radians()]
    }
}

impl<'de, V: Deserialize<'de> + ToRad> serde::de::Visitor<'de> for UnitVisitor<V> {
    type Value = V;
    fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
        write!(f, "{}", self.1)
    }
    fn visit_f64<E: serde::de::Error>(self, _: f64) -> Result<V, E> {
        Err(E::custom(format!("missing unit: {}", self.1)))
    }
    fn visit_i64<E: serde::de::Error>(self, _: i64) -> Result<V, E> {
        Err(E::custom(format!("missing unit: {}", self.1)))
    }
    fn visit_u64<E: serde::de::Error>(self, _: u64) -> Result<V, E> {
        Err(E::custom(format!("missing unit: {}", self.1)))
    }
    fn visit_map<A: serde::de::MapAccess<'de>>(self, mut map: A) -> Result<V, A::Error> {
        use serde::de::Error;
        let mut out: Option<V> = None;
        while let Some(key) = map.next_key::<String>()? {
            let v: V = map.next_value()?;
            let v = match key.as_str() {
                "rad" => v,
                "deg" => v.to_rad(),
                other => {
                    return Err(A::Error::custom(format!(
                        "unknown angle unit `{other}`: {}",
                        self.1
                    )))
                }
            };
            if out.replace(v).is_some() {
                return Err(A::Error::custom(format!("two units given: {}", self.1)));
            }
        }
        out.ok_or_else(|| A::Error::custom(format!("missing unit: {}", self.1)))
    }
}

impl<'de> Deserialize<'de> for Angle {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        let v: f64 = d.deserialize_any(UnitVisitor(
            std::marker::PhantomData,
            "write an angle as {\"rad\": x} or {\"deg\": x}",
        ))?;
        if !v.is_finite() {
            return Err(serde::de::Error::custom("angle must be finite"));
        }
        Ok(Angle(v))
    }
}

impl Serialize for Angle {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        use serde::ser::SerializeMap;
        let mut m = s.serialize_map(Some(1))?;
        m.serialize_entry("rad", &self.0)?;
        m.end()
    }
}

impl<'de> Deserialize<'de> for AngleRange {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        let [lo, hi]: [f64; 2] = d.deserialize_any(UnitVisitor(
            std::marker::PhantomData,
            "write an angle range as {\"rad\": [lo, hi]} or {\"deg\": [lo, hi]}",
        ))?;
        Ok(AngleRange { lo, hi })
    }
}

impl Serialize for AngleRange {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        use serde::ser::SerializeMap;
        let mut m = s.serialize_map(Some(1))?;
        m.serialize_entry("rad", &[self.lo, self.hi])?;
        m.end()
    }
}

/// The whole problem file.
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ProblemSpec {
    pub name: String,
    #[serde(default)]
    pub description: String,
    /// One noncircular pair per driven joint.
    pub pairs: Vec<PairSpec>,
    pub slew: SlewSpec,
    /// The structure and its actuators; absent for geometry-only problems.
    #[serde(default)]
    pub plant: Option<PlantSpec>,
    #[serde(default)]
    pub control: Option<ControlSpec>,
    #[serde(default)]
    pub design: Option<DesignSpec>,
    #[serde(default)]
    pub simulation: SimulationSpec,
    /// Uncertain parameters for `slewgear robust` (MODEL.md §9); absent
    /// from the canonical form when empty, so problem hashes stay as they
    /// were without it.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub uncertainty: Vec<UncertainSpec>,
}

/// One uncertain parameter: a number of the problem file and its
/// distribution.
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct UncertainSpec {
    /// Where the number sits in the problem file, as a field path:
    /// `plant.one_beam.beam.youngs_modulus_pa`,
    /// `plant.one_beam.beam.damping_ratios[0]`.
    pub path: String,
    pub distribution: DistributionSpec,
    /// The distribution's values multiply the nominal value (a factor
    /// around 1) instead of replacing it.
    #[serde(default)]
    pub relative: bool,
}

/// A parameter's distribution.
#[derive(Clone, Copy, Debug, Serialize, Deserialize, PartialEq)]
#[serde(rename_all = "snake_case", deny_unknown_fields)]
pub enum DistributionSpec {
    /// Uniform on [lo, hi].
    Uniform { lo: f64, hi: f64 },
    /// Normal with `mean` and `std`, truncated to [lo, hi].
    Normal {
        mean: f64,
        std: f64,
        lo: f64,
        hi: f64,
    },
}

#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PairSpec {
    /// Pivot distance C (m).
    pub center_distance_m: f64,
    pub law: LawSpec,
    /// Ratio n0 of the circular baseline pair (MODEL.md §7).
    #[serde(default = "one")]
    pub baseline_ratio: f64,
    /// Margin m of the design range [−m, θd + m] (MODEL.md §1).
    #[serde(default = "default_margin")]
    pub design_margin: Angle,
    #[serde(default)]
    pub limits: GearLimitsSpec,
}

fn one() -> f64 {
    1.0
}
fn default_margin() -> Angle {
    Angle::from_deg(5.0)
}

/// Ratio laws that can be written in a problem file (MODEL.md §1).
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(rename_all = "snake_case", deny_unknown_fields)]
pub enum LawSpec {
    /// n(θ) = c2/(c1 + θ), θ the driven angle from the slew start.
    Hyperbolic { c1: Angle, c2: Angle },
    /// Circular gears, n = ratio.
    Constant { ratio: f64 },
    /// n(θ) by monotone cubic interpolation of (θ, n) points, θ in `angle_unit`.
    RatioTable {
        angle_unit: AngleUnit,
        points: Vec<[f64; 2]>,
    },
}

#[derive(Clone, Copy, Debug, Serialize, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum AngleUnit {
    Rad,
    Deg,
}

impl AngleUnit {
    pub fn to_rad(self, v: f64) -> f64 {
        match self {
            AngleUnit::Rad => v,
            AngleUnit::Deg => v.to_radians(),
        }
    }
}

#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GearLimitsSpec {
    /// Maximum cam extent (default 300°; a revolution is a hard limit).
    #[serde(default = "default_band")]
    pub band_limit: Angle,
    /// Minimum pitch radius as a fraction of C (default 0.1).
    #[serde(default = "default_min_radius")]
    pub min_radius_fraction: f64,
    /// Minimum convexity margin min κ·r_max (default 0).
    #[serde(default)]
    pub min_convexity_margin: f64,
}

fn default_band() -> Angle {
    Angle::from_deg(300.0)
}
fn default_min_radius() -> f64 {
    0.1
}

impl Default for GearLimitsSpec {
    fn default() -> Self {
        GearLimitsSpec {
            band_limit: default_band(),
            min_radius_fraction: default_min_radius(),
            min_convexity_margin: 0.0,
        }
    }
}

#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SlewSpec {
    /// One entry per joint, in joint order.
    pub joints: Vec<JointSlewSpec>,
    /// Horizon T (s); required when the problem has a plant.
    #[serde(default)]
    pub duration_s: Option<f64>,
    /// T_req (s) by which the slew must be done; required with a plant.
    #[serde(default)]
    pub required_time_s: Option<f64>,
}

#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct JointSlewSpec {
    #[serde(default = "zero_angle")]
    pub start: Angle,
    pub target: Angle,
}

fn zero_angle() -> Angle {
    Angle(0.0)
}

#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(rename_all = "snake_case", deny_unknown_fields)]
pub enum PlantSpec {
    OneBeam(OneBeamSpec),
    TwoBeam(TwoBeamSpec),
}

#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OneBeamSpec {
    pub beam: BeamSpec,
    pub hub_inertia_kg_m2: f64,
    #[serde(default)]
    pub payload: Option<PayloadSpec>,
    pub drive: DriveSpec,
    pub sensors: SensorSpec,
}

#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TwoBeamSpec {
    pub link1: BeamSpec,
    pub link2: BeamSpec,
    pub hub_inertia_kg_m2: f64,
    pub joint_hub: PayloadSpec,
    pub payload: PayloadSpec,
    /// Motor 1 (θ1) then motor 2 (θ2).
    pub drives: Vec<DriveSpec>,
    /// Sensors of joint 1 / link 1, then of joint 2 / link 2.
    pub sensors: Vec<SensorSpec>,
}

#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BeamSpec {
    pub length_m: f64,
    pub width_m: f64,
    pub thickness_m: f64,
    pub density_kg_m3: f64,
    pub youngs_modulus_pa: f64,
    /// Number of clamped–free assumed modes.
    pub modes: usize,
    /// Modal damping ratios ζᵢ (default: all zero).
    #[serde(default)]
    pub damping_ratios: Option<Vec<f64>>,
}

impl BeamSpec {
    /// Mass per length ρ (kg/m).
    pub fn mass_per_length(&self) -> f64 {
        self.density_kg_m3 * self.width_m * self.thickness_m
    }
    /// Bending stiffness EI (N·m²) of the rectangular section.
    pub fn bending_stiffness(&self) -> f64 {
        self.youngs_modulus_pa * self.width_m * self.thickness_m.powi(3) / 12.0
    }
}

/// A rigid body (mass and inertia about its own centre), used for payloads
/// and the joint hub.
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PayloadSpec {
    pub mass_kg: f64,
    pub inertia_kg_m2: f64,
}

#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DriveSpec {
    pub motor: MotorSpec,
    /// Step-down of the gearbox: motor turns per gearbox output turn
    /// (n_p = 1 / gearbox_reduction).
    pub gearbox_reduction: f64,
}

#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MotorSpec {
    pub resistance_ohm: f64,
    pub torque_constant_n_m_per_a: f64,
    pub back_emf_v_s_per_rad: f64,
    pub viscous_drag_n_m_s_per_rad: f64,
    pub rotor_inertia_kg_m2: f64,
    pub max_voltage_v: f64,
}

#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SensorSpec {
    pub potentiometer_v_per_rad: f64,
    pub tachometer_v_s_per_rad: f64,
    pub strain_gauge_v_per_strain: f64,
    /// Gauge positions along the beam (m) — or give `gauge_positions_fraction`.
    #[serde(default)]
    pub gauge_positions_m: Option<Vec<f64>>,
    /// Gauge positions as fractions of the beam length.
    #[serde(default)]
    pub gauge_positions_fraction: Option<Vec<f64>>,
}

#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ControlSpec {
    pub lqr: LqrSpec,
    /// Output-feedback gains G (rows: motors; columns: outputs). Absent: G₀.
    #[serde(default)]
    pub gains: Option<Vec<Vec<f64>>>,
}

#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LqrSpec {
    /// Diagonal of Q on x = [ξ − ξd; ξ̇].
    pub q_diag: Vec<f64>,
    /// Diagonal of R (one per motor).
    pub r_diag: Vec<f64>,
}

#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DesignSpec {
    pub c1_bounds: AngleRange,
    pub c2_bounds: AngleRange,
    /// Bounds of the constant ratio n0 of each circular pair in case 3
    /// (the best circular design), `[lo, hi]` (default [0.25, 4]).
    #[serde(default = "default_n0_bounds")]
    pub n0_bounds: [f64; 2],
    /// Each gain Gᵢ is bounded by ±factor·|G₀ᵢ| (MODEL.md §7).
    #[serde(default = "default_gain_factor")]
    pub gain_bound_factor: f64,
    /// Metric → weight; the objective is the weighted sum.
    #[serde(deserialize_with = "objective_weights")]
    pub objective: BTreeMap<Metric, f64>,
    #[serde(default)]
    pub constraints: ConstraintSpec,
    /// Number of deterministic multistart points (1 = the given start only).
    #[serde(default = "one_usize")]
    pub multistart: usize,
    /// How the max-over-time constraints reach the optimiser:
    /// `"peaks_then_ks"` (default), `"both"`, `"peaks"` or
    /// `{"ks": {"rho": 100}}` (see the README).
    #[serde(default)]
    pub time_maxima: TimeMaxima,
    /// Robust design (MODEL.md §9): adds case 6, the design optimised over
    /// a fixed scenario set of the problem's `uncertainty`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub robust: Option<RobustDesignSpec>,
}

/// Case 6 (MODEL.md §9): c1, c2 and the gains optimised for the mean plus
/// κ standard deviations of the objective over the nominal plant and
/// `scenarios` samples of `uncertainty`, every constraint on every
/// scenario; then checked, with case 4, by a Monte Carlo of
/// `check_samples` fresh samples.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct RobustDesignSpec {
    /// Samples in the scenario set besides the nominal plant (1 to 64).
    pub scenarios: usize,
    /// Weight of the standard deviation (default 0: the mean).
    #[serde(default)]
    pub kappa: f64,
    /// Seed of the scenario set's Sobol sequence (default 2; the Monte
    /// Carlo check uses another stream, so its samples are fresh).
    #[serde(default = "default_scenario_seed")]
    pub seed: u32,
    /// Samples of the Monte Carlo check of cases 4 and 6 (default 1000;
    /// 0 skips it).
    #[serde(default = "default_check_samples")]
    pub check_samples: usize,
}

fn default_scenario_seed() -> u32 {
    2
}

fn default_check_samples() -> usize {
    1000
}

/// The smooth form of the max-over-time constraints (MODEL.md §7): per
/// fixed window, the values of its largest local maxima at fixed sample
/// numbers (an exchange method), or one Kreisselmeier–Steinhauser value of
/// sharpness ρ per unit of the constraint's scale — or a choice of both:
/// the peaks, and KS only for a case the peaks did not bring to a
/// converged, verified optimum (the default), or each case optimised in
/// each form, the better converged, verified result kept.
#[derive(Clone, Copy, Debug, Default, Serialize, Deserialize, PartialEq)]
#[serde(rename_all = "snake_case", deny_unknown_fields)]
pub enum TimeMaxima {
    #[default]
    PeaksThenKs,
    Both,
    Peaks,
    Ks {
        rho: f64,
    },
}

/// The KS sharpness of the `both` and `peaks_then_ks` choices.
pub const KS_RHO: f64 = 100.0;

impl TimeMaxima {
    /// How a report names the form.
    pub fn describe(self) -> String {
        match self {
            TimeMaxima::PeaksThenKs => "candidate peaks, KS where they fail".into(),
            TimeMaxima::Both => "both".into(),
            TimeMaxima::Peaks => "candidate peaks".into(),
            TimeMaxima::Ks { rho } => format!("KS ρ = {rho}"),
        }
    }

    /// The single forms a choice runs, in order.
    pub fn forms(self) -> Vec<TimeMaxima> {
        match self {
            TimeMaxima::Both | TimeMaxima::PeaksThenKs => {
                vec![TimeMaxima::Peaks, TimeMaxima::Ks { rho: KS_RHO }]
            }
            f => vec![f],
        }
    }

    /// Whether a case's first converged, verified form ends the choice
    /// (the later forms run only where the earlier did not get there).
    pub fn stops_at_success(self) -> bool {
        self == TimeMaxima::PeaksThenKs
    }

    /// Whether a result in `form` is this choice's fallback: a later form
    /// that ran because the first did not succeed.
    pub fn fell_back_to(self, form: TimeMaxima) -> bool {
        self.stops_at_success() && self.forms().first() != Some(&form)
    }
}

fn default_gain_factor() -> f64 {
    20.0
}
fn default_n0_bounds() -> [f64; 2] {
    [0.25, 4.0]
}
fn one_usize() -> usize {
    1
}

#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ConstraintSpec {
    #[serde(default = "d_undershoot")]
    pub max_undershoot: f64,
    #[serde(default = "d_overshoot")]
    pub max_overshoot: f64,
    #[serde(default = "d_residual")]
    pub max_residual_tip_m: f64,
    /// σ_min: closed-loop eigenvalues must satisfy Re λ ≤ −σ_min (1/s).
    #[serde(default = "d_sigma")]
    pub min_stability_margin_per_s: f64,
}

fn d_undershoot() -> f64 {
    0.02
}
fn d_overshoot() -> f64 {
    0.01
}
fn d_residual() -> f64 {
    1e-4
}
fn d_sigma() -> f64 {
    0.05
}

impl Default for ConstraintSpec {
    fn default() -> Self {
        ConstraintSpec {
            max_undershoot: d_undershoot(),
            max_overshoot: d_overshoot(),
            max_residual_tip_m: d_residual(),
            min_stability_margin_per_s: d_sigma(),
        }
    }
}

/// Integrator settings used for scoring (defaults documented per field).
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct SimulationSpec {
    /// The integrator of the scoring slews: `auto` (default: a design run
    /// measures DOPRI5, DOP853 and lawson5 against a tight reference and
    /// keeps the one of least work that meets the scoring accuracy — see
    /// `design::accuracy`; single slews use DOP853), `dopri5`, `dop853` or
    /// `lawson5` (the exponential one).
    #[serde(default)]
    pub integrator: IntegratorSpec,
    /// Relative tolerance of the step control (1e-7).
    #[serde(default = "d_rtol")]
    pub rtol: f64,
    /// Absolute tolerance, scaled per state component (1e-9).
    #[serde(default = "d_atol")]
    pub atol: f64,
    /// Step limit; a slew needing more is a failed evaluation (200 000).
    #[serde(default = "d_max_steps")]
    pub max_steps: usize,
}

fn d_rtol() -> f64 {
    1e-7
}
fn d_atol() -> f64 {
    1e-9
}
fn d_max_steps() -> usize {
    200_000
}

/// The integrator a problem file asks for.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum IntegratorSpec {
    #[default]
    Auto,
    Dopri5,
    Dop853,
    Lawson5,
}

impl Default for SimulationSpec {
    fn default() -> Self {
        SimulationSpec {
            integrator: Default::default(),
            rtol: d_rtol(),
            atol: d_atol(),
            max_steps: d_max_steps(),
        }
    }
}

/// A metric an objective may weight (MODEL.md §6), by its name in problem
/// files. Declared in the names' alphabetical order, so a weight map keeps
/// the order (and the objective's sum the arithmetic) of its names.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Metric {
    ElectricalEnergy,
    FinalError,
    PeakCurrent,
    PeakTorque,
    PeakVoltage,
    QuadraticIndex,
    ResidualTip,
    SettleBandError,
    TipIse,
    TipPeak,
    TipRms,
}

impl Metric {
    /// Whether the metric is a peak of a motion signal (voltage, current,
    /// torque), which a slew samples only when asked (the others come from
    /// the positions and the integrals).
    pub fn needs_motion(self) -> bool {
        matches!(
            self,
            Metric::PeakCurrent | Metric::PeakTorque | Metric::PeakVoltage
        )
    }

    /// Every metric, in order.
    pub const ALL: [Metric; 11] = [
        Metric::ElectricalEnergy,
        Metric::FinalError,
        Metric::PeakCurrent,
        Metric::PeakTorque,
        Metric::PeakVoltage,
        Metric::QuadraticIndex,
        Metric::ResidualTip,
        Metric::SettleBandError,
        Metric::TipIse,
        Metric::TipPeak,
        Metric::TipRms,
    ];

    /// The name problem and result files use.
    pub fn name(self) -> &'static str {
        match self {
            Metric::ElectricalEnergy => "electrical_energy",
            Metric::FinalError => "final_error",
            Metric::PeakCurrent => "peak_current",
            Metric::PeakTorque => "peak_torque",
            Metric::PeakVoltage => "peak_voltage",
            Metric::QuadraticIndex => "quadratic_index",
            Metric::ResidualTip => "residual_tip",
            Metric::SettleBandError => "settle_band_error",
            Metric::TipIse => "tip_ise",
            Metric::TipPeak => "tip_peak",
            Metric::TipRms => "tip_rms",
        }
    }

    /// The metric of a name, if it is one.
    pub fn from_name(name: &str) -> Option<Metric> {
        Metric::ALL.into_iter().find(|m| m.name() == name)
    }
}

impl std::fmt::Display for Metric {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// A design: what `slewgear simulate --design` reads and a design run writes
/// (`result.json`'s `design` member has the same form).
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DesignFileSpec {
    /// `slewgear-design-1` in a standalone design file (`design.json`);
    /// absent inside result.json and in hand-written files.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub format: Option<String>,
    /// Name of the problem the design is for (checked against the problem).
    pub problem: String,
    /// One law per gear pair.
    pub laws: Vec<LawSpec>,
    /// Output-feedback gains G (rows = motors, columns = outputs).
    pub gains: Vec<Vec<f64>>,
    /// Why the run that wrote it is no converged, verified design (its
    /// verdict's sentences); absent when it is one. `simulate --design`,
    /// `gear --design` and `robust` say so before they use it.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub unconverged: Vec<String>,
}

impl DesignFileSpec {
    /// A notice for a command about to use this design from `file`, when
    /// the run that wrote it did not converge or verify.
    pub fn unconverged_notice(&self, file: &std::path::Path) -> Option<String> {
        (!self.unconverged.is_empty()).then(|| {
            format!(
                "note: {} is from a run that is NOT A CONVERGED DESIGN ({}); it is used as given",
                file.display(),
                self.unconverged.join("; ")
            )
        })
    }
}

/// A JSON object of metric names to weights whose keys are unique (serde's
/// map would keep the last of a key given twice without a word) and each a
/// [`Metric`] (an unknown one is named, with the list of known ones).
fn objective_weights<'de, D: serde::Deserializer<'de>>(
    d: D,
) -> Result<BTreeMap<Metric, f64>, D::Error> {
    struct Weights;
    impl<'de> serde::de::Visitor<'de> for Weights {
        type Value = BTreeMap<Metric, f64>;
        fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
            f.write_str("an object of metric names to numbers")
        }
        fn visit_map<A: serde::de::MapAccess<'de>>(
            self,
            mut m: A,
        ) -> Result<Self::Value, A::Error> {
            let mut out = BTreeMap::new();
            while let Some((k, v)) = m.next_entry::<String, f64>()? {
                let Some(metric) = Metric::from_name(&k) else {
                    let known: Vec<&str> = Metric::ALL.iter().map(|m| m.name()).collect();
                    return Err(serde::de::Error::custom(format!(
                        "`{k}` is not a metric an objective can weight; known: {}",
                        known.join(", ")
                    )));
                };
                if out.insert(metric, v).is_some() {
                    return Err(serde::de::Error::custom(format!("`{k}` is given twice")));
                }
            }
            Ok(out)
        }
    }
    d.deserialize_map(Weights)
}
