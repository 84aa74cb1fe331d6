//! The small dense linear algebra that the IK solvers and the controller share: the damped
//! least-squares solve, the smallest singular value and the manipulability of a task Jacobian.
//! Position and pose tasks (3 and 6 rows) run in fixed-size matrices on the stack, since these
//! run several times a tick; other row counts take the general path.

use nalgebra::{DMatrix, DVector, Matrix3, SMatrix, SVector};

/// `out = Jᵀ (JJᵀ + μI)⁻¹ x`: the damped least-squares solution of `J out = x` (`out` has J's
/// column count). Returns false, leaving `out` untouched, when `JJᵀ + μI` is not positive
/// definite (μ = 0 at a singular pose); the caller chooses the fallback.
pub fn dls_solve(jac: &DMatrix<f64>, x: &DVector<f64>, mu: f64, out: &mut DVector<f64>) -> bool {
    match jac.nrows() {
        3 => dls_fixed::<3>(jac, x, mu, out),
        6 => dls_fixed::<6>(jac, x, mu, out),
        m => match (jac * jac.transpose() + DMatrix::identity(m, m) * mu).cholesky() {
            Some(c) => {
                out.copy_from(&(jac.transpose() * c.solve(x)));
                true
            }
            None => false,
        },
    }
}

/// [`dls_solve`] for an `M`-row Jacobian: `JJᵀ + μI` summed column by column, `Jᵀy` written
/// straight into `out`.
fn dls_fixed<const M: usize>(
    jac: &DMatrix<f64>,
    x: &DVector<f64>,
    mu: f64,
    out: &mut DVector<f64>,
) -> bool {
    let mut jjt = SMatrix::<f64, M, M>::identity() * mu;
    for col in jac.column_iter() {
        let c: SVector<f64, M> = col.fixed_rows::<M>(0).into_owned();
        jjt += c * c.transpose();
    }
    let Some(chol) = jjt.cholesky() else {
        return false;
    };
    let y = chol.solve(&x.fixed_rows::<M>(0).into_owned());
    for (o, col) in out.iter_mut().zip(jac.column_iter()) {
        *o = col.fixed_rows::<M>(0).dot(&y);
    }
    true
}

/// `JJᵀ` of a 3- or 6-row Jacobian, on the stack.
fn gram<const M: usize>(jac: &DMatrix<f64>) -> SMatrix<f64, M, M> {
    let j = jac.fixed_rows::<M>(0);
    j * j.transpose()
}

/// The smallest of the min(m, n) singular values of `jac` (m×n): for m ≤ n the square root
/// of `JJᵀ`'s smallest eigenvalue. An arm with fewer joints than the task has rows (a 5-DoF
/// arm on a pose) always has JJᵀ singular; how near it is to losing one of the directions it
/// does move is its n-th singular value.
pub fn smallest_singular_value(jac: &DMatrix<f64>) -> f64 {
    if jac.ncols() < jac.nrows() {
        return singular_value_at(jac, jac.ncols());
    }
    let smallest = match jac.nrows() {
        3 => smallest_eigenvalue3(&gram::<3>(jac)),
        6 => gram::<6>(jac).symmetric_eigenvalues().min(),
        _ => (jac * jac.transpose()).symmetric_eigenvalues().min(),
    };
    smallest.max(0.0).sqrt()
}

/// The `dim`-th largest singular value of `jac` (1-based; the smallest when `dim` is its
/// rows): how near a singularity a task of dimension `dim` is, when its rows hold
/// directions no joint moves (several tasks stacked, one of them on fewer joints than rows).
pub fn singular_value_at(jac: &DMatrix<f64>, dim: usize) -> f64 {
    let mut eigen: Vec<f64> = (jac * jac.transpose())
        .symmetric_eigenvalues()
        .iter()
        .copied()
        .collect();
    eigen.sort_by(|a, b| b.total_cmp(a));
    eigen
        .get(dim.saturating_sub(1))
        .copied()
        .unwrap_or(0.0)
        .max(0.0)
        .sqrt()
}

/// The smallest eigenvalue of a symmetric 3×3 matrix, in closed form (the trigonometric
/// solution of its characteristic cubic).
pub fn smallest_eigenvalue3(a: &Matrix3<f64>) -> f64 {
    let off = a[(0, 1)].powi(2) + a[(0, 2)].powi(2) + a[(1, 2)].powi(2);
    let q = a.trace() / 3.0;
    let spread = (a[(0, 0)] - q).powi(2) + (a[(1, 1)] - q).powi(2) + (a[(2, 2)] - q).powi(2);
    let p = ((spread + 2.0 * off) / 6.0).sqrt();
    if p <= f64::EPSILON * q.abs().max(f64::MIN_POSITIVE) {
        return q; // a multiple of the identity
    }
    let b = (a - Matrix3::identity() * q) / p;
    let phi = (b.determinant() / 2.0).clamp(-1.0, 1.0).acos() / 3.0;
    q + 2.0 * p * (phi + 2.0 * std::f64::consts::FRAC_PI_3).cos()
}

/// Yoshikawa's manipulability `√det(J Jᵀ)` of the task Jacobian `jac` (3 position rows, or
/// 6 with the rotation rows, which are scaled by `rotation_weight` as the IK weighs them):
/// 0 at a singularity. In m³ for position goals.
pub fn manipulability(jac: &DMatrix<f64>, rotation_weight: f64) -> f64 {
    // Scaling three rows by w scales det(JJᵀ) by w⁶.
    let det = match jac.nrows() {
        3 => gram::<3>(jac).determinant(),
        _ => gram::<6>(jac).determinant() * rotation_weight.powi(6),
    };
    det.max(0.0).sqrt()
}

