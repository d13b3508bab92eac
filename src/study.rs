//! A study: the plants, gains and settings one problem file implies, built
//! once and shared by `simulate` and the design runs. This is where the
//! problem schema meets the models (MODEL.md §7: the LQR gains G₀ are those
//! of the circular plant, used for cases 1 and 2). Everything above it
//! sees a plant through [`PlantModel`] and a [`Study`] of any structure;
//! of the library above the models, only [`Study::new`] builds by
//! structure (the problem's validation and the `check` command read its
//! section too).

use crate::control::{eigenvalues, lqr_gains, CareError, Eig, LqrGains};
use crate::gear::{law_from_spec, Law, SlewGear};
use crate::model::actuator::Motor;
use crate::model::{OneBeam, Shaper, TwoBeam};
use crate::problem::{
    DesignFileSpec, FieldError, IntegratorSpec, PlantSpec, ProblemSpec, SimulationSpec,
};
use crate::sim::integrator::Method;
use crate::sim::{simulate_one_beam, RunOptions, RunTrace, SimError, SimSettings, SlewResult};
use nalgebra::{DMatrix, DVector};

/// A design's gains may be at most this many times the largest LQR gain.
pub const MAX_GAIN_OVER_G0: f64 = 1e6;

/// Gains (rows of G at `path`) that are not finite or are beyond
/// [`MAX_GAIN_OVER_G0`] × the largest |G₀ᵢⱼ|: beyond a million times the
/// largest LQR gain a loop is no design (its poles leave the integrator
/// nothing but step-size underflow).
fn gain_errors(path: &str, gains: &[Vec<f64>], g0: &DMatrix<f64>) -> Vec<FieldError> {
    let most = MAX_GAIN_OVER_G0 * g0.iter().fold(1.0f64, |a, v| a.max(v.abs()));
    let mut errs = Vec::new();
    for (i, row) in gains.iter().enumerate() {
        for (j, v) in row.iter().enumerate() {
            let reason = if !v.is_finite() {
                format!("must be finite, got {v}")
            } else if v.abs() > most {
                format!("{v:e} is beyond {most:.3e} ({MAX_GAIN_OVER_G0:e} × the largest LQR gain)")
            } else {
                continue;
            };
            errs.push(FieldError {
                path: format!("{path}[{i}][{j}]"),
                reason,
            });
        }
    }
    errs
}

#[derive(Debug, thiserror::Error)]
pub enum StudyError {
    #[error("this problem has no plant: {0}")]
    NoPlant(String),
    #[error("LQR of the circular plant failed: {0}")]
    Lqr(#[from] CareError),
    /// The plant is numerically degenerate or its drives cannot make the
    /// slew; says how (found before the LQR, which would fail or give
    /// meaningless gains).
    #[error("the plant cannot be designed for: {0}")]
    Degenerate(String),
    #[error("{}", .0.iter().map(|e| e.to_string()).collect::<Vec<_>>().join("; "))]
    Invalid(Vec<FieldError>),
}

/// The one-beam study of a problem.
#[derive(Clone, Debug)]
pub struct OneBeamStudy {
    pub problem: ProblemSpec,
    /// The circular baseline plant (n_g = n0).
    pub circular: OneBeam,
    /// The plant with the problem file's law.
    pub noncircular: OneBeam,
    /// LQR of the circular plant and its output-feedback G₀.
    pub lqr: LqrGains,
    pub q_diag: Vec<f64>,
    pub r: f64,
    pub settings: SimSettings,
}

impl OneBeamStudy {
    pub fn new(problem: &ProblemSpec) -> Result<Self, StudyError> {
        let spec = match &problem.plant {
            Some(PlantSpec::OneBeam(o)) => o,
            Some(PlantSpec::TwoBeam(_)) => {
                return Err(StudyError::NoPlant(format!(
                    "{} is a two-beam problem",
                    problem.name
                )))
            }
            None => return Err(StudyError::NoPlant(problem.name.clone())),
        };
        let ctrl = problem.control.as_ref().ok_or_else(|| {
            StudyError::Invalid(vec![FieldError {
                path: "control".into(),
                reason: "missing: a plant needs its control section (LQR weights)".into(),
            }])
        })?;
        let pair = &problem.pairs[0];
        let joint = &problem.slew.joints[0];
        let circular = OneBeam::new(spec, &problem.slew, SlewGear::from_spec(pair, joint, true));
        let noncircular =
            OneBeam::new(spec, &problem.slew, SlewGear::from_spec(pair, joint, false));
        usable(&circular)?;
        let (a, b) = circular.linearise();
        let lqr = lqr_gains(&a, &b, &ctrl.lqr.q_diag, &ctrl.lqr.r_diag, &circular.cf)?;
        Ok(OneBeamStudy {
            problem: problem.clone(),
            circular,
            noncircular,
            lqr,
            q_diag: ctrl.lqr.q_diag.clone(),
            r: ctrl.lqr.r_diag[0],
            settings: sim_settings(&problem.simulation),
        })
    }

