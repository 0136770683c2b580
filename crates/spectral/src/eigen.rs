//! Eigen-decomposition of small complex Hermitian matrices: through faer
//! ([`hermitian_eigen_faer`], the principal inputs' route: Householder tridiagonalisation and
//! the tridiagonal solver, `O(n³)` once), and by the cyclic Jacobi method
//! ([`hermitian_eigen`], kept as the independent reference it is checked against).
//!
//! Both give the same [`HermitianEigen`]: eigenvalues descending, each eigenvector's phase
//! fixed the same way, so that they agree to round-off wherever the eigenvalues are apart.
//!
//! # The Jacobi method
//!
//! A Hermitian `n × n` matrix `A` is driven to diagonal form by plane rotations: for each
//! pair `p < q` in row order, with `a_pq = |a_pq|·e^{iφ}`, the unitary `J` equal to the
//! identity except for
//!
//! ```text
//! J_pp = c      J_pq = s
//! J_qp = −s·e^{−iφ}   J_qq = c·e^{−iφ}
//! θ = (a_qq − a_pp) / (2|a_pq|),   t = sgn θ / (|θ| + √(θ² + 1)),   c = 1/√(t² + 1),   s = t·c
//! ```
//!
//! makes `(JᴴAJ)_pq = 0`, with `a_pp ← a_pp − t|a_pq|`, `a_qq ← a_qq + t|a_pq|` (the phase
//! factor turns the pair into a real symmetric one, which the real Jacobi rotation then
//! diagonalises). The product of the rotations is `U`, so that `A = U·Λ·Uᴴ`.
//!
//! A rotation is skipped when `|a_pq| ≤ ε·√|a_pp·a_qq|` (ε the machine epsilon), the
//! criterion under which Jacobi's method computes even small eigenvalues of a well-scaled
//! positive definite matrix to high relative accuracy, or when `|a_pq| ≤ ε²·‖A‖_F`, far below
//! anything that could move an eigenvalue. Sweeps repeat until one makes no rotation (the
//! convergence is quadratic: typically 5 to 10 sweeps) or [`MAX_SWEEPS`] were made. The
//! pairs are visited in a fixed order, so the result is the same on every run.
//!
//! ```
//! use miso_spectral::eigen::hermitian_eigen;
//! use miso_spectral::Complex64;
//! let c = |re, im| Complex64::new(re, im);
//! // [[2, i], [−i, 2]] has eigenvalues 3 and 1.
//! let a = [c(2.0, 0.0), c(0.0, 1.0), c(0.0, -1.0), c(2.0, 0.0)];
//! let eigen = hermitian_eigen(&a, 2);
//! assert!((eigen.values[0] - 3.0).abs() < 1e-15 && (eigen.values[1] - 1.0).abs() < 1e-15);
//! // Column 0 of `vectors` is the unit eigenvector of 3: A·u = 3·u.
//! let u = eigen.vector(0);
//! let au0 = a[0] * u[0] + a[1] * u[1];
//! assert!((au0 - u[0] * 3.0).norm() < 1e-15);
//! ```

use faer::diag::Diag;
use faer::dyn_stack::{MemBuffer, MemStack};
use faer::linalg::evd::{self_adjoint_evd, self_adjoint_evd_scratch, ComputeEigenvectors};
use faer::{Mat, Par};
use num_complex::Complex64;

/// Sweeps after which the iteration stops even if a rotation was still made (then
/// [`HermitianEigen::converged`] is false). Far more than a matrix of up to 64 × 64 needs.
pub const MAX_SWEEPS: usize = 64;

/// Eigenvalues and unit eigenvectors of a Hermitian matrix, `A = U·Λ·Uᴴ`.
#[derive(Debug, Clone, PartialEq)]
pub struct HermitianEigen {
    /// Matrix size `n`.
    pub n: usize,
    /// Eigenvalues in descending order (ties in the order the rotations left them).
    pub values: Vec<f64>,
    /// `U`, row-major `n × n`: column `k` is the unit eigenvector of `values[k]`, its phase
    /// chosen so that its component of largest modulus (the first of equals) is real and
    /// positive.
    pub vectors: Vec<Complex64>,
    /// Sweeps made.
    pub sweeps: usize,
    /// False when [`MAX_SWEEPS`] sweeps did not bring every off-diagonal entry below the
    /// skip criterion.
    pub converged: bool,
}

