//! Inference settings: the estimator, the margin, the solver caps, and their builder.
use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};
use crate::planner::PlannerOptions;

/// Which estimator produced (or should produce) a model.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Estimator {
    /// The thesis's max-margin ORIRL (eq. 4.5–4.6).
    MaxMargin,
    /// Max-margin refined by maximising the Boltzmann likelihood over θ, K (default: it predicts
    /// held-out choices better; see the quality tests).
    #[default]
    Likelihood,
}

impl Estimator {
    /// Wire name, `max_margin` or `likelihood`.
    pub fn as_str(self) -> &'static str {
        match self {
            Estimator::MaxMargin => "max_margin",
            Estimator::Likelihood => "likelihood",
        }
    }
}

/// The margin m(μ̂, μ(π)) of the max-margin constraints.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Margin {
    /// m = `margin` for every generated policy.
    Constant,
    /// m = `margin`·‖μ̂ − μ(π)‖₂ in scaled units: far-away policies must lose by more (the
    /// structured margin of thesis §4.3; it also predicts held-out choices better).
    #[default]
    FeatureDistance,
}

/// Inference settings; build with [`Settings::builder`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Settings {
    /// Estimator (default likelihood).
    pub estimator: Estimator,
    /// B, weight of ‖K − 1‖² (default 1.0).
    pub b: f64,
    /// C, weight of the slacks Σξ (default 10.0).
    pub c: f64,
    /// Margin size (default 1.0).
    pub margin: f64,
    /// Margin function (default feature_distance).
    pub margin_kind: Margin,
    /// Boltzmann α for the reported NLL; `None` fits it by maximum likelihood (default None).
    pub alpha: Option<f64>,
    /// A constraint counts as violated when it is short by more than this (default 1e-3).
    pub tolerance: f64,
    /// Cap on constraint-generation iterations (default 15).
    pub max_iterations: usize,
    /// Likelihood rounds (each re-plans the continuations, then refits) (default 6).
    pub likelihood_iterations: usize,
    /// Ridge on scaled θ′ and K in the likelihood fit (default 0.5).
    pub ridge: f64,
    /// Start the likelihood fit from the max-margin solution instead of θ = 0 (default false).
    pub likelihood_warm_start: bool,
    /// Rescale feature blocks inside the QP and the fit (default true).
    pub scale_features: bool,
    /// Planner options (exactness cap, beam width).
    pub planner: PlannerOptions,
    /// Iteration cap of the numerical solver: Clarabel for the max-margin QP, the likelihood
    /// fit's steps (at most 60 L-BFGS steps, then Newton steps up to the cap) (default 200). A
    /// QP that stops at the cap fails the job with [`Error::Solver`] `{ status: "MaxIterations",
    /// .. }`; a likelihood fit that stops at it keeps its (improved) point and says so in
    /// `solver_status`, except that a cap of 0 or 1 always fails. So `solver_max_iter(1)` deterministically
    /// makes any inference fail, whichever the estimator: the way to force a failed job.
    pub solver_max_iter: u32,
}

impl Default for Settings {
    fn default() -> Self {
        Settings {
            estimator: Estimator::Likelihood,
            b: 1.0,
            c: 10.0,
            margin: 1.0,
            margin_kind: Margin::FeatureDistance,
            alpha: None,
            tolerance: 1e-3,
            max_iterations: 15,
            likelihood_iterations: 6,
            ridge: 0.5,
            likelihood_warm_start: false,
            scale_features: true,
            planner: PlannerOptions::default(),
            solver_max_iter: 200,
        }
    }
}

impl Settings {
    /// A builder starting from the defaults.
    pub fn builder() -> SettingsBuilder {
        SettingsBuilder(Settings::default())
    }

    /// Checks every value is in range.
    pub fn validate(&self) -> Result<()> {
        let pos = |f: &str, v: f64| {
            if v.is_finite() && v > 0.0 {
                Ok(())
            } else {
                Err(Error::invalid(f, format!("{v} must be positive")))
            }
        };
        pos("b", self.b)?;
        pos("c", self.c)?;
        pos("margin", self.margin)?;
        pos("tolerance", self.tolerance)?;
        if let Some(a) = self.alpha {
            pos("alpha", a)?;
        }
        if !(self.ridge.is_finite() && self.ridge >= 0.0) {
            return Err(Error::invalid("ridge", "must be ≥ 0"));
        }
        if self.max_iterations == 0 {
            return Err(Error::invalid("max_iterations", "must be at least 1"));
        }
        if self.planner.beam_width == 0 {
            return Err(Error::invalid("planner.beam_width", "must be at least 1"));
        }
        Ok(())
    }
}

/// Builder for [`Settings`].
#[derive(Debug, Clone)]
pub struct SettingsBuilder(Settings);

macro_rules! setter {
    ($name:ident, $t:ty, $doc:literal) => {
        #[doc = $doc]
        pub fn $name(mut self, v: $t) -> Self {
            self.0.$name = v;
            self
        }
    };
}

impl SettingsBuilder {
    setter!(estimator, Estimator, "Sets the estimator.");
    setter!(b, f64, "Sets B.");
    setter!(c, f64, "Sets C.");
    setter!(margin, f64, "Sets the margin size.");
    setter!(margin_kind, Margin, "Sets the margin function.");
    setter!(alpha, Option<f64>, "Fixes α (or `None` to fit it).");
    setter!(tolerance, f64, "Sets the violation tolerance.");
    setter!(max_iterations, usize, "Sets the constraint-generation cap.");
    setter!(
        likelihood_iterations,
        usize,
        "Sets the likelihood refinement rounds."
    );
    setter!(ridge, f64, "Sets the likelihood ridge.");
    setter!(
        likelihood_warm_start,
        bool,
        "Warm-starts the likelihood fit at the max-margin solution."
    );
    setter!(
        scale_features,
        bool,
        "Turns feature-block scaling on or off."
    );
    setter!(planner, PlannerOptions, "Sets the planner options.");
    setter!(
        solver_max_iter,
        u32,
        "Sets Clarabel's iteration cap (0/1 forces a solver failure)."
    );

    /// Validates and returns the settings.
    pub fn build(self) -> Result<Settings> {
        self.0.validate()?;
        Ok(self.0)
    }
}