    /// Simulates a plant with gains G.
    pub fn simulate(
        &self,
        plant: &OneBeam,
        g: &DMatrix<f64>,
        opts: RunOptions<'_>,
    ) -> Result<(SlewResult, RunTrace), SimError> {
        simulate_one_beam(plant, g, &self.q_diag, self.r, &self.settings, opts)
    }
}

/// A mass matrix whose condition number exceeds this cannot be solved
/// with f64 to any useful accuracy (1e16 / 1e12 leaves 4 digits).
const MAX_MASS_CONDITION: f64 = 1e12;

/// Natural frequencies of one structure spread wider than this (a beam's
/// first and twelfth modes are ~150 apart) leave the slowest, barely damped
/// mode indistinguishable from the imaginary axis in the LQR's Hamiltonian.
const MAX_FREQUENCY_SPREAD: f64 = 1e4;

/// A drive that cannot accelerate its joint (the structure turning
/// rigidly) by this fraction of what the slew needs (4·|θd − θ0|/T_req², a
/// bang-bang slew) at full voltage cannot make the slew, and leaves the
/// LQR a nearly uncontrollable pair.
const MIN_AUTHORITY: f64 = 1e-3;

/// G₀ must stabilise the loop where it is what runs: a design run starts
/// from it (case 1, the optimiser's start) and `simulate` runs it when no
/// gains are given. A pole left with a time constant beyond 1 000 slew
/// durations (or a pole that is not finite) is a loop whose slew never
/// settles: mostly sensors that cannot reproduce the LQR's state feedback
/// — a sensor gain many orders off the others (1e-12 V/rad, 1e300
/// V/strain) — or LQR weights that leave the LQR's own loop as slow.
/// Other studies (robust samples and scenarios, uncertainty ends) run
/// gains of their own and are not held to their G₀.
fn stabilising(lqr: &LqrGains, duration_s: f64) -> Result<(), StudyError> {
    let floor = -1.0 / (1000.0 * duration_s);
    let worst = |eigs: &[Eig]| {
        eigs.iter().fold(f64::NEG_INFINITY, |w, e| {
            if e.re.is_finite() && e.im.is_finite() {
                w.max(e.re)
            } else {
                f64::INFINITY
            }
        })
    };
    let (output, state) = (worst(&lqr.eig_output), worst(&lqr.eig_state));
    if output < floor {
        return Ok(());
    }
    let why = if state < floor {
        "the sensors cannot reproduce the LQR's state feedback: check the sensor gains (one many \
         orders from the others is not seen) and that the sensors measure the angles"
    } else {
        "the LQR's own state feedback leaves it as slow: its weights (control.lqr) barely \
         penalise the angles"
    };
    Err(StudyError::Degenerate(format!(
        "the LQR's output feedback G₀ does not settle the loop (largest real part of its poles \
         {output:.3e}, against −1/(1000 × the {duration_s} s slew) = {floor:.1e}): {why}"
    )))
}

/// What is physically wrong with a plant no design can be made for: an
/// ill-conditioned mass matrix (inertias many orders apart: a huge
/// payload, a rotor reflected through a tiny reduction), natural
/// frequencies too far apart, or a drive without authority (a huge
/// reduction, a tiny voltage limit); `Ok` for a usable plant. Checked
/// before the LQR: such a plant fails it, or passes it with gains that
/// mean nothing (a hub of 1e12 kg·m² left a closed loop at Re λ = 0).
fn usable(plant: &dyn PlantModel) -> Result<(), StudyError> {
    let (m, k, b) = plant.linear_parts();
    let drives = plant.motors();
    let slews: Vec<f64> = (0..plant.joints())
        .map(|j| plant.target(j) - plant.start(j))
        .collect();
    let t_req = plant.required_time();
    // Bounded iterations: this diagnoses plants whose numbers may be absurd.
    let sym_eig = |m: DMatrix<f64>| {
        nalgebra::SymmetricEigen::try_new(m.clone(), f64::EPSILON, 1000 * m.nrows().max(1))
            .map_or_else(
                || DVector::from_element(m.nrows(), f64::NAN),
                |e| e.eigenvalues,
            )
    };
    let eig = sym_eig(m.clone());
    let (lo, hi) = eig.iter().fold((f64::INFINITY, 0.0f64), |(l, h), v| {
        (l.min(v.abs()), h.max(v.abs()))
    });
    let cond = hi / lo;
    let mut why = Vec::new();
    if !m.iter().all(|v| v.is_finite()) || !hi.is_finite() {
        why.push(
            "the mass matrix at the target is not finite: the plant's numbers (lengths, masses, \
             inertias) overflow the arithmetic"
                .to_string(),
        );
    } else if !(cond < MAX_MASS_CONDITION) {
        why.push(format!(
            "the mass matrix at the target is ill-conditioned (condition number {cond:.1e}, eigenvalues \
             {lo:.2e} to {hi:.2e} kg·m²): inertias this many orders apart (payload, hub, rotor inertia \
             reflected through the reduction) leave no accurate digits"
        ));
    }
    // Natural frequencies of the free structure: ω² = eig(L⁻¹ K L⁻ᵀ),
    // M = L Lᵀ (the rigid-body zero left out).
    if let Some(ch) = m.clone().cholesky() {
        let linv = ch.l().try_inverse().unwrap_or_else(|| m.clone() * f64::NAN);
        let kk = &linv * &k * linv.transpose();
        let w2 = sym_eig((&kk + kk.transpose()) * 0.5);
        let top = w2.iter().fold(0.0f64, |a, v| a.max(*v));
        let flex: Vec<f64> = w2
            .iter()
            .filter(|v| **v > 1e-12 * top)
            .map(|v| v.sqrt())
            .collect();
        let (wl, wh) = flex
            .iter()
            .fold((f64::INFINITY, 0.0f64), |(l, h), v| (l.min(*v), h.max(*v)));
        if wh / wl > MAX_FREQUENCY_SPREAD {
            why.push(format!(
                "the structure's natural frequencies span {wl:.2e} to {wh:.2e} rad/s (a ratio of \
                 {:.1e}): a mass or stiffness many orders off the rest of the structure",
                wh / wl
            ));
        }
    }
    {
        // Turning the structure rigidly: the joint's own inertia M̃ⱼⱼ.
        for (j, (mo, slew)) in drives.iter().zip(&slews).enumerate() {
            let reach = (b[(j, j)] * mo.e_max / m[(j, j)]).abs();
            let need = 4.0 * slew.abs() / (t_req * t_req).max(1e-12);
            if reach < MIN_AUTHORITY * need {
                why.push(format!(
                    "drive {} can accelerate its joint (the structure turning rigidly) by only \
                     {reach:.2e} rad/s² at full voltage, the slew needs about {need:.2e} (check the \
                     payload, gearbox_reduction and the motor constants)",
                    j + 1
                ));
            }
        }
    }
    if why.is_empty() {
        Ok(())
    } else {
        Err(StudyError::Degenerate(why.join("; ")))
    }
}

/// The method of single slews a problem file's `integrator` asks for
/// (`auto`: DOP853, more accurate than DOPRI5 at the same cost for these
/// structures; a design run measures both, see `design::accuracy`).
pub fn integrator_method(spec: IntegratorSpec) -> Method {
    match spec {
        IntegratorSpec::Dopri5 => Method::Dopri5,
        IntegratorSpec::Lawson5 => Method::Lawson5,
        IntegratorSpec::Auto | IntegratorSpec::Dop853 => Method::Dop853,
    }
}

/// The slew settings a problem file's `simulation` section gives.
pub fn sim_settings(s: &SimulationSpec) -> SimSettings {
    let integrator = integrator_method(s.integrator);
    SimSettings {
        integrator,
        rtol: s.rtol,
        atol: s.atol,
        max_steps: s.max_steps,
        samples_per_step: integrator.samples_per_step(),
    }
}

/// Rows of a JSON matrix to a DMatrix.
pub fn rows_to_matrix(rows: &[Vec<f64>]) -> DMatrix<f64> {
    let r = rows.len();
    let c = rows.first().map_or(0, |x| x.len());
    DMatrix::from_fn(r, c, |i, j| rows[i][j])
}

/// A DMatrix as JSON rows.
pub fn matrix_to_rows(m: &DMatrix<f64>) -> Vec<Vec<f64>> {
    (0..m.nrows())
        .map(|i| (0..m.ncols()).map(|j| m[(i, j)]).collect())
        .collect()
}

/// The two-beam study of a problem: plants with the problem's laws and with
/// circular baselines, the two-input LQR of the circular plant and G₀.
#[derive(Clone, Debug)]
pub struct TwoBeamStudy {
    pub problem: ProblemSpec,
    pub circular: crate::model::TwoBeam,
    pub noncircular: crate::model::TwoBeam,
    pub lqr: LqrGains,
    pub q_diag: Vec<f64>,
    pub r: [f64; 2],
    pub settings: SimSettings,
}

impl TwoBeamStudy {
    pub fn new(problem: &ProblemSpec) -> Result<Self, StudyError> {
        let spec = match &problem.plant {
            Some(PlantSpec::TwoBeam(t)) => t,
            _ => {
                return Err(StudyError::NoPlant(format!(
                    "{} is not a two-beam problem",
                    problem.name
                )))
            }
        };
        let ctrl = problem.control.as_ref().ok_or_else(|| {
            StudyError::Invalid(vec![FieldError {
                path: "control".into(),
                reason: "missing: a plant needs its control section (LQR weights)".into(),
            }])
        })?;
        let gears = |circular: bool| {
            [0, 1]
                .map(|k| SlewGear::from_spec(&problem.pairs[k], &problem.slew.joints[k], circular))
        };
        let circular = crate::model::TwoBeam::new(spec, &problem.slew, gears(true));
        let noncircular = crate::model::TwoBeam::new(spec, &problem.slew, gears(false));
        usable(&circular)?;
        let (a, b) = circular.linearise();
        let lqr = lqr_gains(&a, &b, &ctrl.lqr.q_diag, &ctrl.lqr.r_diag, &circular.cf)?;
        Ok(TwoBeamStudy {
            problem: problem.clone(),
            circular,
            noncircular,
            lqr,
            q_diag: ctrl.lqr.q_diag.clone(),
            r: [ctrl.lqr.r_diag[0], ctrl.lqr.r_diag[1]],
            settings: sim_settings(&problem.simulation),
        })
    }

