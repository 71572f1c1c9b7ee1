//! Small numerical helpers: a symmetric positive-definite solve, a symmetric eigen-decomposition
//! and the pseudo-inverse it gives, quantiles, the normal distribution and Student's t.

/// Solve `a x = b` for a symmetric positive-definite `a` (row-major `n x n`) by Cholesky.
/// `None` if `a` is not positive definite.
pub fn solve_spd(a: &[f64], b: &[f64], n: usize) -> Option<Vec<f64>> {
    let mut l = vec![0.0; n * n];
    for i in 0..n {
        for j in 0..=i {
            let mut s = a[i * n + j];
            for k in 0..j {
                s -= l[i * n + k] * l[j * n + k];
            }
            if i == j {
                if s <= 0.0 || !s.is_finite() {
                    return None;
                }
                l[i * n + i] = s.sqrt();
            } else {
                l[i * n + j] = s / l[j * n + j];
            }
        }
    }
    let mut y = vec![0.0; n];
    for i in 0..n {
        let mut s = b[i];
        for k in 0..i {
            s -= l[i * n + k] * y[k];
        }
        y[i] = s / l[i * n + i];
    }
    let mut x = vec![0.0; n];
    for i in (0..n).rev() {
        let mut s = y[i];
        for k in (i + 1)..n {
            s -= l[k * n + i] * x[k];
        }
        x[i] = s / l[i * n + i];
    }
    Some(x)
}

/// Eigen-decomposition of a symmetric matrix (row-major `n x n`) by cyclic Jacobi rotations:
/// the eigenvalues and the eigenvectors as the columns of a row-major `n x n` matrix.
pub fn sym_eigen(a: &[f64], n: usize) -> (Vec<f64>, Vec<f64>) {
    let mut m = a.to_vec();
    let mut v = vec![0.0; n * n];
    for i in 0..n {
        v[i * n + i] = 1.0;
    }
    let scale: f64 = m.iter().map(|x| x * x).sum::<f64>().sqrt().max(f64::MIN_POSITIVE);
    for _sweep in 0..100 {
        let off: f64 = (0..n)
            .flat_map(|i| (0..n).filter(move |j| *j != i).map(move |j| (i, j)))
            .map(|(i, j)| m[i * n + j] * m[i * n + j])
            .sum();
        if off.sqrt() <= 1e-15 * scale {
            break;
        }
        for p in 0..n {
            for q in (p + 1)..n {
                let apq = m[p * n + q];
                if apq.abs() <= 1e-300 {
                    continue;
                }
                let theta = (m[q * n + q] - m[p * n + p]) / (2.0 * apq);
                let sign = if theta >= 0.0 { 1.0 } else { -1.0 };
                let t = sign / (theta.abs() + (theta * theta + 1.0).sqrt());
                let c = 1.0 / (t * t + 1.0).sqrt();
                let s = t * c;
                for k in 0..n {
                    let (mkp, mkq) = (m[k * n + p], m[k * n + q]);
                    m[k * n + p] = c * mkp - s * mkq;
                    m[k * n + q] = s * mkp + c * mkq;
                }
                for k in 0..n {
                    let (mpk, mqk) = (m[p * n + k], m[q * n + k]);
                    m[p * n + k] = c * mpk - s * mqk;
                    m[q * n + k] = s * mpk + c * mqk;
                }
                for k in 0..n {
                    let (vkp, vkq) = (v[k * n + p], v[k * n + q]);
                    v[k * n + p] = c * vkp - s * vkq;
                    v[k * n + q] = s * vkp + c * vkq;
                }
            }
        }
    }
    ((0..n).map(|i| m[i * n + i]).collect(), v)
}

/// The Moore-Penrose pseudo-inverse of a symmetric positive semi-definite matrix, its rank and
/// the projector onto its null space (eigenvalues below `1e-9` of the largest count as zero).
#[derive(Debug, Clone, PartialEq)]
pub struct PseudoInverse {
    /// Size of the matrix.
    pub n: usize,
    /// The pseudo-inverse, row-major.
    pub inverse: Vec<f64>,
    /// Its rank.
    pub rank: usize,
    /// The orthogonal projector onto the null space, row-major.
    pub null: Vec<f64>,
}

