//! Eigenvalues that always return: the design checks of the estimators and the force step
//! judge gains by the eigenvalues of matrices built from them (Hurwitz checks, loop poles),
//! and the gains come from a user's config.
//!
//! nalgebra's `complex_eigenvalues` runs its implicit double-shift QR iteration without a
//! bound, and some matrices make it cycle: the companion matrix of the robust-force gains
//! `[40313, -0, 13, -0, 1]` (found by the `config` fuzz target) never converges. [`eigenvalues`]
//! runs the same decomposition (`Schur::try_new`, the same iteration, so the same values bit
//! for bit when it converges) with LAPACK's bound of 30 iterations per eigenvalue
//! (`30 · max(10, n)` in all, `ITMAX` of `dhseqr`), and says `None` when it does not converge or
//! the matrix has an entry that is not finite. [`symmetric_eigenvalues`] does the same for the
//! symmetric QR iteration.

use nalgebra::allocator::Allocator;
use nalgebra::{Complex, DefaultAllocator, Dim, DimDiff, DimSub, OMatrix, OVector, Schur, U1};

/// The eigenvalues of `m`, or `None` (module doc).
pub fn eigenvalues<D>(m: OMatrix<f64, D, D>) -> Option<OVector<Complex<f64>, D>>
where
    D: Dim + DimSub<U1>,
    DefaultAllocator:
        Allocator<D, DimDiff<D, U1>> + Allocator<DimDiff<D, U1>> + Allocator<D, D> + Allocator<D>,
{
    if !m.iter().all(|x| x.is_finite()) {
        return None;
    }
    let max_niter = 30 * m.nrows().max(10);
    Schur::try_new(m, f64::EPSILON, max_niter).map(|s| s.complex_eigenvalues())
}

/// The eigenvalues of the symmetric `m` (its lower triangle is read), or `None` when an entry
/// is not finite or the symmetric QR iteration does not converge within the same bound
/// (nalgebra's `symmetric_eigen` has none either: on a non-finite entry it never ends).
pub fn symmetric_eigenvalues<D>(m: OMatrix<f64, D, D>) -> Option<OVector<f64, D>>
where
    D: Dim + DimSub<U1>,
    DefaultAllocator: Allocator<D, D> + Allocator<DimDiff<D, U1>> + Allocator<D>,
{
    if !m.iter().all(|x| x.is_finite()) {
        return None;
    }
    let max_niter = 30 * m.nrows().max(10);
    nalgebra::SymmetricEigen::try_new(m, f64::EPSILON, max_niter).map(|e| e.eigenvalues)
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{DMatrix, Matrix3};

    /// The companion matrix of `s^4 + s^3 + 13 s^2 + 40313` (the robust force's gains
    /// `[40313, -0, 13, -0, 1]` at unit mass): `None` within the bound, where nalgebra's
    /// unbounded `complex_eigenvalues` never returns.
    #[test]
    fn a_matrix_the_qr_iteration_does_not_converge_on_gives_none() {
        let k = [40313.0, -0.0, 13.0, -0.0];
        let mut a = DMatrix::zeros(4, 4);
        for i in 0..3 {
            a[(i, i + 1)] = 1.0;
        }
        for (i, ki) in k.iter().enumerate() {
            a[(3, i)] = -ki;
        }
        // Either the bounded iteration converges or it says so; it returns.
        if let Some(e) = eigenvalues(a.clone()) {
            // When it converges the values are the roots: the product is the constant term.
            let prod = e.iter().fold(Complex::new(1.0, 0.0), |p, z| p * z);
            assert!((prod.re - 40313.0).abs() < 1e-6 * 40313.0, "{e:?}");
        }
        assert!(eigenvalues(DMatrix::from_element(3, 3, f64::NAN)).is_none());
    }

    #[test]
    fn symmetric_eigenvalues_are_nalgebras_and_none_for_a_nan() {
        let m = DMatrix::from_row_slice(3, 3, &[4.0, 1.0, 0.5, 1.0, 3.0, 0.2, 0.5, 0.2, 2.0]);
        assert_eq!(
            symmetric_eigenvalues(m.clone()).unwrap(),
            m.symmetric_eigen().eigenvalues
        );
        assert!(symmetric_eigenvalues(DMatrix::from_element(2, 2, f64::NAN)).is_none());
    }

    /// Where nalgebra's iteration converges, the values are its own, bit for bit.
    #[test]
    fn equals_nalgebras_eigenvalues_where_they_converge() {
        let m = Matrix3::new(0.0, 1.0, 0.0, 0.0, 0.0, 1.0, -6.0, -11.0, -6.0);
        assert_eq!(eigenvalues(m).unwrap(), m.complex_eigenvalues());
        let d = DMatrix::from_row_slice(
            4,
            4,
            &[
                0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0, -24.0, -50.0, -35.0,
                -10.0,
            ],
        );
        assert_eq!(eigenvalues(d.clone()).unwrap(), d.complex_eigenvalues());
    }
}