    pub fn simulate(
        &self,
        plant: &crate::model::TwoBeam,
        g: &DMatrix<f64>,
    ) -> Result<Metrics, SimError> {
        crate::sim::two_beam::simulate_two_beam(plant, g, &self.q_diag, self.r, &self.settings)
    }
}

/// What the studies, the design problem and the reports need of a
/// structure's plant model, object safe. The one-beam and two-beam models
/// implement it below; a third structure (a three-link arm, say) is its
/// model in `model/`, its kernel in `sim/` (see [`crate::sim::engine`]),
/// this trait for its model and one arm in [`Study::new`] for its problem
/// section (and its validation in `problem`) — nothing above matches on
/// the structure.
pub trait PlantModel: Send + Sync + std::fmt::Debug {
    /// Names of the outputs (the columns of G), in C_f's row order.
    fn output_labels(&self) -> Vec<String>;
    /// The gear pairs, joint order.
    fn gears(&self) -> Vec<&SlewGear>;
    /// Puts `law` on joint j's pair (same C, range and limits).
    fn set_law(&mut self, j: usize, law: Law);
    fn joints(&self) -> usize {
        self.gears().len()
    }
    /// Joint j's start and target angles.
    fn start(&self, j: usize) -> f64;
    fn target(&self, j: usize) -> f64;
    /// The motors, joint order.
    fn motors(&self) -> Vec<Motor>;
    /// T_req, and the horizon T of the slew.
    fn required_time(&self) -> f64;
    fn horizon(&self) -> f64;
    /// (A, B) of the open loop linearised at the target.
    fn linearise(&self) -> (DMatrix<f64>, DMatrix<f64>);
    /// (M, K, B) at the target (for the diagnosis of a degenerate plant).
    fn linear_parts(&self) -> (DMatrix<f64>, DMatrix<f64>, DMatrix<f64>);
    /// C_f: the outputs over the state [ξ; ξ̇].
    fn cf(&self) -> &DMatrix<f64>;
    /// The reference it follows.
    fn shaper(&self) -> &Shaper;
    fn set_shaper(&mut self, shaper: Shaper);
    /// Per joint, (its index in ξ, the slew θd − θ0), and the tip
    /// deflection rows over the state [ξ; ξ̇] of every link.
    fn slew_and_tips(&self) -> (Vec<(usize, f64)>, Vec<DVector<f64>>);
    /// One slew with output feedback G (`q_diag` and `r`, per motor,
    /// weigh the quadratic index).
    fn simulate(
        &self,
        g: &DMatrix<f64>,
        q_diag: &[f64],
        r: &[f64],
        settings: &SimSettings,
        opts: RunOptions<'_>,
    ) -> Result<Outcome, SimError>;
    fn clone_box(&self) -> Box<dyn PlantModel>;
}

/// A plant of any structure: its model behind [`PlantModel`].
#[derive(Debug)]
pub struct Plant(Box<dyn PlantModel>);

impl Clone for Plant {
    fn clone(&self) -> Self {
        Plant(self.0.clone_box())
    }
}

impl<M: PlantModel + 'static> From<M> for Plant {
    fn from(m: M) -> Self {
        Plant(Box::new(m))
    }
}

