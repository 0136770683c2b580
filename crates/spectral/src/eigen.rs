//! Eigen-decomposition of small complex Hermitian matrices by the cyclic Jacobi method.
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

    // Sort descending; the sort is stable, so equal eigenvalues keep their positions.
    let mut order: Vec<usize> = (0..n).collect();
    order.sort_by(|&x, &y| a[y * n + y].re.total_cmp(&a[x * n + x].re));
    let values: Vec<f64> = order.iter().map(|&k| a[k * n + k].re).collect();
    let mut vectors = vec![zero; n * n];
    for (column, &k) in order.iter().enumerate() {
        // Phase: the first component of largest modulus becomes real and positive.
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
