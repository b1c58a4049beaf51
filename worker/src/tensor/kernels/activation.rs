//! exp, sigmoid and tanh for the GRU gates (Section IV-D's GRU-CG / GRU-HG), branch-free so a loop of them vectorises.
//! Accuracy about 1e-7, checked against libm.

/// `a b + c`, fused (one rounding, one instruction) when `FMA`: only for code compiled
/// with the `fma` target feature, where `f32::mul_add` is an instruction and not a
/// libm call.
#[inline(always)]
fn mul_add<const FMA: bool>(a: f32, b: f32, c: f32) -> f32 {
    if FMA { a.mul_add(b, c) } else { a * b + c }
}

/// e^x to about 1e-7 relative error (Cephes' `expf`: x = n ln 2 + r, a degree-6
/// polynomial in r, 2^n from the exponent bits), written branch-free so a loop of
/// it vectorises; x is clamped to [-87, 88], so e^x stays a normal, finite f32.
#[inline(always)]
pub fn exp<const FMA: bool>(x: f32) -> f32 {
    let x = x.clamp(-87.0, 88.0);
    let n = mul_add::<FMA>(x, std::f32::consts::LOG2_E, 0.5).floor();
    let r = mul_add::<FMA>(n, 2.121_944_4e-4, mul_add::<FMA>(n, -0.693_359_4, x));
    let p = mul_add::<FMA>(1.987_569_1e-4, r, 1.398_199_9e-3);
    let p = mul_add::<FMA>(p, r, 8.333_452e-3);
    let p = mul_add::<FMA>(p, r, 4.166_579_6e-2);
    let p = mul_add::<FMA>(p, r, 1.666_666_5e-1);
    let p = mul_add::<FMA>(p, r, 0.5);
    let e = mul_add::<FMA>(p, r * r, r) + 1.0;
    // 2^n: n + 127 lands in the low mantissa bits of n + (127 + 2^23), and shifting
    // those into the exponent field builds the power exactly (an `as` cast would
    // saturate lane by lane and keep the loop from vectorising).
    let biased = (n + (127.0 + 8_388_608.0)).to_bits();
    e * f32::from_bits(biased << 23)
}

/// The logistic function 1 / (1 + e^-x).
#[inline(always)]
pub fn sigmoid<const FMA: bool>(x: f32) -> f32 {
    1.0 / (1.0 + exp::<FMA>(-x))
}

/// tanh x = 1 - 2 / (e^2x + 1) (absolute error about 1e-7).
#[inline(always)]
pub fn tanh<const FMA: bool>(x: f32) -> f32 {
    1.0 - 2.0 / (exp::<FMA>(2.0 * x) + 1.0)
}

/// A loop body compiled for the widest vector unit this CPU has: [`vectorised`]
/// inlines `run` into copies built with AVX-512 or AVX2 + FMA and picks one at run
/// time, so plain loops over slices vectorise; `FMA` says whether `mul_add` fuses.
pub trait Kernel {
    /// Runs the loop (mark it `#[inline(always)]` so it inlines into the copies).
    fn run<const FMA: bool>(self);
}

/// Runs `kernel` on AVX-512, AVX2 + FMA, or portable code, whichever this CPU has.
pub fn vectorised<K: Kernel>(kernel: K) {
    #[cfg(target_arch = "x86_64")]
    {
        if std::arch::is_x86_feature_detected!("avx512f") {
            // SAFETY: this CPU has AVX-512F (checked on the line above).
            return unsafe { run_avx512(kernel) };
        }
        if std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("fma") {
            // SAFETY: this CPU has AVX2 and FMA (checked on the line above).
            return unsafe { run_avx2(kernel) };
        }
    }
    kernel.run::<false>()
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f,fma")]
fn run_avx512<K: Kernel>(kernel: K) {
    kernel.run::<true>()
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
fn run_avx2<K: Kernel>(kernel: K) {
    kernel.run::<true>()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_activations_match_libm() {
        check::<false>();
        check::<true>();
    }

    fn check<const FMA: bool>() {
        let mut worst = (0.0f32, 0.0f32, 0.0f32);
        for step in -4000..=4000 {
            let x = step as f32 * 0.025; // -100 ..= 100
            let relative = |got: f32, want: f32| (got - want).abs() / want.abs().max(f32::MIN_POSITIVE);
            if (-87.0..=88.0).contains(&x) {
                worst.0 = worst.0.max(relative(exp::<FMA>(x), x.exp()));
            }
            worst.1 = worst.1.max((sigmoid::<FMA>(x) - 1.0 / (1.0 + (-x).exp())).abs());
            worst.2 = worst.2.max((tanh::<FMA>(x) - x.tanh()).abs());
        }
        assert!(worst.0 < 3e-7 && worst.1 < 1e-7 && worst.2 < 3e-7, "fma {FMA}: exp, sigmoid, tanh errors {worst:?}");
        assert!(exp::<FMA>(f32::NAN).is_nan() && sigmoid::<FMA>(f32::NAN).is_nan() && tanh::<FMA>(f32::NAN).is_nan());
        assert_eq!((sigmoid::<FMA>(1e30), tanh::<FMA>(1e30), tanh::<FMA>(-1e30)), (1.0, 1.0, -1.0));
        assert!((0.0..1e-37).contains(&sigmoid::<FMA>(-1e30)));
    }
}