impl std::ops::Deref for Plant {
    type Target = dyn PlantModel;
    fn deref(&self) -> &Self::Target {
        self.0.as_ref()
    }
}

impl Plant {
    /// The figures' marks of joint j: T_req, its target, its motor's
    /// voltage limit, the residual limit when a design section gives one.
    pub fn marks(&self, j: usize, max_residual_tip: Option<f64>) -> crate::report::Marks {
        crate::report::Marks {
            required_time: Some(self.times().0),
            target: Some(self.target(j)),
            max_voltage: Some(self.motors()[j].e_max),
            max_residual_tip,
        }
    }
    /// (T_req, T) of the slew (T_req no later than T).
    pub fn times(&self) -> (f64, f64) {
        let t = self.horizon();
        (self.required_time().min(t), t)
    }
    /// The same plant following another reference.
    pub fn with_shaper(&self, shaper: Shaper) -> Plant {
        let mut q = self.0.clone_box();
        q.set_shaper(shaper);
        Plant(q)
    }
    /// The same plant with other laws on its pairs (same C, range, limits).
    pub fn with_laws(&self, laws: &[Law]) -> Plant {
        let mut q = self.0.clone_box();
        for (j, law) in laws.iter().enumerate().take(q.joints()) {
            q.set_law(j, law.clone());
        }
        Plant(q)
    }
}

