//! A study: the plants, gains and settings one problem file implies, built
//! once and shared by `simulate` and the design runs. This is where the
//! problem schema meets the models (MODEL.md §7: the LQR gains G₀ are those
//! of the circular plant, used for cases 1 and 2).

use crate::control::{eigenvalues, lqr_gains, CareError, Eig, LqrGains};
use crate::gear::{law_from_spec, GearReport, Law, SlewGear};
use crate::model::OneBeam;
use crate::problem::{DesignFileSpec, FieldError, LawSpec, PlantSpec, ProblemSpec};
use crate::sim::{simulate_one_beam, RunOptions, RunTrace, SimError, SimSettings, SlewResult};
use nalgebra::DMatrix;

#[derive(Debug, thiserror::Error)]
pub enum StudyError {
    #[error("this problem has no plant: {0}")]
    NoPlant(String),
    #[error("the two-beam structure is not supported by this command yet")]
    TwoBeamUnsupported,
    #[error("LQR of the circular plant failed: {0}")]
    Lqr(#[from] CareError),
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
            Some(PlantSpec::TwoBeam(_)) => return Err(StudyError::TwoBeamUnsupported),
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
        let lqr = lqr_gains(&a, &b, &ctrl.lqr.q_diag, &ctrl.lqr.r_diag, &circular.cf)?;
        let s = &problem.simulation;
        Ok(OneBeamStudy {
            problem: problem.clone(),
            circular,
            noncircular,
            lqr,
            q_diag: ctrl.lqr.q_diag.clone(),
            r: ctrl.lqr.r_diag[0],
            settings: SimSettings {
                rtol: s.rtol,
                atol: s.atol,
                max_steps: s.max_steps,
                ..SimSettings::default()
            },
        })
    }

    /// The plant with another law on its pair (same C, range and limits).
    pub fn plant_with_law(&self, law: Law) -> OneBeam {
        let mut p = self.noncircular.clone();
        p.drive.gear = self.noncircular.drive.gear.with_law(law);
        p
    }

    /// The gains a simulation uses by default: the problem's `control.gains`
    /// if given, else G₀.
    pub fn default_gains(&self) -> DMatrix<f64> {
        match self.problem.control.as_ref().and_then(|c| c.gains.as_ref()) {
            Some(g) => rows_to_matrix(g),
            None => self.lqr.g0.clone(),
        }
    }

    /// Applies a design file: the plant with its law and its gains.
    pub fn apply_design(&self, d: &DesignFileSpec) -> Result<(OneBeam, DMatrix<f64>), StudyError> {
        let mut errs = Vec::new();
        if d.problem != self.problem.name {
            errs.push(FieldError {
                path: "problem".into(),
                reason: format!("design is for `{}`, not `{}`", d.problem, self.problem.name),
            });
        }
        if d.laws.len() != 1 {
            errs.push(FieldError {
                path: "laws".into(),
                reason: format!("{} laws for 1 gear pair", d.laws.len()),
            });
        }
        let outs = self.noncircular.cf.nrows();
        if d.gains.len() != 1 || d.gains.iter().any(|r| r.len() != outs) {
            errs.push(FieldError {
                path: "gains".into(),
                reason: format!("G must be 1 × {outs}"),
            });
        }
        if let Some(LawSpec::Hyperbolic { c1, c2 }) = d.laws.first() {
            let m = self.problem.pairs[0].design_margin.rad();
            if !(c1.rad() > m && c2.rad() > 0.0) {
                errs.push(FieldError {
                    path: "laws[0].hyperbolic".into(),
                    reason: format!("need c1 > m = {m} rad and c2 > 0"),
                });
            }
        }
        if !errs.is_empty() {
            return Err(StudyError::Invalid(errs));
        }
        Ok((
            self.plant_with_law(law_from_spec(&d.laws[0])),
            rows_to_matrix(&d.gains),
        ))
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

    /// Closed-loop eigenvalues of a plant linearised at its target with
    /// output feedback G.
    pub fn closed_loop_eigs(&self, plant: &OneBeam, g: &DMatrix<f64>) -> Vec<Eig> {
        let (a, b) = plant.linearise();
        eigenvalues(&(a - b * g * &plant.cf))
    }

    /// Gear checks of a plant's pair.
    pub fn gear_report(&self, plant: &OneBeam) -> GearReport {
        plant.drive.gear.check()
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
        let lqr = lqr_gains(&a, &b, &ctrl.lqr.q_diag, &ctrl.lqr.r_diag, &circular.cf)?;
        let s = &problem.simulation;
        Ok(TwoBeamStudy {
            problem: problem.clone(),
            circular,
            noncircular,
            lqr,
            q_diag: ctrl.lqr.q_diag.clone(),
            r: [ctrl.lqr.r_diag[0], ctrl.lqr.r_diag[1]],
            settings: SimSettings {
                rtol: s.rtol,
                atol: s.atol,
                max_steps: s.max_steps,
                ..SimSettings::default()
            },
        })
    }

    /// The problem's `control.gains` if given, else G₀.
    pub fn default_gains(&self) -> DMatrix<f64> {
        match self.problem.control.as_ref().and_then(|c| c.gains.as_ref()) {
            Some(g) => rows_to_matrix(g),
            None => self.lqr.g0.clone(),
        }
    }

    pub fn simulate(
        &self,
        plant: &crate::model::TwoBeam,
        g: &DMatrix<f64>,
    ) -> Result<crate::sim::two_beam::TwoBeamResult, SimError> {
        crate::sim::two_beam::simulate_two_beam(plant, g, &self.q_diag, self.r, &self.settings)
    }

    /// Closed-loop eigenvalues at the target with output feedback G.
    pub fn closed_loop_eigs(&self, plant: &crate::model::TwoBeam, g: &DMatrix<f64>) -> Vec<Eig> {
        let (a, b) = plant.linearise();
        eigenvalues(&(a - b * g * &plant.cf))
    }
}
