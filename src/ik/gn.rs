//! Gauss-Newton.

use nalgebra::{DMatrix, DVector};

use super::{check_finite, pseudo_inverse_step, IkError, Solver};

/// Options of [`Gn`].
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct GnOptions {
    /// Fraction of the step applied, > 0. Default 0.5. Gauss-Newton has no damping, so near a
    /// singular pose a full step can be huge: too large diverges there, too small lags.
    pub step_size: f64,
    /// Singular values of J below this fraction of the largest are treated as zero by the
    /// pseudo-inverse fallback. Default 1e-6. Too small: enormous steps along nearly lost
    /// directions; too large: those directions are never corrected.
    pub singular_threshold: f64,
}

impl Default for GnOptions {
    fn default() -> Self {
        GnOptions {
            step_size: 0.5,
            singular_threshold: 1e-6,
        }
    }
}

/// `Δq = α J⁺ e` with `J⁺ = (JᵀJ)⁻¹Jᵀ`, falling back to the SVD pseudo-inverse when `JᵀJ` is
/// singular (always, for a 3×6 position Jacobian).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Gn {
    /// Options.
    pub options: GnOptions,
}

impl Gn {
    /// A Gauss-Newton solver with `options`.
    pub fn new(options: GnOptions) -> Gn {
        Gn { options }
    }
}

impl Solver for Gn {
    fn kind(&self) -> super::SolverKind {
        super::SolverKind::Gn
    }

    fn step(
        &self,
        jacobian: &DMatrix<f64>,
        error: &DVector<f64>,
        extra_damping: f64,
    ) -> Result<DVector<f64>, IkError> {
        check_finite(jacobian, error)?;
        let n = jacobian.ncols();
        let jt = jacobian.transpose();
        let mut jtj = &jt * jacobian;
        if extra_damping > 0.0 {
            jtj += DMatrix::identity(n, n) * extra_damping;
        }
        // Cholesky succeeds only when JᵀJ is numerically positive definite; its condition is
        // checked too, since a barely-invertible JᵀJ gives steps as bad as a singular one.
        let step = match jtj.clone().cholesky() {
            Some(chol) if well_conditioned(&chol, self.options.singular_threshold) => {
                chol.solve(&(jt * error))
            }
            _ => pseudo_inverse_step(jacobian, error, self.options.singular_threshold),
        };
        Ok(step * self.options.step_size)
    }
}

fn well_conditioned(chol: &nalgebra::Cholesky<f64, nalgebra::Dyn>, threshold: f64) -> bool {
    let d = chol.l_dirty().diagonal();
    let (lo, hi) = d.iter().fold((f64::INFINITY, 0.0f64), |(lo, hi), v| {
        (lo.min(v.abs()), hi.max(v.abs()))
    });
    hi > 0.0 && lo / hi > threshold
}

#[cfg(test)]
mod tests {
    use super::*;

    fn gn() -> Gn {
        Gn::new(GnOptions {
            step_size: 1.0,
            ..GnOptions::default()
        })
    }

    #[test]
    fn full_rank_step_is_the_least_squares_solution() {
        let j = DMatrix::from_row_slice(3, 2, &[1.0, 0.0, 0.0, 1.0, 1.0, 1.0]);
        let e = DVector::from_column_slice(&[1.0, 2.0, 3.0]);
        let dq = gn().step(&j, &e, 0.0).unwrap();
        let expected = (j.transpose() * &j).try_inverse().unwrap() * j.transpose() * &e;
        assert!((dq - expected).norm() < 1e-12);
    }

    #[test]
    fn wide_jacobian_uses_the_pseudo_inverse() {
        // 3×6 like a position Jacobian: JᵀJ is singular, J⁺e still solves J Δq = e.
        let j = DMatrix::from_row_slice(
            3,
            6,
            &[
                1.0, 0.0, 0.5, 0.0, 0.2, 0.0, 0.0, 1.0, 0.0, 0.3, 0.0, 0.1, 0.0, 0.0, 1.0, 0.0,
                0.4, 0.2,
            ],
        );
        let e = DVector::from_column_slice(&[0.1, -0.2, 0.3]);
        let dq = gn().step(&j, &e, 0.0).unwrap();
        assert!((&j * &dq - e).norm() < 1e-12);
        assert!(dq.iter().all(|v| v.is_finite()));
    }

    #[test]
    fn zero_jacobian_gives_zero_step() {
        let dq = gn()
            .step(&DMatrix::zeros(3, 6), &DVector::from_element(3, 1.0), 0.0)
            .unwrap();
        assert_eq!(dq, DVector::zeros(6));
    }
}
