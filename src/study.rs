//! A study: the plants, gains and settings one problem file implies, built
//! once and shared by `simulate` and the design runs. This is where the
//! problem schema meets the models (MODEL.md §7: the LQR gains G₀ are those
//! of the circular plant, used for cases 1 and 2).

use crate::control::{eigenvalues, lqr_gains, CareError, Eig, LqrGains};
use crate::gear::{law_from_spec, Law, SlewGear};
use crate::model::OneBeam;
use crate::problem::{DesignFileSpec, FieldError, PlantSpec, ProblemSpec};
use crate::sim::{simulate_one_beam, RunOptions, RunTrace, SimError, SimSettings, SlewResult};
use nalgebra::DMatrix;

#[derive(Debug, thiserror::Error)]
pub enum StudyError {
    #[error("this problem has no plant: {0}")]
    NoPlant(String),
    #[error("LQR of the circular plant failed: {0}")]
    Lqr(#[from] CareError),
    /// The LQR failed because the plant is numerically degenerate; says how.
    #[error("LQR of the circular plant failed ({care}): {why}")]
    Degenerate { care: CareError, why: String },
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
        let ctrl = problem
            .control
            .as_ref()
            .ok_or_else(|| StudyError::NoPlant("no control section".into()))?;
        let pair = &problem.pairs[0];
        let joint = &problem.slew.joints[0];
        let circular = OneBeam::new(spec, &problem.slew, SlewGear::from_spec(pair, joint, true));
        let noncircular =
            OneBeam::new(spec, &problem.slew, SlewGear::from_spec(pair, joint, false));
        let (a, b) = circular.linearise();
        let lqr = lqr_gains(&a, &b, &ctrl.lqr.q_diag, &ctrl.lqr.r_diag, &circular.cf)
            .map_err(|e| diagnose(e, &Plant::One(circular.clone())))?;
        Ok(OneBeamStudy {
            problem: problem.clone(),
            circular,
            noncircular,
            lqr,
            q_diag: ctrl.lqr.q_diag.clone(),
            r: ctrl.lqr.r_diag[0],
            settings: SimSettings::from_spec(&problem.simulation),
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

/// Turns an LQR failure into what is physically wrong when the plant is
/// numerically degenerate: an ill-conditioned mass matrix (inertias many
/// orders apart: a huge payload, a rotor reflected through a tiny
/// reduction) or a drive without authority (a huge reduction); else the
/// CARE's own error.
fn diagnose(care: CareError, plant: &Plant) -> StudyError {
    let (m, k, b, drives, slews, t_req) = match plant {
        Plant::One(p) => {
            let (m, _, k, b) = p.linear_parts();
            (
                m,
                k,
                b,
                vec![p.drive.motor],
                vec![p.target - p.start],
                p.required_time,
            )
        }
        Plant::Two(p) => {
            let (m, _, k, b) = p.linear_parts();
            (
                m,
                k,
                b,
                vec![p.drives[0].motor, p.drives[1].motor],
                vec![p.target[0] - p.start[0], p.target[1] - p.start[1]],
                p.required_time,
            )
        }
    };
    let eig = nalgebra::SymmetricEigen::new(m.clone()).eigenvalues;
    let (lo, hi) = eig.iter().fold((f64::INFINITY, 0.0f64), |(l, h), v| {
        (l.min(v.abs()), h.max(v.abs()))
    });
    let cond = hi / lo;
    let mut why = Vec::new();
    if !(cond < MAX_MASS_CONDITION) {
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
        let w2 = nalgebra::SymmetricEigen::new((&kk + kk.transpose()) * 0.5).eigenvalues;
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
        StudyError::Lqr(care)
    } else {
        StudyError::Degenerate {
            care,
            why: why.join("; "),
        }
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
        let ctrl = problem
            .control
            .as_ref()
            .ok_or_else(|| StudyError::NoPlant("no control section".into()))?;
        let gears = |circular: bool| {
            [0, 1]
                .map(|k| SlewGear::from_spec(&problem.pairs[k], &problem.slew.joints[k], circular))
        };
        let circular = crate::model::TwoBeam::new(spec, &problem.slew, gears(true));
        let noncircular = crate::model::TwoBeam::new(spec, &problem.slew, gears(false));
        let (a, b) = circular.linearise();
        let lqr = lqr_gains(&a, &b, &ctrl.lqr.q_diag, &ctrl.lqr.r_diag, &circular.cf)
            .map_err(|e| diagnose(e, &Plant::Two(circular.clone())))?;
        Ok(TwoBeamStudy {
            problem: problem.clone(),
            circular,
            noncircular,
            lqr,
            q_diag: ctrl.lqr.q_diag.clone(),
            r: [ctrl.lqr.r_diag[0], ctrl.lqr.r_diag[1]],
            settings: SimSettings::from_spec(&problem.simulation),
        })
    }

    pub fn simulate(
        &self,
        plant: &crate::model::TwoBeam,
        g: &DMatrix<f64>,
    ) -> Result<crate::sim::two_beam::TwoBeamResult, SimError> {
        crate::sim::two_beam::simulate_two_beam(plant, g, &self.q_diag, self.r, &self.settings)
    }
}

/// A plant of either structure (both variants are large and live a whole
/// run; boxing would only add an indirection).
#[derive(Clone, Debug)]
#[allow(clippy::large_enum_variant)]
pub enum Plant {
    One(OneBeam),
    Two(crate::model::TwoBeam),
}

impl Plant {
    /// Names of the outputs (the columns of G), in C_f's row order.
    pub fn output_labels(&self) -> Vec<String> {
        match self {
            Plant::One(p) => p.sensors.labels(""),
            Plant::Two(p) => [0, 1]
                .iter()
                .flat_map(|&j| p.sensors[j].labels(&format!("{}", j + 1)))
                .collect(),
        }
    }
    /// The gear pairs, joint order.
    pub fn gears(&self) -> Vec<&SlewGear> {
        match self {
            Plant::One(p) => vec![&p.drive.gear],
            Plant::Two(p) => vec![&p.drives[0].gear, &p.drives[1].gear],
        }
    }
    pub fn joints(&self) -> usize {
        match self {
            Plant::One(_) => 1,
            Plant::Two(_) => 2,
        }
    }
    /// The figures' marks of joint j: T_req, its target, its motor's
    /// voltage limit, the residual limit when a design section gives one.
    pub fn marks(&self, j: usize, max_residual_tip: Option<f64>) -> crate::report::Marks {
        let (target, e_max) = match self {
            Plant::One(p) => (p.target, p.drive.motor.e_max),
            Plant::Two(p) => (p.target[j], p.drives[j].motor.e_max),
        };
        crate::report::Marks {
            required_time: Some(self.times().0),
            target: Some(target),
            max_voltage: Some(e_max),
            max_residual_tip,
        }
    }
    /// (T_req, T) of the slew.
    pub fn times(&self) -> (f64, f64) {
        match self {
            Plant::One(p) => (p.required_time, p.horizon),
            Plant::Two(p) => (p.required_time.min(p.horizon), p.horizon),
        }
    }
    pub fn linearise(&self) -> (DMatrix<f64>, DMatrix<f64>) {
        match self {
            Plant::One(p) => p.linearise(),
            Plant::Two(p) => p.linearise(),
        }
    }
    pub fn cf(&self) -> &DMatrix<f64> {
        match self {
            Plant::One(p) => &p.cf,
            Plant::Two(p) => &p.cf,
        }
    }
    /// The reference it follows.
    pub fn shaper(&self) -> &crate::model::Shaper {
        match self {
            Plant::One(p) => &p.shaper,
            Plant::Two(p) => &p.shaper,
        }
    }
    /// The same plant following another reference.
    pub fn with_shaper(&self, shaper: crate::model::Shaper) -> Plant {
        let mut q = self.clone();
        match &mut q {
            Plant::One(p) => p.shaper = shaper,
            Plant::Two(p) => p.shaper = shaper,
        }
        q
    }
    /// Per joint, (its index in ξ, the slew θd − θ0), and the tip
    /// deflection rows over the state [ξ; ξ̇] of every link.
    fn slew_and_tips(&self) -> (Vec<(usize, f64)>, Vec<nalgebra::DVector<f64>>) {
        match self {
            Plant::One(p) => {
                let n = 2 * p.dof();
                let row = p.tip_row();
                let tip = nalgebra::DVector::from_fn(n, |i, _| row.get(i).copied().unwrap_or(0.0));
                (vec![(0, p.target - p.start)], vec![tip])
            }
            Plant::Two(p) => {
                let n = 2 * p.dof();
                let (n1, n2) = (p.n1(), p.n2());
                let mut t1 = nalgebra::DVector::zeros(n);
                let mut t2 = nalgebra::DVector::zeros(n);
                for i in 0..n1 {
                    t1[2 + i] = p.e1[i];
                }
                for i in 0..n2 {
                    t2[2 + n1 + i] = p.e2[i];
                }
                let slew = (0..2).map(|j| (j, p.target[j] - p.start[j])).collect();
                (slew, vec![t1, t2])
            }
        }
    }
    /// The same plant with other laws on its pairs (same C, range, limits).
    pub fn with_laws(&self, laws: &[Law]) -> Plant {
        match self {
            Plant::One(p) => {
                let mut q = p.clone();
                q.drive.gear = p.drive.gear.with_law(laws[0].clone());
                Plant::One(q)
            }
            Plant::Two(p) => {
                let mut q = p.clone();
                for (j, law) in laws.iter().enumerate().take(2) {
                    q.drives[j].gear = p.drives[j].gear.with_law(law.clone());
                }
                Plant::Two(q)
            }
        }
    }
}

/// Metrics of a slew of either structure (MODEL.md §6, per joint).
#[derive(Clone, Debug, serde::Serialize)]
pub struct Metrics {
    pub joints: Vec<crate::sim::JointMetrics>,
    pub quadratic_index: f64,
    pub steps: usize,
    pub rejected_steps: usize,
    pub evaluations: usize,
}

/// A slew's metrics with its step plan and (if asked) histories per joint.
#[derive(Clone, Debug)]
pub struct Outcome {
    pub metrics: Metrics,
    pub plan: crate::sim::StepPlan,
    pub histories: Vec<Vec<crate::sim::slew::HistoryRow>>,
}

/// The study of a problem of either structure.
#[derive(Clone, Debug)]
#[allow(clippy::large_enum_variant)]
pub enum Study {
    One(OneBeamStudy),
    Two(TwoBeamStudy),
}

impl Study {
    pub fn new(problem: &ProblemSpec) -> Result<Self, StudyError> {
        match &problem.plant {
            Some(PlantSpec::TwoBeam(_)) => Ok(Study::Two(TwoBeamStudy::new(problem)?)),
            _ => Ok(Study::One(OneBeamStudy::new(problem)?)),
        }
    }
    pub fn problem(&self) -> &ProblemSpec {
        match self {
            Study::One(s) => &s.problem,
            Study::Two(s) => &s.problem,
        }
    }
    pub fn lqr(&self) -> &LqrGains {
        match self {
            Study::One(s) => &s.lqr,
            Study::Two(s) => &s.lqr,
        }
    }
    pub fn settings(&self) -> &SimSettings {
        match self {
            Study::One(s) => &s.settings,
            Study::Two(s) => &s.settings,
        }
    }
    /// Sets the integrator of the study's slews (a design run's choice),
    /// with its dense sampling.
    pub fn set_integrator(&mut self, method: crate::sim::integrator::Method) {
        let s = match self {
            Study::One(s) => &mut s.settings,
            Study::Two(s) => &mut s.settings,
        };
        s.integrator = method;
        s.samples_per_step = method.samples_per_step();
    }
    pub fn circular(&self) -> Plant {
        match self {
            Study::One(s) => Plant::One(s.circular.clone()),
            Study::Two(s) => Plant::Two(s.circular.clone()),
        }
    }
    pub fn noncircular(&self) -> Plant {
        match self {
            Study::One(s) => Plant::One(s.noncircular.clone()),
            Study::Two(s) => Plant::Two(s.noncircular.clone()),
        }
    }
    /// One slew of `plant` with gains G; `settings` overrides the study's.
    pub fn run(
        &self,
        plant: &Plant,
        g: &DMatrix<f64>,
        opts: RunOptions<'_>,
        settings: Option<&SimSettings>,
    ) -> Result<Outcome, SimError> {
        let set = settings.unwrap_or(self.settings());
        match (self, plant) {
            (Study::One(s), Plant::One(p)) => {
                let (r, t) = simulate_one_beam(p, g, &s.q_diag, s.r, set, opts)?;
                Ok(Outcome {
                    metrics: Metrics {
                        joints: vec![r.joint],
                        quadratic_index: r.quadratic_index,
                        steps: r.steps,
                        rejected_steps: r.rejected_steps,
                        evaluations: r.evaluations,
                    },
                    plan: t.steps,
                    histories: vec![t.history],
                })
            }
            (Study::Two(s), Plant::Two(p)) => {
                let (r, t) =
                    crate::sim::two_beam::simulate_two_beam_with(p, g, &s.q_diag, s.r, set, opts)?;
                let [h1, h2] = t.histories;
                Ok(Outcome {
                    metrics: Metrics {
                        joints: r.joints,
                        quadratic_index: r.quadratic_index,
                        steps: r.steps,
                        rejected_steps: r.rejected_steps,
                        evaluations: r.evaluations,
                    },
                    plan: t.steps,
                    histories: vec![h1, h2],
                })
            }
            _ => Err(SimError::GainShape(0, 0, 0)),
        }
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

    /// Applies a design file: the plant with its laws and its gains.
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
        for (i, row) in d.gains.iter().enumerate() {
            for (j, v) in row.iter().enumerate() {
                if !v.is_finite() {
                    errs.push(FieldError {
                        path: format!("gains[{i}][{j}]"),
                        reason: format!("must be finite, got {v}"),
                    });
                }
            }
        }
        if !errs.is_empty() {
            return Err(StudyError::Invalid(errs));
        }
        let laws: Vec<Law> = d.laws.iter().map(law_from_spec).collect();
        Ok((base.with_laws(&laws), rows_to_matrix(&d.gains)))
    }
}