impl HermitianEigen {
    /// The eigenvector of `values[k]` (column `k` of `U`).
    pub fn vector(&self, k: usize) -> Vec<Complex64> {
        (0..self.n).map(|i| self.vectors[i * self.n + k]).collect()
    }
}

/// Eigen-decomposition of the Hermitian `n × n` row-major `matrix`.
///
/// Only the diagonal's real parts and the entries above the diagonal are read; the lower
/// triangle is taken as their conjugates.
///
/// # Panics
///
/// When `matrix` does not hold `n²` values.
pub fn hermitian_eigen(matrix: &[Complex64], n: usize) -> HermitianEigen {
    assert_eq!(
        matrix.len(),
        n * n,
        "a {n} × {n} matrix holds {} values",
        n * n
    );
    let zero = Complex64::new(0.0, 0.0);
    let mut a = vec![zero; n * n];
    for i in 0..n {
        a[i * n + i] = Complex64::new(matrix[i * n + i].re, 0.0);
        for j in i + 1..n {
            a[i * n + j] = matrix[i * n + j];
            a[j * n + i] = matrix[i * n + j].conj();
        }
    }
    let mut v = vec![zero; n * n];
    for i in 0..n {
        v[i * n + i] = Complex64::new(1.0, 0.0);
    }
    let (sweeps, converged) = rotate(&mut a, &mut v, n);
    let values: Vec<f64> = (0..n).map(|k| a[k * n + k].re).collect();
    sorted(&values, &v, n, sweeps, converged)
}

/// Eigen-decomposition of the Hermitian `n × n` row-major `matrix` through faer's
/// self-adjoint eigen-solver (sequential: the same bits whatever the thread count), in the
/// form of [`hermitian_eigen`]: eigenvalues descending, each eigenvector's largest component
/// real and positive. `sweeps` is 0; `converged` is false if faer reported no convergence
/// (the values are then those of the Jacobi method instead).
///
/// Only the diagonal's real parts and the entries above the diagonal are read.
///
/// ```
/// use miso_spectral::eigen::{hermitian_eigen, hermitian_eigen_faer};
/// use miso_spectral::Complex64;
/// let c = |re, im| Complex64::new(re, im);
/// let a = [c(2.0, 0.0), c(0.0, 1.0), c(0.0, -1.0), c(2.0, 0.0)];
/// let (faer, jacobi) = (hermitian_eigen_faer(&a, 2), hermitian_eigen(&a, 2));
/// assert!((faer.values[0] - 3.0).abs() < 1e-15 && (faer.values[1] - 1.0).abs() < 1e-15);
/// for (x, y) in faer.vectors.iter().zip(&jacobi.vectors) {
///     assert!((x - y).norm() < 1e-15);
/// }
/// ```
///
/// # Panics
///
/// When `matrix` does not hold `n²` values.
pub fn hermitian_eigen_faer(matrix: &[Complex64], n: usize) -> HermitianEigen {
    assert_eq!(
        matrix.len(),
        n * n,
        "a {n} × {n} matrix holds {} values",
        n * n
    );
    let a = Mat::from_fn(n, n, |i, j| match i.cmp(&j) {
        std::cmp::Ordering::Equal => Complex64::new(matrix[i * n + i].re, 0.0),
        std::cmp::Ordering::Less => matrix[i * n + j],
        std::cmp::Ordering::Greater => matrix[j * n + i].conj(),
    });
    let mut s = Diag::<Complex64>::zeros(n);
    let mut u = Mat::<Complex64>::zeros(n, n);
    let mut buffer = MemBuffer::new(self_adjoint_evd_scratch::<Complex64>(
        n,
        ComputeEigenvectors::Yes,
        Par::Seq,
        Default::default(),
    ));
    let solved = self_adjoint_evd(
        a.as_ref(),
        s.as_mut(),
        Some(u.as_mut()),
        Par::Seq,
        MemStack::new(&mut buffer),
        Default::default(),
    );
    if solved.is_err() {
        let mut jacobi = hermitian_eigen(matrix, n);
        jacobi.converged = false;
        return jacobi;
    }
    let values: Vec<f64> = (0..n).map(|k| s[k].re).collect();
    let mut v = vec![Complex64::new(0.0, 0.0); n * n];
    for i in 0..n {
        for k in 0..n {
            v[i * n + k] = u[(i, k)];
        }
    }
    sorted(&values, &v, n, 0, true)
}

