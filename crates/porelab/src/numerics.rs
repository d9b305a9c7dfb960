//! Numerics shared by the solvers: the layout of 3D grids and deterministic
//! parallel sums.
//!
//! Grids store x fastest, then y, then z: cell (i, j, k) of an n₀ × n₁ × n₂
//! grid has the linear index i + n₀ (j + n₁ k). Sums over many terms are split
//! into fixed chunks in index order, each summed sequentially, and the partial
//! sums added in sequence, so that the result is the same for any number of
//! threads.

use rayon::prelude::*;

/// Linear index of cell `c` of a grid of `n` cells.
#[inline]
pub fn linear_index(n: [usize; 3], c: [usize; 3]) -> usize {
    c[0] + n[0] * (c[1] + n[1] * c[2])
}

/// Coordinates of the cell with linear index `m`.
#[inline]
pub fn coords(n: [usize; 3], m: usize) -> [usize; 3] {
    [m % n[0], (m / n[0]) % n[1], m / (n[0] * n[1])]
}

/// Terms per chunk of [`chunked_sum`].
pub const SUM_CHUNK: usize = 4096;

/// Σ_m f(m) for m < len, K sums at once, in chunks of [`SUM_CHUNK`] terms:
/// the same bits for any thread count.
pub fn chunked_sum<const K: usize>(len: usize, f: impl Fn(usize) -> [f64; K] + Sync) -> [f64; K] {
    chunked_sum_by(len, SUM_CHUNK, f)
}

/// [`chunked_sum`] with chunks of `chunk` terms.
pub fn chunked_sum_by<const K: usize>(
    len: usize,
    chunk: usize,
    f: impl Fn(usize) -> [f64; K] + Sync,
) -> [f64; K] {
    let parts: Vec<[f64; K]> = (0..len.div_ceil(chunk))
        .into_par_iter()
        .map(|c| {
            let mut s = [0.0; K];
            for m in c * chunk..((c + 1) * chunk).min(len) {
                let v = f(m);
                for k in 0..K {
                    s[k] += v[k];
                }
            }
            s
        })
        .collect();
    let mut s = [0.0; K];
    for p in parts {
        for k in 0..K {
            s[k] += p[k];
        }
    }
    s
}

/// Σ_m term(m) for m < len in eight interleaved partial sums (two AVX2
/// vectors: the adds need not wait on each other), combined in a fixed
/// order: the same bits wherever the run is summed.
#[inline(always)]
fn lane_sum(len: usize, term: impl Fn(usize) -> f64) -> f64 {
    const LANES: usize = 8;
    let full = len - len % LANES;
    let mut acc = [0.0f64; LANES];
    for c in (0..full).step_by(LANES) {
        for (l, acc) in acc.iter_mut().enumerate() {
            *acc += term(c + l);
        }
    }
    let mut s = ((acc[0] + acc[4]) + (acc[1] + acc[5])) + ((acc[2] + acc[6]) + (acc[3] + acc[7]));
    for m in full..len {
        s += term(m);
    }
    s
}

/// Σ a_m b_m over a run ([`lane_sum`]'s order).
#[inline]
pub fn dot_run<T: Stored>(a: &[T], b: &[T]) -> f64 {
    assert_eq!(a.len(), b.len(), "runs of one length");
    lane_sum(a.len(), |m| a[m].get() * b[m].get())
}

/// Σ a_m over a run ([`lane_sum`]'s order).
#[inline]
pub fn sum_run<T: Stored>(a: &[T]) -> f64 {
    lane_sum(a.len(), |m| a[m].get())
}

/// `x` for a message: at most 10 significant digits, no trailing zeros, so
/// that a unit conversion does not show its rounding (0.3 m in mm is 300, not
/// 300.00000000000006).
pub fn display(x: f64) -> String {
    if !x.is_finite() || x == 0.0 {
        return format!("{x}");
    }
    let digits = (10 - x.abs().log10().ceil() as i32).clamp(0, 24) as usize;
    let s = format!("{x:.digits$}");
    if s.contains('.') {
        s.trim_end_matches('0').trim_end_matches('.').to_string()
    } else {
        s
    }
}

/// For each key of `new` (sorted), the index of the same key in `old`
/// (sorted), or None: how a rebuilt neighbour list finds the history of the
/// pairs that persist (sphere pairs of the DEM, platelet pairs with their
/// periodic image in the clay assembly).
pub fn match_sorted<K: Ord>(old: &[K], new: &[K]) -> Vec<Option<u32>> {
    let mut k = 0;
    new.iter()
        .map(|p| {
            while k < old.len() && old[k] < *p {
                k += 1;
            }
            (k < old.len() && old[k] == *p).then_some(k as u32)
        })
        .collect()
}

/// A duration for people: seconds, minutes or hours.
pub fn human_time(s: f64) -> String {
    if s < 120.0 {
        format!("{s:.0} s")
    } else if s < 7200.0 {
        format!("{:.0} min", s / 60.0)
    } else {
        format!("{:.1} h", s / 3600.0)
    }
}