impl PlantModel for OneBeam {
    fn output_labels(&self) -> Vec<String> {
        self.sensors.labels("")
    }
    fn gears(&self) -> Vec<&SlewGear> {
        vec![&self.drive.gear]
    }
    fn set_law(&mut self, _j: usize, law: Law) {
        self.drive.gear = self.drive.gear.with_law(law);
    }
    fn start(&self, _j: usize) -> f64 {
        self.start
    }
    fn target(&self, _j: usize) -> f64 {
        self.target
    }
    fn motors(&self) -> Vec<Motor> {
        vec![self.drive.motor]
    }
    fn required_time(&self) -> f64 {
        self.required_time
    }
    fn horizon(&self) -> f64 {
        self.horizon
    }
    fn linearise(&self) -> (DMatrix<f64>, DMatrix<f64>) {
        OneBeam::linearise(self)
    }
    fn linear_parts(&self) -> (DMatrix<f64>, DMatrix<f64>, DMatrix<f64>) {
        let (m, _, k, b) = OneBeam::linear_parts(self);
        (m, k, b)
    }
    fn cf(&self) -> &DMatrix<f64> {
        &self.cf
    }
    fn shaper(&self) -> &Shaper {
        &self.shaper
    }
    fn set_shaper(&mut self, shaper: Shaper) {
        self.shaper = shaper;
    }
    fn slew_and_tips(&self) -> (Vec<(usize, f64)>, Vec<DVector<f64>>) {
        let n = 2 * self.dof();
        let row = self.tip_row();
        let tip = DVector::from_fn(n, |i, _| row.get(i).copied().unwrap_or(0.0));
        (vec![(0, self.target - self.start)], vec![tip])
    }
    fn simulate(
        &self,
        g: &DMatrix<f64>,
        q_diag: &[f64],
        r: &[f64],
        settings: &SimSettings,
        opts: RunOptions<'_>,
    ) -> Result<Outcome, SimError> {
        let (metrics, t) =
            crate::sim::slew::simulate_one_beam_traced(self, g, q_diag, r[0], settings, opts)?;
        Ok(Outcome {
            metrics,
            plan: t.plan,
            histories: t.histories,
        })
    }
    fn clone_box(&self) -> Box<dyn PlantModel> {
        Box::new(self.clone())
    }
}