/// How many independent directions the task Jacobian `jac` spans: its rank, singular values
/// above 1e-9 of the largest counting. At a generic configuration this is the task's own
/// dimension: 3 for a spatial arm's position, 2 for a planar chain or an arm of two joints.
pub fn task_dimension(jac: &DMatrix<f64>) -> usize {
    let sv = jac.clone().singular_values();
    let largest = sv.max();
    sv.iter().filter(|&&s| s > 1e-9 * largest).count()
}

/// The manipulability over a task of `dim` dimensions: [`manipulability`] when `dim` is every
/// row of `jac`; else the product of its `dim` largest singular values (rotation rows weighted
/// as there), the volume of the task the arm can do, so that an arm whose task has fewer
/// dimensions than the goal's rows is not always 0.
pub fn manipulability_in(jac: &DMatrix<f64>, rotation_weight: f64, dim: usize) -> f64 {
    if dim >= jac.nrows() {
        return manipulability(jac, rotation_weight);
    }
    let mut weighted = jac.clone();
    if weighted.nrows() == 6 {
        weighted.rows_mut(3, 3).scale_mut(rotation_weight);
    }
    let mut sv: Vec<f64> = weighted.singular_values().iter().copied().collect();
    sv.sort_by(|a, b| b.total_cmp(a));
    sv.iter().take(dim).product()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_singular_value_at_a_tasks_dimension_skips_rows_no_joint_moves() {
        // Rows 0..3 a full 3×3 block; row 3 all zeros (a direction no joint moves).
        let mut j = DMatrix::zeros(4, 3);
        j.view_mut((0, 0), (3, 3))
            .copy_from(&DMatrix::from_row_slice(
                3,
                3,
                &[2.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.5],
            ));
        // Three joints: the smallest of their three singular values, not JJᵀ's zero.
        assert!((smallest_singular_value(&j) - 0.5).abs() < 1e-12);
        assert!((singular_value_at(&j, 3) - 0.5).abs() < 1e-12);
        assert!((singular_value_at(&j, 1) - 2.0).abs() < 1e-12);
        assert_eq!(singular_value_at(&j, 9), 0.0);
    }

    #[test]
    fn the_damped_solve_matches_the_normal_equations_on_every_row_count() {
        for rows in [2, 3, 6] {
            let j = DMatrix::from_fn(rows, 7, |r, c| ((r * 7 + c * 3) % 5) as f64 - 1.7);
            let x = DVector::from_fn(rows, |r, _| 0.1 * r as f64 - 0.2);
            let jt = j.transpose();
            let expected = (&jt * &j + DMatrix::identity(7, 7) * 0.15)
                .try_inverse()
                .unwrap()
                * (&jt * &x);
            let mut out = DVector::zeros(7);
            assert!(dls_solve(&j, &x, 0.15, &mut out));
            assert!((out - expected).norm() < 1e-10, "{rows} rows");
        }
    }

    #[test]
    fn an_undamped_singular_solve_reports_failure_and_leaves_the_output() {
        let j = DMatrix::from_row_slice(3, 2, &[1.0, 1.0, 0.0, 0.0, 0.0, 0.0]);
        let mut out = DVector::from_element(2, 7.0);
        assert!(!dls_solve(
            &j,
            &DVector::from_element(3, 1.0),
            0.0,
            &mut out
        ));
        assert_eq!(out, DVector::from_element(2, 7.0));
    }

    #[test]
    fn the_closed_form_smallest_eigenvalue_agrees_with_nalgebras() {
        let mut seed = 7u64;
        let mut next = || {
            seed = seed
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (seed >> 11) as f64 / (1u64 << 53) as f64 - 0.5
        };
        for _ in 0..1000 {
            let m = Matrix3::from_fn(|_, _| next());
            let a = m * m.transpose();
            let exact = a.symmetric_eigenvalues().min();
            assert!((smallest_eigenvalue3(&a) - exact).abs() < 1e-12, "{a}");
        }
        assert_eq!(smallest_eigenvalue3(&(Matrix3::identity() * 2.0)), 2.0);
    }

    #[test]
    fn singular_values_and_manipulability_of_known_matrices() {
        // Fewer columns than rows: the smallest of the n singular values, not JJᵀ's zero.
        let j = DMatrix::from_row_slice(3, 2, &[1.0, 0.0, 0.0, 2.0, 0.0, 0.0]);
        assert!((smallest_singular_value(&j) - 1.0).abs() < 1e-12);
        let j = DMatrix::from_row_slice(3, 3, &[3.0, 0.0, 0.0, 0.0, 2.0, 0.0, 0.0, 0.0, 0.5]);
        assert!((smallest_singular_value(&j) - 0.5).abs() < 1e-12);
        assert!((manipulability(&j, 1.0) - 3.0).abs() < 1e-12);
    }

    #[test]
    fn a_planar_task_has_two_dimensions_and_a_manipulability_above_zero() {
        // A planar chain: no motion along z.
        let j = DMatrix::from_row_slice(3, 3, &[1.0, 0.5, 0.2, 0.3, 1.0, 0.4, 0.0, 0.0, 0.0]);
        assert_eq!(task_dimension(&j), 2);
        assert_eq!(manipulability(&j, 1.0), 0.0);
        let m = manipulability_in(&j, 1.0, 2);
        let gram = &j * j.transpose();
        let exact = (gram[(0, 0)] * gram[(1, 1)] - gram[(0, 1)] * gram[(1, 0)]).sqrt();
        assert!((m - exact).abs() < 1e-12, "{m} against {exact}");
    }
}
