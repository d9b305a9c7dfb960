//! Scalars that are one contact (`f64`) or four contacts side by side
//! (`F64x4`, crate-private), so that a contact law is written once and
//! evaluated either way.
//!
//! Every operation of `F64x4` is the IEEE operation of `f64` applied to each
//! lane (add, subtract, multiply, divide and square root are correctly
//! rounded in AVX as in scalar code, and nothing is fused), in the same order
//! as the scalar code ([`V3`] repeats glam's formulas term for term), so four
//! contacts evaluated together give exactly the bits of four scalar
//! evaluations. Where a scalar law branches, the lanes compute both sides and
//! [`Real::select`] one.

use glam::DVec3;
use std::ops::{Add, Div, Mul, Neg, Sub};

/// A floating-point value of one or several lanes.
pub trait Real:
    Copy
    + Add<Output = Self>
    + Sub<Output = Self>
    + Mul<Output = Self>
    + Div<Output = Self>
    + Neg<Output = Self>
{
    /// Lane-wise condition.
    type Mask: Copy;
    /// Every lane `x`.
    fn splat(x: f64) -> Self;
    /// Square root, lane by lane.
    fn sqrt(self) -> Self;
    /// `f64::max`, lane by lane.
    fn max(self, other: Self) -> Self;
    /// `self > other`, lane by lane.
    fn gt(self, other: Self) -> Self::Mask;
    /// `a` where `m` holds, `b` elsewhere.
    fn select(m: Self::Mask, a: Self, b: Self) -> Self;
    /// True when `m` holds in some lane.
    fn any(m: Self::Mask) -> bool;
}

impl Real for f64 {
    type Mask = bool;
    #[inline(always)]
    fn splat(x: f64) -> Self {
        x
    }
    #[inline(always)]
    fn sqrt(self) -> Self {
        f64::sqrt(self)
    }
    #[inline(always)]
    fn max(self, other: Self) -> Self {
        f64::max(self, other)
    }
    #[inline(always)]
    fn gt(self, other: Self) -> bool {
        self > other
    }
    #[inline(always)]
    fn select(m: bool, a: Self, b: Self) -> Self {
        if m {
            a
        } else {
            b
        }
    }
    #[inline(always)]
    fn any(m: bool) -> bool {
        m
    }
}

/// Four f64 aligned to 32 bytes, so that they come in one load from one
/// cache line: a vector and a scalar, such as a sphere's centre and radius.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
#[repr(C, align(32))]
pub struct Row4(pub [f64; 4]);

impl Row4 {
    /// (v.x, v.y, v.z, w).
    #[inline(always)]
    pub fn new(v: DVec3, w: f64) -> Self {
        Row4([v.x, v.y, v.z, w])
    }
}

/// Four f64 lanes in one 256-bit AVX register. Crate-private: only code
/// compiled with AVX enabled (a `#[target_feature(enable = "avx2")]`
/// function, called after a run-time check) may create one, because its
/// operations are AVX intrinsics, inlined there.
#[cfg(target_arch = "x86_64")]
#[derive(Clone, Copy, Debug)]
pub(crate) struct F64x4(pub(crate) core::arch::x86_64::__m256d);

#[cfg(target_arch = "x86_64")]
mod avx {
    use super::{F64x4, Real, Row4};
    use core::arch::x86_64::*;
    use std::ops::{Add, Div, Mul, Neg, Sub};

