//! Element-wise activations, scalar and in place. `tanh` and `sigmoid` are
//! built on a branch-free `exp` (Cody-Waite reduction and the Cephes
//! polynomial) instead of libm, so loops over them vectorize (eight lanes
//! wide in the in-place forms where the CPU has AVX2); they stay
//! within 3e-7 of the exact functions, well inside what float32 networks
//! trained with TensorFlow's own approximations can tell apart.

/// `e^x` to within about 2 ulp, for `x` in `[-87, 88]`; outside it saturates
/// at `e^-87 ≈ 1.6e-38` and `e^88 ≈ 1.7e38`. NaN stays NaN.
#[inline(always)]
fn exp(x: f32) -> f32 {
    const LN2_HI: f32 = 0.693_359_4;
    const LN2_LO: f32 = -2.121_944_4e-4;
    // Adding 1.5·2^23 rounds a float of magnitude below 2^22 to an integer,
    // left readable in the low mantissa bits.
    const ROUND: f32 = 12_582_912.0;
    let x = x.clamp(-87.0, 88.0);
    let shifted = x * std::f32::consts::LOG2_E + ROUND;
    let n = shifted - ROUND;
    let r = x - n * LN2_HI - n * LN2_LO;
    let p = ((((1.987_569_1e-4 * r + 1.398_199_9e-3) * r + 8.333_452e-3) * r + 4.166_579_6e-2) * r + 1.666_666_5e-1)
        * r
        + 0.5;
    let exponent = (shifted.to_bits() as i32 - ROUND.to_bits() as i32 + 127) << 23;
    (p * r * r + r + 1.0) * f32::from_bits(exponent as u32)
}

/// The logistic function `1 / (1 + e^-x)`, within 3e-7.
#[inline(always)]
pub fn sigmoid(x: f32) -> f32 {
    1.0 / (1.0 + exp(-x))
}

/// The hyperbolic tangent as `1 - 2 / (e^2x + 1)`, within 3e-7.
#[inline(always)]
pub fn tanh(x: f32) -> f32 {
    1.0 - 2.0 / (exp(2.0 * x) + 1.0)
}

/// Replaces every element with its [`tanh`].
pub fn tanh_inplace(xs: &mut [f32]) {
    map_inplace(xs, tanh);
}

/// Replaces every element with `max(x, 0)`.
pub fn relu_inplace(xs: &mut [f32]) {
    for x in xs {
        *x = x.max(0.0);
    }
}

/// Replaces every element with its [`sigmoid`].
pub fn sigmoid_inplace(xs: &mut [f32]) {
    map_inplace(xs, sigmoid);
}

/// Replaces every `x` with `f(x)`, eight lanes at a time where the CPU has
/// AVX2. No path fuses multiply-adds, so all give the same bits.
#[inline(always)]
fn map_inplace(xs: &mut [f32], f: impl Fn(f32) -> f32) {
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") {
        // SAFETY: the CPU has the feature `map_inplace_avx2` is compiled for.
        return unsafe { map_inplace_avx2(xs, f) };
    }
    map_inplace_body(xs, f);
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn map_inplace_avx2(xs: &mut [f32], f: impl Fn(f32) -> f32) {
    map_inplace_body(xs, f);
}

#[inline(always)]
fn map_inplace_body(xs: &mut [f32], f: impl Fn(f32) -> f32) {
    for x in xs {
        *x = f(*x);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Two million evenly spaced points of [-100, 100], and values around zero.
    fn grid() -> impl Iterator<Item = f32> {
        let steps = 2_000_000;
        (0..=steps).map(move |i| -100.0 + 200.0 * i as f32 / steps as f32).chain([0.0, -0.0, 1e-30, -1e-30])
    }

    #[test]
    fn exp_is_within_two_ulp() {
        for x in grid().filter(|x| (-87.0..=88.0).contains(x)) {
            let want = f64::from(x).exp();
            let rel = (f64::from(exp(x)) - want).abs() / want;
            assert!(rel < 2.5e-7, "exp({x}) = {} vs {want}: relative error {rel}", exp(x));
        }
        assert_eq!(exp(-1000.0), exp(-87.0));
        assert_eq!(exp(f32::INFINITY), exp(88.0));
        assert!(exp(f32::NAN).is_nan());
    }

    #[test]
    fn tanh_and_sigmoid_are_within_3e_7() {
        for x in grid() {
            let x64 = f64::from(x);
            let t = tanh(x);
            assert!((f64::from(t) - x64.tanh()).abs() < 3e-7, "tanh({x}) = {t}");
            let s = sigmoid(x);
            assert!((f64::from(s) - 1.0 / (1.0 + (-x64).exp())).abs() < 3e-7, "sigmoid({x}) = {s}");
        }
        assert_eq!((tanh(f32::INFINITY), tanh(f32::NEG_INFINITY)), (1.0, -1.0));
        assert_eq!((sigmoid(f32::INFINITY), sigmoid(0.0)), (1.0, 0.5));
        assert!(sigmoid(f32::NEG_INFINITY) < 1e-37);
        assert!(tanh(f32::NAN).is_nan() && sigmoid(f32::NAN).is_nan());
    }

    #[test]
    fn in_place_forms_apply_the_scalar_functions() {
        // Long enough for the vectorized body, odd for a remainder.
        let xs: Vec<f32> = (0..1037).map(|i| (i as f32 - 518.0) / 37.0).chain([f32::NAN, f32::INFINITY]).collect();
        let (mut t, mut r, mut s) = (xs.clone(), xs.clone(), xs.clone());
        tanh_inplace(&mut t);
        relu_inplace(&mut r);
        sigmoid_inplace(&mut s);
        for (i, &x) in xs.iter().enumerate() {
            let want = [tanh(x), x.max(0.0), sigmoid(x)];
            for (got, want) in [t[i], r[i], s[i]].into_iter().zip(want) {
                assert_eq!(got.to_bits(), want.to_bits(), "at {x}");
            }
        }
    }
}
