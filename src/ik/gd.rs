//! Gradient descent (Jacobian transpose).

use nalgebra::{DMatrix, DVector};

use super::{check_finite, IkError, Solver};

/// Options of [`Gd`].
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct GdOptions {
    /// Multiplier s on the step length, > 0. Default 0.5. The length itself is the one that
    /// minimises the linearised residual along `Jᵀe` (Buss 2004), so s = 1 is the full
    /// steepest-descent step; smaller crawls, above 1 overshoots, above 2 oscillates.
    pub step_size: f64,
}

impl Default for GdOptions {
    fn default() -> Self {
        GdOptions { step_size: 0.5 }
    }
}

/// `Δq = s · α · Jᵀ e` with `α = ⟨e, JJᵀe⟩ / ‖JJᵀe‖²`: no linear solve, never singular,
/// slowest to converge (linearly, at a rate set by J's conditioning).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Gd {
    /// Options.
    pub options: GdOptions,
}

impl Gd {
    /// A gradient-descent solver with `options`.
    pub fn new(options: GdOptions) -> Gd {
        Gd { options }
    }
}

impl Solver for Gd {
    fn kind(&self) -> super::SolverKind {
        super::SolverKind::Gd
    }

    fn converges_fast(&self) -> bool {
        false
    }

    fn step(
        &self,
        jacobian: &DMatrix<f64>,
        error: &DVector<f64>,
        extra_damping: f64,
    ) -> Result<DVector<f64>, IkError> {
        check_finite(jacobian, error)?;
        let gradient = jacobian.transpose() * error;
        let predicted = jacobian * &gradient;
        let denominator = predicted.norm_squared();
        if denominator <= f64::MIN_POSITIVE {
            return Ok(DVector::zeros(jacobian.ncols()));
        }
        let alpha = error.dot(&predicted) / denominator;
        Ok(gradient * (alpha * self.options.step_size / (1.0 + extra_damping)))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn step_is_along_j_transpose_e_with_the_best_length() {
        // J = I: Jᵀe = e and the best length is 1, so the full step solves e exactly.
        let j = DMatrix::identity(2, 2);
        let e = DVector::from_column_slice(&[1.0, -1.0]);
        let dq = Gd::new(GdOptions { step_size: 1.0 })
            .step(&j, &e, 0.0)
            .unwrap();
        assert!((dq - &e).norm() < 1e-12);
        let j = DMatrix::from_row_slice(2, 2, &[2.0, 0.0, 0.0, 2.0]);
        let dq = Gd::new(GdOptions { step_size: 0.5 })
            .step(&j, &e, 0.0)
            .unwrap();
        assert!((dq - &e * 0.25).norm() < 1e-12);
        let zero = Gd::new(GdOptions::default())
            .step(&DMatrix::zeros(2, 2), &e, 0.0)
            .unwrap();
        assert_eq!(zero, DVector::zeros(2));
    }

    #[test]
    fn step_descends_the_squared_residual() {
        let j = DMatrix::from_row_slice(3, 2, &[0.3, 0.1, -0.2, 0.4, 0.1, 0.1]);
        let e = DVector::from_column_slice(&[0.2, 0.1, -0.1]);
        let dq = Gd::new(GdOptions::default()).step(&j, &e, 0.0).unwrap();
        // Linearised residual after the step is smaller.
        assert!((&e - &j * &dq).norm() < e.norm());
    }
}
