//! Small dense-vector kernels shared by the minimisers and the line search.

/// Vectors at least this long run [`dot`] and [`axpy`] compiled for AVX2 where the processor has it; shorter ones
/// (a vertex's three coordinates) are not worth the dispatch.
const SIMD_MIN: usize = 64;

/// Dot product with four independent accumulators (lets the compiler vectorise), summed
/// `(a₀ + a₁) + (a₂ + a₃) + tail`: the same bits on every instruction set.
pub(crate) fn dot(a: &[f64], b: &[f64]) -> f64 {
    debug_assert_eq!(a.len(), b.len());
    #[cfg(target_arch = "x86_64")]
    if a.len() >= SIMD_MIN
        && let Some(simd) = pulp::x86::V3::try_new()
    {
        return pulp::Simd::vectorize(simd, Dot(a, b));
    }
    dot_plain(a, b)
}

/// [`dot`] as one operation for pulp (compiled with the target features of the instruction set it runs on).
struct Dot<'a>(&'a [f64], &'a [f64]);

impl pulp::WithSimd for Dot<'_> {
    type Output = f64;

    #[inline(always)]
    fn with_simd<S: pulp::Simd>(self, _simd: S) -> f64 {
        dot_plain(self.0, self.1)
    }
}

#[inline(always)]
fn dot_plain(a: &[f64], b: &[f64]) -> f64 {
    let mut acc = [0.0_f64; 4];
    let (chunks_a, tail_a) = a.as_chunks::<4>();
    let (chunks_b, tail_b) = b.as_chunks::<4>();
    let tail: f64 = tail_a.iter().zip(tail_b).map(|(x, y)| x * y).sum();
    for (ca, cb) in chunks_a.iter().zip(chunks_b) {
        for k in 0..4 {
            acc[k] += ca[k] * cb[k];
        }
    }
    (acc[0] + acc[1]) + (acc[2] + acc[3]) + tail
}

/// Euclidean norm.
pub(crate) fn norm2(a: &[f64]) -> f64 {
    dot(a, a).sqrt()
}

/// Largest absolute component (0 for an empty slice).
pub(crate) fn norm_inf(a: &[f64]) -> f64 {
    a.iter().fold(0.0_f64, |m, v| m.max(v.abs()))
}

/// Largest Euclidean norm over consecutive blocks of `block` entries; a
/// trailing partial block counts as a block.
pub(crate) fn max_block_norm_unchecked(a: &[f64], block: usize) -> f64 {
    a.chunks(block.max(1)).map(|c| dot(c, c)).fold(0.0_f64, f64::max).sqrt()
}

/// `y += alpha * x` (compiled for AVX2 on long vectors, as [`dot`]).
pub(crate) fn axpy(alpha: f64, x: &[f64], y: &mut [f64]) {
    debug_assert_eq!(x.len(), y.len());
    #[cfg(target_arch = "x86_64")]
    if x.len() >= SIMD_MIN
        && let Some(simd) = pulp::x86::V3::try_new()
    {
        return pulp::Simd::vectorize(simd, Axpy(alpha, x, y));
    }
    axpy_plain(alpha, x, y);
}

/// [`axpy`] as one operation for pulp.
struct Axpy<'a>(f64, &'a [f64], &'a mut [f64]);

impl pulp::WithSimd for Axpy<'_> {
    type Output = ();

    #[inline(always)]
    fn with_simd<S: pulp::Simd>(self, _simd: S) {
        axpy_plain(self.0, self.1, self.2);
    }
}

#[inline(always)]
fn axpy_plain(alpha: f64, x: &[f64], y: &mut [f64]) {
    for (yi, xi) in y.iter_mut().zip(x) {
        *yi += alpha * xi;
    }
}

/// `true` when every entry is finite.
pub(crate) fn all_finite(a: &[f64]) -> bool {
    a.iter().all(|v| v.is_finite())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The dispatched kernels (AVX2 on long vectors, where the processor has it) give the plain loops' bits, on
    /// lengths around the dispatch threshold and the four-lane tail, with sums that round.
    #[test]
    fn dispatched_kernels_give_the_plain_loops_bits() {
        for n in [0, 3, 5, SIMD_MIN - 1, SIMD_MIN, SIMD_MIN + 3, 1001] {
            let a: Vec<f64> = (0..n).map(|i| 1.0 / (i as f64 + 0.3)).collect();
            let b: Vec<f64> = (0..n).map(|i| ((i * 7919 % 31) as f64 - 15.0) / 7.0).collect();
            assert_eq!(dot(&a, &b).to_bits(), dot_plain(&a, &b).to_bits(), "dot, n = {n}");
            let (mut y, mut z) = (b.clone(), b.clone());
            axpy(-0.37, &a, &mut y);
            axpy_plain(-0.37, &a, &mut z);
            assert!(y.iter().zip(&z).all(|(p, q)| p.to_bits() == q.to_bits()), "axpy, n = {n}");
            assert!(n == 0 || y != b, "axpy changed nothing");
        }
        assert_eq!(dot(&[1.0, 2.0, 3.0, 4.0, 5.0], &[1.0; 5]), 15.0);
    }
}