/// The decomposition with eigenvalues `values[k]` and eigenvectors the columns of the
/// row-major `v`, sorted descending (a stable sort: equal eigenvalues keep their positions)
/// and each eigenvector's phase fixed: its first component of largest modulus real and
/// positive.
fn sorted(
    values: &[f64],
    v: &[Complex64],
    n: usize,
    sweeps: usize,
    converged: bool,
) -> HermitianEigen {
    let zero = Complex64::new(0.0, 0.0);
    let mut order: Vec<usize> = (0..n).collect();
    order.sort_by(|&x, &y| values[y].total_cmp(&values[x]));
    let values: Vec<f64> = order.iter().map(|&k| values[k]).collect();
    let mut vectors = vec![zero; n * n];
    for (column, &k) in order.iter().enumerate() {
        let mut largest = (0, -1.0);
        for i in 0..n {
            let modulus = v[i * n + k].norm_sqr();
            if modulus > largest.1 {
                largest = (i, modulus);
            }
        }
        let pivot = v[largest.0 * n + k];
        let phase = if pivot == zero {
            Complex64::new(1.0, 0.0)
        } else {
            pivot.conj() / pivot.norm()
        };
        for i in 0..n {
            vectors[i * n + column] = v[i * n + k] * phase;
        }
        vectors[largest.0 * n + column].im = 0.0;
    }
    HermitianEigen {
        n,
        values,
        vectors,
        sweeps,
        converged,
    }
}