impl PseudoInverse {
    /// Of the symmetric positive semi-definite `a` (row-major `n x n`).
    pub fn of(a: &[f64], n: usize) -> PseudoInverse {
        let (values, vectors) = sym_eigen(a, n);
        let top = values.iter().fold(0.0_f64, |m, v| m.max(v.abs()));
        let tol = 1e-9 * top.max(f64::MIN_POSITIVE);
        let mut inverse = vec![0.0; n * n];
        let mut null = vec![0.0; n * n];
        let mut rank = 0;
        for (j, &lambda) in values.iter().enumerate() {
            let (target, w) = if lambda > tol {
                rank += 1;
                (&mut inverse, 1.0 / lambda)
            } else {
                (&mut null, 1.0)
            };
            for r in 0..n {
                let vr = vectors[r * n + j] * w;
                if vr == 0.0 {
                    continue;
                }
                for c in 0..n {
                    target[r * n + c] += vr * vectors[c * n + j];
                }
            }
        }
        PseudoInverse { n, inverse, rank, null }
    }

    /// `x^T A^+ y`.
    pub fn form(&self, x: &[f64], y: &[f64]) -> f64 {
        let n = self.n;
        (0..n).map(|i| x[i] * (0..n).map(|j| self.inverse[i * n + j] * y[j]).sum::<f64>()).sum()
    }

    /// `A^+ x`.
    pub fn apply(&self, x: &[f64]) -> Vec<f64> {
        let n = self.n;
        (0..n).map(|i| (0..n).map(|j| self.inverse[i * n + j] * x[j]).sum()).collect()
    }
}

/// The standard normal distribution function (Abramowitz and Stegun 7.1.26 through `erf`,
/// absolute error below 1.5e-7).
pub fn normal_cdf(x: f64) -> f64 {
    let z = x.abs() / std::f64::consts::SQRT_2;
    let t = 1.0 / (1.0 + 0.327_591_1 * z);
    let poly =
        t * (0.254_829_592 + t * (-0.284_496_736 + t * (1.421_413_741 + t * (-1.453_152_027 + t * 1.061_405_429))));
    let erf = 1.0 - poly * (-z * z).exp();
    if x >= 0.0 { 0.5 * (1.0 + erf) } else { 0.5 * (1.0 - erf) }
}

/// The `q` quantile (0 to 1) of `values` by linear interpolation; NaNs are left out. `None` if empty.
pub fn quantile(values: &[f64], q: f64) -> Option<f64> {
    let mut v: Vec<f64> = values.iter().copied().filter(|x| x.is_finite()).collect();
    if v.is_empty() {
        return None;
    }
    v.sort_by(f64::total_cmp);
    let pos = q.clamp(0.0, 1.0) * (v.len() - 1) as f64;
    let lo = pos.floor() as usize;
    let hi = pos.ceil() as usize;
    Some(v[lo] + (v[hi] - v[lo]) * (pos - lo as f64))
}

/// Mean of `values` (NaN if empty).
pub fn mean(values: &[f64]) -> f64 {
    values.iter().sum::<f64>() / values.len() as f64
}

/// Sample standard deviation (0 for fewer than two values).
pub fn sd(values: &[f64]) -> f64 {
    if values.len() < 2 {
        return 0.0;
    }
    let m = mean(values);
    (values.iter().map(|v| (v - m) * (v - m)).sum::<f64>() / (values.len() - 1) as f64).sqrt()
}

/// The two-sided 95 % quantile of Student's t with `df` degrees of freedom (0.975 quantile).
pub fn t975(df: usize) -> f64 {
    const T: [f64; 30] = [
        12.706, 4.303, 3.182, 2.776, 2.571, 2.447, 2.365, 2.306, 2.262, 2.228, 2.201, 2.179, 2.160, 2.145, 2.131,
        2.120, 2.110, 2.101, 2.093, 2.086, 2.080, 2.074, 2.069, 2.064, 2.060, 2.056, 2.052, 2.048, 2.045, 2.042,
    ];
    match df {
        0 => f64::NAN,
        d if d <= 30 => T[d - 1],
        d => 1.96 + 2.4 / d as f64,
    }
}