impl PlantModel for TwoBeam {
    fn output_labels(&self) -> Vec<String> {
        [0, 1]
            .iter()
            .flat_map(|&j| self.sensors[j].labels(&format!("{}", j + 1)))
            .collect()
    }
    fn gears(&self) -> Vec<&SlewGear> {
        vec![&self.drives[0].gear, &self.drives[1].gear]
    }
    fn set_law(&mut self, j: usize, law: Law) {
        self.drives[j].gear = self.drives[j].gear.with_law(law);
    }
    fn start(&self, j: usize) -> f64 {
        self.start[j]
    }
    fn target(&self, j: usize) -> f64 {
        self.target[j]
    }
    fn motors(&self) -> Vec<Motor> {
        vec![self.drives[0].motor, self.drives[1].motor]
    }
    fn required_time(&self) -> f64 {
        self.required_time
    }
    fn horizon(&self) -> f64 {
        self.horizon
    }
    fn linearise(&self) -> (DMatrix<f64>, DMatrix<f64>) {
        TwoBeam::linearise(self)
    }
    fn linear_parts(&self) -> (DMatrix<f64>, DMatrix<f64>, DMatrix<f64>) {
        let (m, _, k, b) = TwoBeam::linear_parts(self);
        (m, k, b)
    }
    fn cf(&self) -> &DMatrix<f64> {
        &self.cf
    }
    fn shaper(&self) -> &Shaper {
        &self.shaper
    }
    fn set_shaper(&mut self, shaper: Shaper) {
        self.shaper = shaper;
    }
    fn slew_and_tips(&self) -> (Vec<(usize, f64)>, Vec<DVector<f64>>) {
        let n = 2 * self.dof();
        let (n1, n2) = (self.n1(), self.n2());
        let mut t1 = DVector::zeros(n);
        let mut t2 = DVector::zeros(n);
        for i in 0..n1 {
            t1[2 + i] = self.e1[i];
        }
        for i in 0..n2 {
            t2[2 + n1 + i] = self.e2[i];
        }
        let slew = (0..2)
            .map(|j| (j, self.target[j] - self.start[j]))
            .collect();
        (slew, vec![t1, t2])
    }
    fn simulate(
        &self,
        g: &DMatrix<f64>,
        q_diag: &[f64],
        r: &[f64],
        settings: &SimSettings,
        opts: RunOptions<'_>,
    ) -> Result<Outcome, SimError> {
        let (metrics, t) = crate::sim::two_beam::simulate_two_beam_with(
            self,
            g,
            q_diag,
            [r[0], r[1]],
            settings,
            opts,
        )?;
        Ok(Outcome {
            metrics,
            plan: t.plan,
            histories: t.histories,
        })
    }
    fn clone_box(&self) -> Box<dyn PlantModel> {
        Box::new(self.clone())
    }
}

/// Metrics of a slew of either structure (MODEL.md §6, per joint).
pub use crate::sim::engine::SlewMetrics as Metrics;

