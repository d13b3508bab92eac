//! Shared fixtures: the shipped reference problems.
#![allow(dead_code)]

use slewgear::problem::{self, ProblemSpec};
use slewgear::study::OneBeamStudy;
use std::path::Path;

pub fn one_beam_problem() -> ProblemSpec {
    problem::load(Path::new("problems/one_beam.json")).unwrap()
}

pub fn one_beam_study() -> OneBeamStudy {
    OneBeamStudy::new(&one_beam_problem()).unwrap()
}

pub fn two_beam_problem() -> ProblemSpec {
    problem::load(Path::new("problems/two_beam.json")).unwrap()
}
