//! Differential inverse kinematics: pure math on nalgebra types, no MuJoCo inside.

use nalgebra::{Matrix3, Matrix3xX, Vector3};

/// One damped-least-squares (Levenberg-Marquardt) step for a position residual:
/// `Δq = (JᵀJ + λI)⁻¹ Jᵀ e`, computed as `Jᵀ (JJᵀ + λI)⁻¹ e` (the same vector by the
/// push-through identity, but a 3×3 solve instead of an nv×nv one).
///
/// `jacobian` is 3×nv, `error` is goal − current position (m), `damping` is λ (m²) ≥ 0.
/// With λ = 0 and a singular J this falls back to the minimum-norm pseudo-inverse step.
pub fn damped_least_squares(
    jacobian: &Matrix3xX<f64>,
    error: &Vector3<f64>,
    damping: f64,
) -> nalgebra::DVector<f64> {
    let jjt: Matrix3<f64> = jacobian * jacobian.transpose() + Matrix3::identity() * damping;
    let y = match jjt.cholesky() {
        Some(chol) => chol.solve(error),
        // λ = 0 at a singular configuration: least-squares via SVD, tiny singular values cut.
        None => jjt
            .svd(true, true)
            .solve(error, 1e-12)
            .unwrap_or_else(|_| Vector3::zeros()),
    };
    jacobian.transpose() * y
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::DVector;

    fn jac(rows: [[f64; 2]; 3]) -> Matrix3xX<f64> {
        Matrix3xX::from_row_slice(&[
            rows[0][0], rows[0][1], rows[1][0], rows[1][1], rows[2][0], rows[2][1],
        ])
    }

    #[test]
    fn matches_the_normal_equations_form() {
        let j = jac([[1.0, 0.5], [0.0, 2.0], [0.3, -1.0]]);
        let e = Vector3::new(0.1, -0.2, 0.05);
        let lambda = 0.15;
        let jt = j.transpose();
        let expected = (&jt * &j + nalgebra::DMatrix::identity(2, 2) * lambda)
            .try_inverse()
            .unwrap()
            * (&jt * e);
        let got = damped_least_squares(&j, &e, lambda);
        assert!((got - expected).norm() < 1e-12);
    }

    #[test]
    fn undamped_step_on_a_full_rank_jacobian_solves_the_residual() {
        // 3×3 invertible: λ = 0 gives J⁻¹e exactly.
        let j = Matrix3xX::from_row_slice(&[2.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 1.0, 4.0]);
        let e = Vector3::new(1.0, 2.0, 3.0);
        let dq = damped_least_squares(&j, &e, 0.0);
        assert!((&j * &dq - e).norm() < 1e-12);
    }

    #[test]
    fn singular_jacobian_gives_a_finite_step() {
        let j = jac([[0.0, 0.0], [0.0, 0.0], [0.0, 0.0]]);
        let dq = damped_least_squares(&j, &Vector3::new(1.0, 0.0, 0.0), 0.0);
        assert_eq!(dq, DVector::zeros(2));
        let j = jac([[1.0, 1.0], [0.0, 0.0], [0.0, 0.0]]);
        let dq = damped_least_squares(&j, &Vector3::new(1.0, 1.0, 0.0), 0.0);
        assert!(dq.iter().all(|v| v.is_finite()));
        assert!((dq[0] - 0.5).abs() < 1e-9 && (dq[1] - 0.5).abs() < 1e-9);
    }

    #[test]
    fn damping_shrinks_the_step() {
        let j = jac([[1.0, 0.0], [0.0, 1.0], [0.0, 0.0]]);
        let e = Vector3::new(1.0, 0.0, 0.0);
        let small = damped_least_squares(&j, &e, 1.0).norm();
        let large = damped_least_squares(&j, &e, 0.0).norm();
        assert!((large - 1.0).abs() < 1e-12 && (small - 0.5).abs() < 1e-12);
    }
}