/// A slew's metrics with its step plan and (if asked) histories per joint.
#[derive(Clone, Debug)]
pub struct Outcome {
    pub metrics: Metrics,
    pub plan: crate::sim::StepPlan,
    pub histories: Vec<Vec<crate::sim::slew::HistoryRow>>,
}

/// The study of a problem, whatever its structure: the plants with the
/// problem's laws and with the circular baselines, the LQR of the circular
/// plant and its G₀, the quadratic index's weights and the settings.
#[derive(Clone, Debug)]
pub struct Study {
    problem: ProblemSpec,
    circular: Plant,
    noncircular: Plant,
    lqr: LqrGains,
    q_diag: Vec<f64>,
    /// R's diagonal, per motor.
    r: Vec<f64>,
    settings: SimSettings,
}

impl From<OneBeamStudy> for Study {
    fn from(s: OneBeamStudy) -> Self {
        Study {
            problem: s.problem,
            circular: s.circular.into(),
            noncircular: s.noncircular.into(),
            lqr: s.lqr,
            q_diag: s.q_diag,
            r: vec![s.r],
            settings: s.settings,
        }
    }
}

impl From<TwoBeamStudy> for Study {
    fn from(s: TwoBeamStudy) -> Self {
        Study {
            problem: s.problem,
            circular: s.circular.into(),
            noncircular: s.noncircular.into(),
            lqr: s.lqr,
            q_diag: s.q_diag,
            r: s.r.to_vec(),
            settings: s.settings,
        }
    }
}

impl Study {
    /// The study of the structure the problem's plant section names.
    pub fn new(problem: &ProblemSpec) -> Result<Self, StudyError> {
        let study: Study = match &problem.plant {
            Some(PlantSpec::TwoBeam(_)) => TwoBeamStudy::new(problem)?.into(),
            _ => OneBeamStudy::new(problem)?.into(),
        };
        // The problem file's own gains obey the design files' bound.
        if let Some(g) = problem.control.as_ref().and_then(|c| c.gains.as_ref()) {
            let errs = gain_errors("control.gains", g, &study.lqr().g0);
            if !errs.is_empty() {
                return Err(StudyError::Invalid(errs));
            }
        }
        // Each uncertain parameter's range ends must make a plant a design
        // can be made for (the problem module checked they are valid
        // files; the plant and its LQR are built here).
        for (k, end, made) in crate::problem::uncertainty_ends(problem) {
            if let Ok(q) = made {
                if let Err(e) = Study::new(&q) {
                    return Err(StudyError::Invalid(vec![FieldError {
                        path: format!("uncertainty[{k}].distribution"),
                        reason: format!("at its end {}: {e}", crate::num::show(end)),
                    }]));
                }
            }
        }
        Ok(study)
    }
    pub fn problem(&self) -> &ProblemSpec {
        &self.problem
    }
    /// Whether G₀ settles the loop (`stabilising`): checked where G₀
    /// is what runs (a design run, `simulate` without gains).
    pub fn check_g0(&self) -> Result<(), StudyError> {
        stabilising(
            self.lqr(),
            self.problem().slew.duration_s.unwrap_or(f64::INFINITY),
        )
    }

    pub fn lqr(&self) -> &LqrGains {
        &self.lqr
    }
    pub fn settings(&self) -> &SimSettings {
        &self.settings
    }
    /// Sets the integrator of the study's slews (a design run's choice),
    /// with its dense sampling.
    pub fn set_integrator(&mut self, method: crate::sim::integrator::Method) {
        self.settings.integrator = method;
        self.settings.samples_per_step = method.samples_per_step();
    }
    pub fn circular(&self) -> Plant {
        self.circular.clone()
    }
    pub fn noncircular(&self) -> Plant {
        self.noncircular.clone()
    }
    /// One slew of `plant` with gains G; `settings` overrides the study's.
    pub fn run(
        &self,
        plant: &Plant,
        g: &DMatrix<f64>,
        opts: RunOptions<'_>,
        settings: Option<&SimSettings>,
    ) -> Result<Outcome, SimError> {
        let set = settings.unwrap_or(&self.settings);
        // A plant of another structure than the study's has other weights.
        let motors = plant.motors().len();
        if motors != self.r.len() {
            return Err(SimError::StructureMismatch(motors, self.r.len()));
        }
        plant.simulate(g, &self.q_diag, &self.r, set, opts)
    }
    /// Closed-loop eigenvalues at the target with output feedback G.
    pub fn closed_loop_eigs(&self, plant: &Plant, g: &DMatrix<f64>) -> Vec<Eig> {
        let (a, b) = plant.linearise();
        eigenvalues(&(a - b * g * plant.cf()))
    }
}