/// Half-width of the 95 % Welch interval of a difference of two means whose variances are `va`
/// and `vb`, with `df_a` and `df_b` degrees of freedom (Welch-Satterthwaite; their sum when both
/// variances are 0).
pub fn welch_half_width(va: f64, df_a: f64, vb: f64, df_b: f64) -> f64 {
    let df = if va + vb > 0.0 { (va + vb).powi(2) / (va * va / df_a + vb * vb / df_b) } else { df_a + df_b };
    t975(df.floor().max(1.0) as usize) * (va + vb).sqrt()
}

/// Mean and 95 % t-interval of `values`; the interval is `None` for fewer than two values.
pub fn mean_ci(values: &[f64]) -> (f64, Option<(f64, f64)>) {
    let m = mean(values);
    if values.len() < 2 {
        return (m, None);
    }
    let h = t975(values.len() - 1) * sd(values) / (values.len() as f64).sqrt();
    (m, Some((m - h, m + h)))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cholesky_solves() {
        let a = [4.0, 2.0, 2.0, 3.0];
        let x = solve_spd(&a, &[2.0, 1.0], 2).expect("spd");
        assert!((4.0 * x[0] + 2.0 * x[1] - 2.0).abs() < 1e-12 && (2.0 * x[0] + 3.0 * x[1] - 1.0).abs() < 1e-12);
        assert!(solve_spd(&[0.0], &[1.0], 1).is_none());
    }

    #[test]
    fn eigen_and_pseudo_inverse() {
        // A rank-2 matrix: [[2, 1, 1], [1, 2, -1], [1, -1, 2]] has eigenvalues 3, 3, 0.
        let a = [2.0, 1.0, 1.0, 1.0, 2.0, -1.0, 1.0, -1.0, 2.0];
        let (mut values, _) = sym_eigen(&a, 3);
        values.sort_by(f64::total_cmp);
        assert!(
            values[0].abs() < 1e-12 && (values[1] - 3.0).abs() < 1e-12 && (values[2] - 3.0).abs() < 1e-12,
            "{values:?}"
        );
        let p = PseudoInverse::of(&a, 3);
        assert_eq!(p.rank, 2);
        // The null space is spanned by (1, -1, -1) / sqrt 3.
        let n = [1.0, -1.0, -1.0];
        for i in 0..3 {
            for j in 0..3 {
                assert!((p.null[i * 3 + j] - n[i] * n[j] / 3.0).abs() < 1e-12);
            }
        }
        // A A^+ A = A.
        let mul = |x: &[f64], y: &[f64]| -> Vec<f64> {
            (0..9).map(|k| (0..3).map(|m| x[(k / 3) * 3 + m] * y[m * 3 + k % 3]).sum()).collect()
        };
        let back = mul(&mul(&a, &p.inverse), &a);
        assert!(back.iter().zip(&a).all(|(x, y)| (x - y).abs() < 1e-12), "{back:?}");
        assert!((normal_cdf(1.959_964) - 0.975).abs() < 1e-6 && (normal_cdf(0.0) - 0.5).abs() < 1e-9);
    }

    #[test]
    fn quantiles_and_intervals() {
        assert_eq!(quantile(&[3.0, 1.0, 2.0, f64::NAN], 0.5), Some(2.0));
        assert_eq!(quantile(&[1.0, 2.0], 0.25), Some(1.25));
        let (m, ci) = mean_ci(&[1.0, 3.0]);
        assert_eq!(m, 2.0);
        let (lo, hi) = ci.expect("two values");
        assert!((hi - 2.0 - 12.706).abs() < 1e-9 && (2.0 - lo - 12.706).abs() < 1e-9);
    }
}