    impl F64x4 {
        /// Lane `l` is `x[l]`.
        #[inline(always)]
        pub(crate) fn from_array(x: [f64; 4]) -> Self {
            // SAFETY (all intrinsics of this module): F64x4 exists only in code
            // compiled for AVX, after a run-time check.
            F64x4(unsafe { _mm256_setr_pd(x[0], x[1], x[2], x[3]) })
        }
        /// The four lanes.
        #[inline(always)]
        pub(crate) fn to_array(self) -> [f64; 4] {
            let mut out = [0.0; 4];
            unsafe { _mm256_storeu_pd(out.as_mut_ptr(), self.0) };
            out
        }
        /// Lane l is `b.0[l]`.
        #[inline(always)]
        pub(crate) fn load(b: &Row4) -> Self {
            // Aligned: a Row4 is 32-byte aligned.
            F64x4(unsafe { _mm256_load_pd(b.0.as_ptr()) })
        }
        /// Lanes 0–2 of `self` and lane 3 of `o`.
        #[inline(always)]
        pub(crate) fn with_last_of(self, o: Self) -> Self {
            F64x4(unsafe { _mm256_blend_pd::<0b1000>(self.0, o.0) })
        }
        /// Rows to columns: lane l of the c-th result is lane c of `r[l]`.
        #[inline(always)]
        pub(crate) fn transpose(r: [Self; 4]) -> [Self; 4] {
            unsafe {
                let t0 = _mm256_unpacklo_pd(r[0].0, r[1].0); // r0[0] r1[0] r0[2] r1[2]
                let t1 = _mm256_unpackhi_pd(r[0].0, r[1].0); // r0[1] r1[1] r0[3] r1[3]
                let t2 = _mm256_unpacklo_pd(r[2].0, r[3].0);
                let t3 = _mm256_unpackhi_pd(r[2].0, r[3].0);
                [
                    F64x4(_mm256_permute2f128_pd::<0x20>(t0, t2)),
                    F64x4(_mm256_permute2f128_pd::<0x20>(t1, t3)),
                    F64x4(_mm256_permute2f128_pd::<0x31>(t0, t2)),
                    F64x4(_mm256_permute2f128_pd::<0x31>(t1, t3)),
                ]
            }
        }
        /// Bit l set where lane l of `m` holds.
        #[inline(always)]
        pub(crate) fn bits(m: __m256d) -> u32 {
            unsafe { _mm256_movemask_pd(m) as u32 }
        }
        /// Writes the lanes whose bit is set in `bits` (< 16), in lane order,
        /// to the start of `dst`; the rest of `dst[..4]` receives other lanes.
        #[inline(always)]
        pub(crate) fn store_selected(self, bits: u32, dst: &mut [f64]) {
            let dst = &mut dst[..4];
            unsafe {
                // Each f64 lane is two 32-bit halves: permute the halves.
                let idx = _mm256_loadu_si256(LEFT_PACK[bits as usize & 15].as_ptr().cast());
                let packed = _mm256_permutevar8x32_ps(_mm256_castpd_ps(self.0), idx);
                _mm256_storeu_ps(dst.as_mut_ptr().cast(), packed);
            }
        }
    }

    /// For each 4-bit mask, the 32-bit halves that move the selected lanes
    /// to the front, in order.
    static LEFT_PACK: [[u32; 8]; 16] = left_pack();

    const fn left_pack() -> [[u32; 8]; 16] {
        let mut t = [[0u32; 8]; 16];
        let mut m = 0;
        while m < 16 {
            let (mut lane, mut n) = (0, 0);
            while lane < 4 {
                if m & (1 << lane) != 0 {
                    t[m][2 * n] = 2 * lane as u32;
                    t[m][2 * n + 1] = 2 * lane as u32 + 1;
                    n += 1;
                }
                lane += 1;
            }
            m += 1;
        }
        t
    }

    macro_rules! lane_binary {
        ($tr:ident, $f:ident, $intr:ident) => {
            impl $tr for F64x4 {
                type Output = Self;
                #[inline(always)]
                fn $f(self, o: Self) -> Self {
                    F64x4(unsafe { $intr(self.0, o.0) })
                }
            }
        };
    }
    lane_binary!(Add, add, _mm256_add_pd);
    lane_binary!(Sub, sub, _mm256_sub_pd);
    lane_binary!(Mul, mul, _mm256_mul_pd);
    lane_binary!(Div, div, _mm256_div_pd);

    impl Neg for F64x4 {
        type Output = Self;
        #[inline(always)]
        fn neg(self) -> Self {
            // Flip the sign bit, as f64's negation does.
            F64x4(unsafe { _mm256_xor_pd(self.0, _mm256_set1_pd(-0.0)) })
        }
    }

    impl Real for F64x4 {
        type Mask = __m256d;
        #[inline(always)]
        fn splat(x: f64) -> Self {
            F64x4(unsafe { _mm256_set1_pd(x) })
        }
        #[inline(always)]
        fn sqrt(self) -> Self {
            F64x4(unsafe { _mm256_sqrt_pd(self.0) })
        }
        #[inline(always)]
        fn max(self, o: Self) -> Self {
            // f64::max: the larger, and the other operand where one is NaN
            // (vmaxpd returns its second operand when either is NaN).
            unsafe {
                let m = _mm256_max_pd(self.0, o.0);
                let nan = _mm256_cmp_pd::<_CMP_UNORD_Q>(o.0, o.0);
                F64x4(_mm256_blendv_pd(m, self.0, nan))
            }
        }
        #[inline(always)]
        fn gt(self, o: Self) -> __m256d {
            unsafe { _mm256_cmp_pd::<_CMP_GT_OQ>(self.0, o.0) }
        }
        #[inline(always)]
        fn select(m: __m256d, a: Self, b: Self) -> Self {
            F64x4(unsafe { _mm256_blendv_pd(b.0, a.0, m) })
        }
        #[inline(always)]
        fn any(m: __m256d) -> bool {
            unsafe { _mm256_movemask_pd(m) != 0 }
        }
    }
}

