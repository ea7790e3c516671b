//! `exp` for the non-positive arguments of softmax, log-sum-exp and the logistic function, as
//! a branch-free polynomial that vectorises where a call to the C library's `expf` cannot:
//! decode attention, the fused training operations and the MLP activation all take it from here.

/// Lanes of the vector loops (one AVX-512 register of f32).
pub(crate) const LANES: usize = 16;

/// `a · b + c`, fused into one rounding where `FUSED` (only for code compiled with FMA, where it
/// is one instruction rather than a library call).
#[inline(always)]
pub(crate) fn mul_add<const FUSED: bool>(a: f32, b: f32, c: f32) -> f32 {
    if FUSED { a.mul_add(b, c) } else { a * b + c }
}

/// `s[i] = exp(s[i] − max)` for every score; returns their sum.
#[inline(always)]
pub(crate) fn exp_shifted<const FUSED: bool>(s: &mut [f32], max: f32) -> f32 {
    let mut lanes = [0.0f32; LANES];
    let mut chunks = s.chunks_exact_mut(LANES);
    for chunk in &mut chunks {
        for l in 0..LANES {
            chunk[l] = exp_nonpositive::<FUSED>(chunk[l] - max);
            lanes[l] += chunk[l];
        }
    }
    let mut tail = 0.0;
    for x in chunks.into_remainder() {
        *x = exp_nonpositive::<FUSED>(*x - max);
        tail += *x;
    }
    lanes.iter().sum::<f32>() + tail
}

/// `exp(x)` for `x ≤ 0` without branches or library calls, so that it vectorises: `x = n·ln 2 + r`
/// with `|r| ≤ ln 2 / 2`, `exp(r)` by its Taylor series to degree 7 (truncation below 6e-9), and
/// `2ⁿ` built in the exponent bits. Inputs below −87 give `exp(−87)` ≈ 1.6e-38, where a softmax
/// weight is nil anyway; NaN stays NaN.
#[inline(always)]
pub(crate) fn exp_nonpositive<const FUSED: bool>(x: f32) -> f32 {
    // Adding 1.5·2²³ rounds to an integer, which then sits in the low mantissa bits.
    const ROUND: f32 = 12_582_912.0;
    const LN2_HI: f32 = 0.693_145_75;
    const LN2_LO: f32 = 1.428_606_8e-6;
    let x = if x < -87.0 { -87.0 } else { x };
    let t = mul_add::<FUSED>(x, std::f32::consts::LOG2_E, ROUND);
    let n = t - ROUND;
    let r = mul_add::<FUSED>(-n, LN2_LO, mul_add::<FUSED>(-n, LN2_HI, x));
    let mut p = 1.0 / 5040.0;
    for c in [1.0 / 720.0, 1.0 / 120.0, 1.0 / 24.0, 1.0 / 6.0, 0.5, 1.0, 1.0] {
        p = mul_add::<FUSED>(p, r, c);
    }
    let exponent = (t.to_bits() as i32).wrapping_sub(ROUND.to_bits() as i32).wrapping_add(127);
    p * f32::from_bits((exponent as u32) << 23)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The polynomial exponential is within 2 ulp of `f32::exp` on both code paths.
    #[test]
    fn the_vector_exponential_is_close_to_exp() {
        for i in 0..=200_000 {
            let x = -87.0 * i as f32 / 200_000.0;
            let want = x.exp();
            for got in [exp_nonpositive::<true>(x), exp_nonpositive::<false>(x)] {
                let ulps = (got.to_bits() as i64 - want.to_bits() as i64).abs();
                assert!(ulps <= 2, "exp({x}): {got} vs {want} ({ulps} ulp)");
            }
        }
        assert!(exp_nonpositive::<false>(f32::NAN).is_nan());
        assert!(exp_nonpositive::<true>(-1e30) < 1e-37);
    }
}