impl Study {
    /// The ZVD shaper of MODEL.md §7a for `plant` with gains G, designed for
    /// a pole pair of the closed loop linearised at the target: with no
    /// `follow`, the lightly damped pair with the largest residue in a tip
    /// deflection's transfer function from the reference (every joint's at
    /// once); else the oscillatory pair nearest to the mode `follow` (an
    /// optimisation follows the mode chosen at its start, so the shaper is
    /// a continuous function of the gains). The plain step when there is
    /// no such pair.
    pub fn zvd_shaper(
        &self,
        plant: &Plant,
        g: &DMatrix<f64>,
        follow: Option<&crate::model::shaper::ShapedMode>,
    ) -> crate::model::Shaper {
        let (a, b) = plant.linearise();
        let bgc = b * g * plant.cf();
        let a_cl = a - &bgc;
        let (slew, tips) = plant.slew_and_tips();
        let mut x_slew = nalgebra::DVector::zeros(a_cl.nrows());
        for (i, d) in slew {
            x_slew[i] = d;
        }
        let b_ref = bgc * x_slew;
        let modes = crate::control::shaping::tip_residues(&a_cl, &b_ref, &tips);
        let near = follow.map(|m| Eig {
            re: -m.zeta * m.omega,
            im: m.omega * (1.0 - m.zeta * m.zeta).max(0.0).sqrt(),
        });
        crate::control::shaping::shaped_mode(&modes, near)
            .and_then(|m| crate::model::Shaper::zvd(m.omega, m.zeta))
            .unwrap_or_default()
    }

    /// The gains a simulation uses by default: `control.gains` or G₀.
    pub fn default_gains(&self) -> DMatrix<f64> {
        match self
            .problem()
            .control
            .as_ref()
            .and_then(|c| c.gains.as_ref())
        {
            Some(g) => rows_to_matrix(g),
            None => self.lqr().g0.clone(),
        }
    }

    /// Applies a design file: the plant with its laws and its gains (each
    /// finite and at most [`MAX_GAIN_OVER_G0`] × the largest |G₀ᵢⱼ|).
    pub fn apply_design(&self, d: &DesignFileSpec) -> Result<(Plant, DMatrix<f64>), StudyError> {
        let p = self.problem();
        let base = self.noncircular();
        let joints = base.joints();
        let mut errs = Vec::new();
        if d.problem != p.name {
            errs.push(FieldError {
                path: "problem".into(),
                reason: format!("design is for `{}`, not `{}`", d.problem, p.name),
            });
        }
        if d.laws.len() != joints {
            errs.push(FieldError {
                path: "laws".into(),
                reason: format!("{} laws for {joints} gear pair(s)", d.laws.len()),
            });
        }
        let (rows, cols) = self.lqr().g0.shape();
        if d.gains.len() != rows || d.gains.iter().any(|r| r.len() != cols) {
            errs.push(FieldError {
                path: "gains".into(),
                reason: format!("G must be {rows} × {cols}"),
            });
        }
        // Design-file laws obey the problem-file rules, with the same messages.
        for (k, law) in d.laws.iter().enumerate().take(p.pairs.len()) {
            let m = p.pairs[k].design_margin.rad();
            let span = p
                .slew
                .joints
                .get(k)
                .map(|j| (j.target.rad() - j.start.rad()).abs());
            errs.extend(crate::problem::check_law(
                &format!("laws[{k}]"),
                law,
                m,
                span,
            ));
        }
        errs.extend(gain_errors("gains", &d.gains, &self.lqr().g0));
        if !errs.is_empty() {
            return Err(StudyError::Invalid(errs));
        }
        let laws: Vec<Law> = d.laws.iter().map(law_from_spec).collect();
        Ok((base.with_laws(&laws), rows_to_matrix(&d.gains)))
    }
}