/// A 3-vector of [`Real`]s; `V3<f64>` is a `DVec3` and computes as glam does.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct V3<S> {
    /// x component.
    pub x: S,
    /// y component.
    pub y: S,
    /// z component.
    pub z: S,
}

impl<S: Real> V3<S> {
    /// Scalar product, summed x, y, z as glam does.
    #[inline(always)]
    pub fn dot(self, o: Self) -> S {
        (self.x * o.x) + (self.y * o.y) + (self.z * o.z)
    }
    /// |v|².
    #[inline(always)]
    pub fn length_squared(self) -> S {
        self.dot(self)
    }
    /// Vector product (glam's term order).
    #[inline(always)]
    pub fn cross(self, o: Self) -> Self {
        V3 {
            x: self.y * o.z - o.y * self.z,
            y: self.z * o.x - o.z * self.x,
            z: self.x * o.y - o.x * self.y,
        }
    }
    /// Every component times `s`.
    #[inline(always)]
    pub fn scale(self, s: S) -> Self {
        V3 {
            x: s * self.x,
            y: s * self.y,
            z: s * self.z,
        }
    }
    /// Every component divided by `s`.
    #[inline(always)]
    pub fn div_by(self, s: S) -> Self {
        V3 {
            x: self.x / s,
            y: self.y / s,
            z: self.z / s,
        }
    }
    /// `a` where `m` holds, `b` elsewhere.
    #[inline(always)]
    pub fn select(m: S::Mask, a: Self, b: Self) -> Self {
        V3 {
            x: S::select(m, a.x, b.x),
            y: S::select(m, a.y, b.y),
            z: S::select(m, a.z, b.z),
        }
    }
}

macro_rules! v3_binary {
    ($tr:ident, $f:ident, $op:tt) => {
        impl<S: Real> $tr for V3<S> {
            type Output = Self;
            #[inline(always)]
            fn $f(self, o: Self) -> Self {
                V3 { x: self.x $op o.x, y: self.y $op o.y, z: self.z $op o.z }
            }
        }
    };
}
v3_binary!(Add, add, +);
v3_binary!(Sub, sub, -);

impl<S: Real> Neg for V3<S> {
    type Output = Self;
    #[inline(always)]
    fn neg(self) -> Self {
        V3 {
            x: -self.x,
            y: -self.y,
            z: -self.z,
        }
    }
}

impl From<DVec3> for V3<f64> {
    #[inline(always)]
    fn from(v: DVec3) -> Self {
        V3 {
            x: v.x,
            y: v.y,
            z: v.z,
        }
    }
}

impl From<V3<f64>> for DVec3 {
    #[inline(always)]
    fn from(v: V3<f64>) -> Self {
        DVec3::new(v.x, v.y, v.z)
    }
}

#[cfg(target_arch = "x86_64")]
impl V3<F64x4> {
    /// Lane `l` is `v[l]`.
    #[inline(always)]
    pub(crate) fn gather(v: [DVec3; 4]) -> Self {
        V3 {
            x: F64x4::from_array([v[0].x, v[1].x, v[2].x, v[3].x]),
            y: F64x4::from_array([v[0].y, v[1].y, v[2].y, v[3].y]),
            z: F64x4::from_array([v[0].z, v[1].z, v[2].z, v[3].z]),
        }
    }
    /// The four lanes as `DVec3`s.
    #[inline(always)]
    pub(crate) fn lanes(&self) -> [DVec3; 4] {
        let (x, y, z) = (self.x.to_array(), self.y.to_array(), self.z.to_array());
        [
            DVec3::new(x[0], y[0], z[0]),
            DVec3::new(x[1], y[1], z[1]),
            DVec3::new(x[2], y[2], z[2]),
            DVec3::new(x[3], y[3], z[3]),
        ]
    }
}