/// A memory size for people, to three significant figures: MB, GB or TB.
pub fn human_bytes(b: f64) -> String {
    let (v, unit) = if b < 1e9 {
        (b / 1e6, "MB")
    } else if b < 1e12 {
        (b / 1e9, "GB")
    } else {
        (b / 1e12, "TB")
    };
    let digits = if v >= 100.0 {
        0
    } else if v >= 10.0 {
        1
    } else {
        2
    };
    format!("{v:.digits$} {unit}")
}

/// An element of a stored work vector: f64, or f32 where memory matters more
/// than the last digits. Arithmetic is f64 unless a kernel says otherwise: a
/// value is widened when read and rounded once when written, so f64 storage
/// is the plain f64 computation, bit for bit. A kernel that may compute in
/// the stored precision (the multigrid smoother of an f32 hierarchy, a
/// preconditioner) uses the type's own operators.
pub trait Stored:
    Copy
    + Default
    + Send
    + Sync
    + 'static
    + std::ops::Add<Output = Self>
    + std::ops::Sub<Output = Self>
    + std::ops::Mul<Output = Self>
    + std::ops::Div<Output = Self>
{
    /// The value, widened to f64.
    fn get(self) -> f64;
    /// `x`, rounded to the stored precision.
    fn put(x: f64) -> Self;
}

impl Stored for f64 {
    #[inline(always)]
    fn get(self) -> f64 {
        self
    }
    #[inline(always)]
    fn put(x: f64) -> Self {
        x
    }
}

impl Stored for f32 {
    #[inline(always)]
    fn get(self) -> f64 {
        self as f64
    }
    #[inline(always)]
    fn put(x: f64) -> Self {
        x as f32
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Sizes and durations print to three figures in the unit that fits.
    #[test]
    fn sizes_and_durations_for_people() {
        assert_eq!(human_bytes(2.9e8), "290 MB");
        assert_eq!(human_bytes(1.7e10), "17.0 GB");
        assert_eq!(human_bytes(1.849351e14), "185 TB");
        assert_eq!(human_time(90.0), "90 s");
        assert_eq!(human_time(1440.0), "24 min");
    }

    /// The eight-lane run sums equal the plain sums to rounding (exactly
    /// where every term and partial sum is an integer below 2⁵³), for runs
    /// shorter than, equal to and longer than the lanes, in f64 and f32.
    #[test]
    fn lane_sums_are_the_sums() {
        for len in [0, 1, 7, 8, 9, 63, 1000] {
            let a: Vec<f64> = (0..len).map(|m| (m % 17) as f64 - 8.0).collect();
            let b: Vec<f64> = (0..len).map(|m| (m % 5) as f64).collect();
            let dot: f64 = a.iter().zip(&b).map(|(x, y)| x * y).sum();
            assert_eq!(dot_run(&a, &b), dot, "len {len}");
            assert_eq!(sum_run(&a), a.iter().sum::<f64>(), "len {len}");
            let a32: Vec<f32> = a.iter().map(|&x| x as f32).collect();
            let b32: Vec<f32> = b.iter().map(|&x| x as f32).collect();
            assert_eq!(dot_run(&a32, &b32), dot, "len {len}, f32");
            let frac: Vec<f64> = (0..len).map(|m| 1.0 / (m as f64 + 1.0)).collect();
            let plain: f64 = frac.iter().sum();
            assert!(
                (sum_run(&frac) - plain).abs() <= 1e-14 * plain.max(1.0),
                "len {len}"
            );
        }
    }

    /// Index and coordinates are inverse; the chunked sum equals the
    /// sequential chunk-by-chunk sum bit for bit on 1 and 2 threads.
    #[test]
    fn layout_and_deterministic_sums() {
        let n = [3, 4, 5];
        for m in 0..60 {
            assert_eq!(linear_index(n, coords(n, m)), m);
        }
        let f = |m: usize| [1.0 / (m as f64 + 1.0), (m as f64).sqrt()];
        let one = rayon::ThreadPoolBuilder::new()
            .num_threads(1)
            .build()
            .unwrap();
        let a = one.install(|| chunked_sum(100_003, f));
        let b = chunked_sum(100_003, f);
        assert_eq!(a[0].to_bits(), b[0].to_bits());
        assert_eq!(a[1].to_bits(), b[1].to_bits());
        assert_eq!(display(0.3 / 1e-3), "300");
        assert_eq!(display(1.6e-3), "0.0016");
        assert_eq!(display(-2.5e-12), "-0.0000000000025");
        assert_eq!(display(123456.789), "123456.789");
        let m = match_sorted(&[(0, 1), (0, 3), (2, 5)], &[(0, 0), (0, 3), (2, 5), (4, 4)]);
        assert_eq!(m, vec![None, Some(1), Some(2), None]);
    }
}
