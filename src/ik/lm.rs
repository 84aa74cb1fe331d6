//! Levenberg-Marquardt (damped least squares).

use nalgebra::{DMatrix, DVector};

use super::{check_finite, pseudo_inverse_step, IkError, Solver};

/// Options of [`Lm`].
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct LmOptions {
    /// Damping λ (m² for position rows), ≥ 0. Default 0.15 (the blog's). Too little: huge
    /// steps near singular poses (λ = 0 is Gauss-Newton); too much: slow, gradient-descent-like
    /// convergence, and a steady lag in the closed loop.
    pub damping: f64,
    /// Fraction of the step applied, > 0. Default 0.5 (the blog's). Too small lags; above 1
    /// overshoots.
    pub step_size: f64,
}

impl Default for LmOptions {
    fn default() -> Self {
        LmOptions {
            damping: 0.15,
            step_size: 0.5,
        }
    }
}

/// `Δq = α (JᵀJ + λI)⁻¹ Jᵀ e`, computed as `α Jᵀ (JJᵀ + λI)⁻¹ e` (the same vector by the
/// push-through identity, an m×m solve instead of n×n).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Lm {
    /// Options.
    pub options: LmOptions,
}

impl Lm {
    /// An LM solver with `options`.
    pub fn new(options: LmOptions) -> Lm {
        Lm { options }
    }
}

impl Solver for Lm {
    fn kind(&self) -> super::SolverKind {
        super::SolverKind::Lm
    }

    fn step(
        &self,
        jacobian: &DMatrix<f64>,
        error: &DVector<f64>,
        extra_damping: f64,
    ) -> Result<DVector<f64>, IkError> {
        check_finite(jacobian, error)?;
        let lambda = self.options.damping + extra_damping;
        let mut step = DVector::zeros(jacobian.ncols());
        if !crate::linalg::dls_solve(jacobian, error, lambda, &mut step) {
            // λ = 0 at a singular pose: the minimum-norm least-squares step.
            step = pseudo_inverse_step(jacobian, error, 1e-10);
        }
        Ok(step * self.options.step_size)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn lm(damping: f64) -> Lm {
        Lm::new(LmOptions {
            damping,
            step_size: 1.0,
        })
    }

    #[test]
    fn matches_the_normal_equations_form() {
        let j = DMatrix::from_row_slice(3, 2, &[1.0, 0.5, 0.0, 2.0, 0.3, -1.0]);
        let e = DVector::from_column_slice(&[0.1, -0.2, 0.05]);
        let jt = j.transpose();
        let expected = (&jt * &j + DMatrix::identity(2, 2) * 0.15)
            .try_inverse()
            .unwrap()
            * (&jt * &e);
        let got = lm(0.15).step(&j, &e, 0.0).unwrap();
        assert!((got - expected).norm() < 1e-12);
    }

    #[test]
    fn fixed_size_rows_match_the_general_solve() {
        for rows in [3, 6] {
            let j = DMatrix::from_fn(rows, 6, |r, c| ((r * 7 + c * 3) % 5) as f64 - 1.7);
            let e = DVector::from_fn(rows, |r, _| 0.1 * r as f64 - 0.2);
            let general = {
                let jjt = &j * j.transpose() + DMatrix::identity(rows, rows) * 0.15;
                j.transpose() * jjt.cholesky().unwrap().solve(&e)
            };
            let got = lm(0.15).step(&j, &e, 0.0).unwrap();
            assert!((got - general).norm() < 1e-12, "{rows} rows");
        }
    }

    #[test]
    fn undamped_full_rank_step_solves_the_residual() {
        let j = DMatrix::from_row_slice(2, 2, &[2.0, 0.0, 1.0, 4.0]);
        let e = DVector::from_column_slice(&[1.0, 2.0]);
        let dq = lm(0.0).step(&j, &e, 0.0).unwrap();
        assert!((&j * dq - e).norm() < 1e-12);
    }

    #[test]
    fn singular_jacobian_gives_a_finite_step() {
        let j = DMatrix::from_row_slice(2, 2, &[1.0, 1.0, 0.0, 0.0]);
        let e = DVector::from_column_slice(&[1.0, 1.0]);
        let dq = lm(0.0).step(&j, &e, 0.0).unwrap();
        assert!((dq[0] - 0.5).abs() < 1e-9 && (dq[1] - 0.5).abs() < 1e-9);
        let zero = lm(0.0).step(&DMatrix::zeros(2, 2), &e, 0.0).unwrap();
        assert_eq!(zero, DVector::zeros(2));
    }

    #[test]
    fn damping_and_step_size_shrink_the_step() {
        let j = DMatrix::identity(2, 2);
        let e = DVector::from_column_slice(&[1.0, 0.0]);
        assert!((lm(1.0).step(&j, &e, 0.0).unwrap()[0] - 0.5).abs() < 1e-12);
        assert!((lm(0.0).step(&j, &e, 1.0).unwrap()[0] - 0.5).abs() < 1e-12);
        let half = Lm::new(LmOptions {
            damping: 0.0,
            step_size: 0.5,
        });
        assert!((half.step(&j, &e, 0.0).unwrap()[0] - 0.5).abs() < 1e-12);
    }

    #[test]
    fn non_finite_input_is_an_error() {
        let j = DMatrix::from_row_slice(1, 1, &[f64::NAN]);
        assert_eq!(
            lm(0.1).step(&j, &DVector::from_element(1, 1.0), 0.0),
            Err(IkError::NonFinite("Jacobian"))
        );
        let j = DMatrix::identity(1, 1);
        assert_eq!(
            lm(0.1).step(&j, &DVector::from_element(1, f64::INFINITY), 0.0),
            Err(IkError::NonFinite("residual"))
        );
    }
}