/// Cyclic Jacobi sweeps on the Hermitian `a` (both triangles stored), accumulating the
/// rotations into `v`; returns the sweeps made and whether the last one made no rotation.
fn rotate(a: &mut [Complex64], v: &mut [Complex64], n: usize) -> (usize, bool) {
    let eps = f64::EPSILON;
    let frobenius = a.iter().map(|x| x.norm_sqr()).sum::<f64>().sqrt();
    let floor = eps * eps * frobenius;
    for sweep in 1..=MAX_SWEEPS {
        let mut rotated = false;
        for p in 0..n {
            for q in p + 1..n {
                let apq = a[p * n + q];
                let r = apq.norm();
                let app = a[p * n + p].re;
                let aqq = a[q * n + q].re;
                if r <= floor || r <= eps * (app * aqq).abs().sqrt() {
                    continue;
                }
                rotated = true;
                let phase = apq / r;
                let theta = (aqq - app) / (2.0 * r);
                let t = if theta.abs() > 1e150 {
                    0.5 / theta
                } else {
                    theta.signum() / (theta.abs() + (theta * theta + 1.0).sqrt())
                };
                let c = 1.0 / (t * t + 1.0).sqrt();
                let s = t * c;
                let s_conj_phase = phase.conj() * s;
                let c_conj_phase = phase.conj() * c;
                // Columns: A ← A·J, U ← U·J.
                for m in [&mut *a, &mut *v] {
                    for row in m.chunks_exact_mut(n) {
                        let (xp, xq) = (row[p], row[q]);
                        row[p] = xp * c - xq * s_conj_phase;
                        row[q] = xp * s + xq * c_conj_phase;
                    }
                }
                // Rows: A ← Jᴴ·A.
                let s_phase = phase * s;
                let c_phase = phase * c;
                for column in 0..n {
                    let (xp, xq) = (a[p * n + column], a[q * n + column]);
                    a[p * n + column] = xp * c - xq * s_phase;
                    a[q * n + column] = xp * s + xq * c_phase;
                }
                let zero = Complex64::new(0.0, 0.0);
                a[p * n + p] = Complex64::new(app - t * r, 0.0);
                a[q * n + q] = Complex64::new(aqq + t * r, 0.0);
                a[p * n + q] = zero;
                a[q * n + p] = zero;
            }
        }
        if !rotated {
            return (sweep, true);
        }
    }
    (MAX_SWEEPS, false)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn c(re: f64, im: f64) -> Complex64 {
        Complex64::new(re, im)
    }

    #[test]
    fn diagonal_and_empty_matrices() {
        let empty = hermitian_eigen(&[], 0);
        assert!(empty.values.is_empty() && empty.converged);
        let a = [c(1.0, 0.0), c(0.0, 0.0), c(0.0, 0.0), c(5.0, 0.0)];
        let eigen = hermitian_eigen(&a, 2);
        assert_eq!(eigen.values, vec![5.0, 1.0]);
        assert_eq!(eigen.vector(0), vec![c(0.0, 0.0), c(1.0, 0.0)]);
        assert_eq!(eigen.sweeps, 1);
    }

    /// faer's route against the Jacobi reference on random positive semi-definite Hermitian
    /// matrices (`B·Bᴴ`, up to 64 × 64, some rank-deficient): eigenvalues within `1e-12·λ_1`;
    /// eigenvectors of eigenvalues apart from their neighbours by more than `1e-4·λ_1` within
    /// `1e-9` (after the same phase rule), and `A·u = λ·u` to round-off for every one.
    #[test]
    fn faer_and_jacobi_agree_to_round_off() {
        let mut lcg = miso_testkit::Lcg::new(11);
        for (n, rank) in [
            (1, 1),
            (2, 2),
            (5, 5),
            (16, 16),
            (17, 9),
            (40, 40),
            (64, 64),
        ] {
            let b: Vec<Complex64> = (0..n * rank)
                .map(|_| c(lcg.centred(), lcg.centred()))
                .collect();
            let mut a = vec![c(0.0, 0.0); n * n];
            for i in 0..n {
                for j in 0..n {
                    for k in 0..rank {
                        a[i * n + j] += b[i * rank + k] * b[j * rank + k].conj();
                    }
                }
            }
            let (faer, jacobi) = (hermitian_eigen_faer(&a, n), hermitian_eigen(&a, n));
            assert!(faer.converged && jacobi.converged, "n = {n}");
            let largest = jacobi.values[0];
            for k in 0..n {
                let (x, y) = (faer.values[k], jacobi.values[k]);
                assert!(
                    (x - y).abs() <= 1e-12 * largest,
                    "n = {n}, λ_{k}: {x} vs {y}"
                );
                let u = faer.vector(k);
                for i in 0..n {
                    let au: Complex64 = (0..n).map(|j| a[i * n + j] * u[j]).sum();
                    assert!(
                        (au - u[i] * x).norm() <= 1e-12 * largest,
                        "n = {n}, k = {k}"
                    );
                }
                let gap = [k.checked_sub(1), Some(k + 1)]
                    .into_iter()
                    .flatten()
                    .filter(|&m| m < n)
                    .map(|m| (jacobi.values[m] - y).abs())
                    .fold(f64::INFINITY, f64::min);
                if gap > 1e-4 * largest {
                    for (p, q) in u.iter().zip(jacobi.vector(k)) {
                        assert!((p - q).norm() <= 1e-9, "n = {n}, u_{k}: {p} vs {q}");
                    }
                }
            }
        }
    }

    #[test]
    fn zero_and_rank_one_matrices_converge() {
        let eigen = hermitian_eigen(&[c(0.0, 0.0); 9], 3);
        assert!(eigen.converged && eigen.values.iter().all(|&v| v == 0.0));
        // u·uᴴ with u = (1, i, 1 − i): eigenvalues |u|² = 4, 0, 0.
        let u = [c(1.0, 0.0), c(0.0, 1.0), c(1.0, -1.0)];
        let a: Vec<Complex64> = (0..9).map(|k| u[k / 3] * u[k % 3].conj()).collect();
        let eigen = hermitian_eigen(&a, 3);
        assert!(eigen.converged);
        assert!((eigen.values[0] - 4.0).abs() < 1e-14);
        assert!(eigen.values[1].abs() < 1e-14 && eigen.values[2].abs() < 1e-14);
    }
}
