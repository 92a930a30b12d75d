//! The matrix kernels everything else is built on: `y += x·w` for row-major
//! float32 matrices, and the two transposed products backpropagation needs,
//! `c += aᵀ·b` and `c += a·bᵀ`. For `y += x·w`, fewer than
//! [`SGEMM_MIN_ROWS`] rows take a path that neither packs nor allocates,
//! walks `w` eight rows at a time and skips zero entries of `x`, two rows of
//! `x` at a time where both have no zero among those eight (each load of `w`
//! then serves both; a row's sums are the same either way, term by term in
//! input order); more rows, and both transposed products, go to
//! `matrixmultiply::sgemm`, whose packing pays off there and whose strides
//! read a transpose in place — except for a single output column (a value
//! head), where packing for it left `sgemm` at 1.4-2.4 G multiply-adds/s:
//! `y += x·w` is then a dot product per row, and `c += aᵀ·b` the one-row
//! path with `b` as the row.

/// Row count from which [`matmul_acc`] hands the product to `sgemm`.
pub const SGEMM_MIN_ROWS: usize = 8;

#[cfg(test)]
thread_local! {
    /// Multiply-adds of every product this thread has run (tests count a
    /// network's work with it).
    pub(crate) static MULTIPLY_ADDS: std::cell::Cell<usize> = const { std::cell::Cell::new(0) };
}

/// Counts an `[m, k]·[k, n]` product in tests; nothing otherwise.
#[inline(always)]
fn count(m: usize, k: usize, n: usize) {
    #[cfg(test)]
    MULTIPLY_ADDS.with(|c| c.set(c.get() + m * k * n));
    #[cfg(not(test))]
    let _ = (m, k, n);
}

/// Adds `x·w` to `y`, where `x` is `[m, k]`, `w` is `[k, n]` and `y` is
/// `[m, n]`, all row-major with `m = x.len() / k`.
///
/// On the small-batch path a zero in `x` contributes nothing even where the
/// matching row of `w` holds an infinity or NaN.
///
/// # Panics
/// If `k` or `n` is zero, or the slice lengths do not fit those shapes.
pub fn matmul_acc(x: &[f32], w: &[f32], y: &mut [f32], k: usize, n: usize) {
    assert!(k > 0 && n > 0, "matmul_acc: zero inner ({k}) or output ({n}) size");
    assert_eq!(w.len(), k * n, "matmul_acc: w is not {k}x{n}");
    let m = x.len() / k;
    assert_eq!(x.len(), m * k, "matmul_acc: x length {} is not a multiple of {k}", x.len());
    assert_eq!(y.len(), m * n, "matmul_acc: y length {} is not {m}x{n}", y.len());
    count(m, k, n);
    if m < SGEMM_MIN_ROWS {
        small_rows(x, w, y, k, n);
    } else if n == 1 {
        row_dots(x, w, y);
    } else {
        sgemm(Mat::row_major(x, m, k), Mat::row_major(w, k, n), y, Out::Add);
    }
}

/// The machine's multiply-add rate on `threads` threads (per second, all
/// threads together): each thread multiplies its own 512 × 512 matrices
/// through [`matmul_acc`] (so `sgemm`) for about `seconds`; the best of
/// three rounds counts. What the backpropagation's rate is measured against.
pub fn multiply_add_rate(threads: usize, seconds: f64) -> f64 {
    const N: usize = 512;
    let (x, w) = (vec![0.5f32; N * N], vec![0.25f32; N * N]);
    let round = || {
        let start = std::time::Instant::now();
        let products: usize = std::thread::scope(|s| {
            let workers: Vec<_> = (0..threads.max(1))
                .map(|_| {
                    s.spawn(|| {
                        let mut y = vec![0.0f32; N * N];
                        let mut n = 0;
                        while n == 0 || start.elapsed().as_secs_f64() < seconds / 3.0 {
                            matmul_acc(&x, &w, &mut y, N, N);
                            n += 1;
                        }
                        std::hint::black_box(&y);
                        n
                    })
                })
                .collect();
            workers.into_iter().map(|t| t.join().expect("a multiplying thread")).sum()
        });
        (products * N * N * N) as f64 / start.elapsed().as_secs_f64()
    };
    (0..3).map(|_| round()).fold(0.0, f64::max)
}

/// Adds `aᵀ·b` to `c`, where `a` is `[k, m]`, `b` is `[k, n]` and `c` is
/// `[m, n]`, all row-major with `k = a.len() / m`. With a layer's input
/// batch as `a` and its output gradient as `b`, this accumulates the weight
/// gradient.
///
/// # Panics
/// If `m` or `n` is zero, or the slice lengths do not fit those shapes.
pub fn matmul_tn_acc(a: &[f32], b: &[f32], c: &mut [f32], m: usize, n: usize) {
    matmul_tn_into(a, b, c, m, n, Out::Add);
}

/// [`matmul_tn_acc`] that adds to `c` or writes over it (whatever it held).
pub(crate) fn matmul_tn_into(a: &[f32], b: &[f32], c: &mut [f32], m: usize, n: usize, out: Out) {
    assert!(m > 0 && n > 0, "matmul_tn_acc: zero output size {m}x{n}");
    let k = a.len() / m;
    assert_eq!(a.len(), k * m, "matmul_tn_acc: a length {} is not a multiple of {m}", a.len());
    assert_eq!(b.len(), k * n, "matmul_tn_acc: b is not {k}x{n}");
    assert_eq!(c.len(), m * n, "matmul_tn_acc: c is not {m}x{n}");
    count(m, k, n);
    if n == 1 {
        // cᵀ += bᵀ·a: one row of k inputs through the [k, m] matrix a.
        if out == Out::Write {
            c.fill(0.0);
        }
        small_rows(b, a, c, k, m);
    } else {
        sgemm(Mat::transposed(a, m, k), Mat::row_major(b, k, n), c, out);
    }
}

/// Adds `a·bᵀ` to `c`, where `a` is `[m, k]`, `b` is `[n, k]` and `c` is
/// `[m, n]`, all row-major with `m = a.len() / k`. With a layer's output
/// gradient as `a` and its `[inputs, outputs]` weight as `b`, this
/// accumulates the input gradient.
///
/// # Panics
/// If `k` or `n` is zero, or the slice lengths do not fit those shapes.
pub fn matmul_nt_acc(a: &[f32], b: &[f32], c: &mut [f32], k: usize, n: usize) {
    matmul_nt_into(a, b, c, k, n, Out::Add);
}

/// [`matmul_nt_acc`] that adds to `c` or writes over it (whatever it held).
pub(crate) fn matmul_nt_into(a: &[f32], b: &[f32], c: &mut [f32], k: usize, n: usize, out: Out) {
    assert!(k > 0 && n > 0, "matmul_nt_acc: zero inner ({k}) or output ({n}) size");
    assert_eq!(b.len(), n * k, "matmul_nt_acc: b is not {n}x{k}");
    let m = a.len() / k;
    assert_eq!(a.len(), m * k, "matmul_nt_acc: a length {} is not a multiple of {k}", a.len());
    assert_eq!(c.len(), m * n, "matmul_nt_acc: c length {} is not {m}x{n}", c.len());
    count(m, k, n);
    sgemm(Mat::row_major(a, m, k), Mat::transposed(b, k, n), c, out);
}

/// What a product does with its output: adds to it, or writes over it
/// (`sgemm` then never reads it; the sums are the same, `0 + s = s`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) enum Out {
    Add,
    Write,
}

/// A read-only `[rows, cols]` view of a slice with arbitrary strides.
#[derive(Clone, Copy)]
struct Mat<'a> {
    data: &'a [f32],
    rows: usize,
    cols: usize,
    row_stride: usize,
    col_stride: usize,
}

impl<'a> Mat<'a> {
    /// `data` read as a row-major `[rows, cols]` matrix.
    fn row_major(data: &'a [f32], rows: usize, cols: usize) -> Self {
        Self { data, rows, cols, row_stride: cols, col_stride: 1 }
    }

    /// The transpose of `data` read as a row-major `[cols, rows]` matrix.
    fn transposed(data: &'a [f32], rows: usize, cols: usize) -> Self {
        Self { data, rows, cols, row_stride: 1, col_stride: rows }
    }

    /// Whether every element lies inside `data`.
    fn in_bounds(&self) -> bool {
        self.rows == 0
            || self.cols == 0
            || (self.rows - 1) * self.row_stride + (self.cols - 1) * self.col_stride < self.data.len()
    }
}

/// `c += a·b` (or `c = a·b`, as `out` says) with `c` row-major
/// `[a.rows, b.cols]`, through `sgemm`.
fn sgemm(a: Mat, b: Mat, c: &mut [f32], out: Out) {
    assert!(
        a.cols == b.rows && a.in_bounds() && b.in_bounds() && c.len() == a.rows * b.cols,
        "sgemm: shapes do not fit"
    );
    // SAFETY: the assertion keeps every strided read of `a` and `b` inside
    // their slices and makes `c` exactly the row-major `[a.rows, b.cols]`
    // output, which is a unique borrow and so aliases neither input.
    unsafe {
        matrixmultiply::sgemm(
            a.rows,
            a.cols,
            b.cols,
            1.0,
            a.data.as_ptr(),
            a.row_stride as isize,
            a.col_stride as isize,
            b.data.as_ptr(),
            b.row_stride as isize,
            b.col_stride as isize,
            if out == Out::Add { 1.0 } else { 0.0 },
            c.as_mut_ptr(),
            b.cols as isize,
            1,
        );
    }
}

fn small_rows(x: &[f32], w: &[f32], y: &mut [f32], k: usize, n: usize) {
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("fma") {
        // SAFETY: the CPU has the features `small_rows_avx2` is compiled for.
        return unsafe { small_rows_avx2(x, w, y, k, n) };
    }
    small_rows_body::<false>(x, w, y, k, n);
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
fn small_rows_avx2(x: &[f32], w: &[f32], y: &mut [f32], k: usize, n: usize) {
    small_rows_body::<true>(x, w, y, k, n);
}

/// `FMA` selects fused multiply-adds; it must only be true where the target
/// has them, since `mul_add` is a slow library call otherwise.
#[inline(always)]
fn small_rows_body<const FMA: bool>(x: &[f32], w: &[f32], y: &mut [f32], k: usize, n: usize) {
    let mut xs = x.chunks_exact(2 * k);
    let mut ys = y.chunks_exact_mut(2 * n);
    for (x2, y2) in (&mut xs).zip(&mut ys) {
        let (x0, x1) = x2.split_at(k);
        let (y0, y1) = y2.split_at_mut(n);
        two_rows::<FMA>([x0, x1], w, [y0, y1], n);
    }
    if !xs.remainder().is_empty() {
        one_row::<FMA>(xs.remainder(), w, ys.into_remainder(), n);
    }
}

/// `y += x·w` for one row `x`: its nonzero entries gathered [`BLOCK`] at a
/// time, so that each pass over `y` consumes `BLOCK` rows of `w`.
#[inline(always)]
fn one_row<const FMA: bool>(xr: &[f32], w: &[f32], yr: &mut [f32], n: usize) {
    let mut pending = Pending::default();
    for (i, &xi) in xr.iter().enumerate() {
        if xi != 0.0 {
            pending.push::<FMA>(i, xr, w, yr, n);
        }
    }
    pending.flush::<FMA>(xr, w, yr, n);
}

/// `y += x·w` for two rows: [`BLOCK`] inputs at a time, both rows in one
/// pass over `w` where neither row has a zero among them, each row's
/// nonzero terms gathered as [`one_row`] gathers them where one has. Either
/// way every row's sums are those of [`one_row`]: the same terms added in
/// the same order.
#[inline(always)]
fn two_rows<const FMA: bool>(x: [&[f32]; 2], w: &[f32], y: [&mut [f32]; 2], n: usize) {
    let [y0, y1] = y;
    let mut pending = [Pending::default(); 2];
    let k = x[0].len();
    let mut i = 0;
    while i + BLOCK <= k {
        let block = x.map(|r| <[f32; BLOCK]>::try_from(&r[i..i + BLOCK]).expect("BLOCK inputs"));
        if block.iter().flatten().all(|&v| v != 0.0) {
            pending[0].flush::<FMA>(x[0], w, y0, n);
            pending[1].flush::<FMA>(x[1], w, y1, n);
            let rows: [&[f32]; BLOCK] = std::array::from_fn(|r| &w[(i + r) * n..][..n]);
            axpy_block_2::<FMA>(block, rows, [&mut *y0, &mut *y1]);
        } else {
            for (q, yr) in [&mut *y0, &mut *y1].into_iter().enumerate() {
                for (r, _) in block[q].iter().enumerate().filter(|(_, v)| **v != 0.0) {
                    pending[q].push::<FMA>(i + r, x[q], w, yr, n);
                }
            }
        }
        i += BLOCK;
    }
    for (q, yr) in [y0, y1].into_iter().enumerate() {
        for (r, _) in x[q][i..].iter().enumerate().filter(|(_, v)| **v != 0.0) {
            pending[q].push::<FMA>(i + r, x[q], w, yr, n);
        }
        pending[q].flush::<FMA>(x[q], w, yr, n);
    }
}

/// Nonzero inputs of a row not yet folded into its output, in input order.
#[derive(Default, Clone, Copy)]
struct Pending {
    picked: [usize; BLOCK],
    count: usize,
}

impl Pending {
    /// Adds input `i` of row `xr`; a full block is folded into `yr` at once.
    #[inline(always)]
    fn push<const FMA: bool>(&mut self, i: usize, xr: &[f32], w: &[f32], yr: &mut [f32], n: usize) {
        self.picked[self.count] = i;
        self.count += 1;
        if self.count == BLOCK {
            axpy_block::<BLOCK, FMA>(self.picked.map(|i| xr[i]), self.picked.map(|i| &w[i * n..][..n]), yr);
            self.count = 0;
        }
    }

    /// Folds what is left into `yr`, one input at a time.
    #[inline(always)]
    fn flush<const FMA: bool>(&mut self, xr: &[f32], w: &[f32], yr: &mut [f32], n: usize) {
        for &i in &self.picked[..self.count] {
            axpy_block::<1, FMA>([xr[i]], [&w[i * n..][..n]], yr);
        }
        self.count = 0;
    }
}

/// Rows of `w` folded into `y` per pass of the small-batch kernel.
const BLOCK: usize = 8;

#[inline(always)]
fn madd<const FMA: bool>(a: f32, b: f32, acc: f32) -> f32 {
    if FMA { a.mul_add(b, acc) } else { acc + a * b }
}

/// `y += Σ_r a[r]·w[r]`, summed in row order.
#[inline(always)]
fn axpy_block<const N: usize, const FMA: bool>(a: [f32; N], w: [&[f32]; N], y: &mut [f32]) {
    // Equal lengths let the compiler drop the bounds checks below.
    for row in w {
        assert_eq!(row.len(), y.len());
    }
    for j in 0..y.len() {
        let mut acc = y[j];
        for r in 0..N {
            acc = madd::<FMA>(a[r], w[r][j], acc);
        }
        y[j] = acc;
    }
}

/// `y[q] += Σ_r a[q][r]·w[r]` for both rows `q`, each summed in row order
/// of `w`, with one load of `w` for both: [`LANES`] outputs at a time, so
/// the loaded stretch of `w` stays in registers for both rows.
#[inline(always)]
fn axpy_block_2<const FMA: bool>(a: [[f32; BLOCK]; 2], w: [&[f32]; BLOCK], y: [&mut [f32]; 2]) {
    let [y0, y1] = y;
    let n = y0.len();
    for row in w {
        assert_eq!(row.len(), n);
    }
    assert_eq!(y1.len(), n);
    let full = n - n % LANES;
    for j in (0..full).step_by(LANES) {
        let mut acc = [[0.0f32; LANES]; 2];
        acc[0].copy_from_slice(&y0[j..j + LANES]);
        acc[1].copy_from_slice(&y1[j..j + LANES]);
        for r in 0..BLOCK {
            let wj: [f32; LANES] = w[r][j..j + LANES].try_into().expect("LANES values");
            for l in 0..LANES {
                acc[0][l] = madd::<FMA>(a[0][r], wj[l], acc[0][l]);
                acc[1][l] = madd::<FMA>(a[1][r], wj[l], acc[1][l]);
            }
        }
        y0[j..j + LANES].copy_from_slice(&acc[0]);
        y1[j..j + LANES].copy_from_slice(&acc[1]);
    }
    for j in full..n {
        let (mut acc0, mut acc1) = (y0[j], y1[j]);
        for r in 0..BLOCK {
            acc0 = madd::<FMA>(a[0][r], w[r][j], acc0);
            acc1 = madd::<FMA>(a[1][r], w[r][j], acc1);
        }
        (y0[j], y1[j]) = (acc0, acc1);
    }
}

/// Outputs per register of the two-row kernel (AVX2: eight floats).
const LANES: usize = 8;

/// `y[r] += x_r · w` for every row `x_r` of `x`, `w` a single column.
fn row_dots(x: &[f32], w: &[f32], y: &mut [f32]) {
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("fma") {
        // SAFETY: the CPU has the features `row_dots_avx2` is compiled for.
        return unsafe { row_dots_avx2(x, w, y) };
    }
    row_dots_body::<false>(x, w, y);
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
fn row_dots_avx2(x: &[f32], w: &[f32], y: &mut [f32]) {
    row_dots_body::<true>(x, w, y);
}

/// Each row's dot product in [`LANES`] partial sums, added pairwise, then
/// the inputs past the last full lane in order: the same sum for a row in
/// any batch.
#[inline(always)]
fn row_dots_body<const FMA: bool>(x: &[f32], w: &[f32], y: &mut [f32]) {
    let k = w.len();
    for (xr, yr) in x.chunks_exact(k).zip(y) {
        let (xs, ws) = (xr.chunks_exact(LANES), w.chunks_exact(LANES));
        let (x_tail, w_tail) = (xs.remainder(), ws.remainder());
        let mut acc = [0.0f32; LANES];
        for (xl, wl) in xs.zip(ws) {
            for l in 0..LANES {
                acc[l] = madd::<FMA>(xl[l], wl[l], acc[l]);
            }
        }
        let mut sum = ((acc[0] + acc[4]) + (acc[1] + acc[5])) + ((acc[2] + acc[6]) + (acc[3] + acc[7]));
        for (&a, &b) in x_tail.iter().zip(w_tail) {
            sum = madd::<FMA>(a, b, sum);
        }
        *yr += sum;
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;

    /// Deterministic values in [-1, 1), a quarter of them exactly zero.
    pub(crate) fn values(seed: u64, len: usize) -> Vec<f32> {
        let mut s = seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) | 1;
        (0..len)
            .map(|_| {
                s ^= s << 13;
                s ^= s >> 7;
                s ^= s << 17;
                if s.is_multiple_of(4) { 0.0 } else { (s >> 40) as f32 / (1u64 << 23) as f32 - 1.0 }
            })
            .collect()
    }

    pub(crate) fn naive_matmul_acc(x: &[f32], w: &[f32], y: &mut [f32], k: usize, n: usize) {
        for r in 0..x.len() / k {
            for j in 0..n {
                let mut acc = f64::from(y[r * n + j]);
                for i in 0..k {
                    acc += f64::from(x[r * k + i]) * f64::from(w[i * n + j]);
                }
                y[r * n + j] = acc as f32;
            }
        }
    }

    pub(crate) fn assert_close(got: &[f32], want: &[f32], tol: f32) {
        assert_eq!(got.len(), want.len());
        for (i, (g, w)) in got.iter().zip(want).enumerate() {
            assert!((g - w).abs() <= tol * (1.0 + w.abs()), "element {i}: got {g}, want {w}");
        }
    }

    #[test]
    fn matches_naive_on_both_paths() {
        let shapes = [(1, 1, 1), (1, 7, 3), (1, 395, 128), (3, 13, 17), (7, 64, 9), (8, 5, 6), (33, 70, 65)];
        // A single output column on the dot-product path (more than a lane, and less).
        for (m, k, n) in shapes.into_iter().chain([(8, 5, 1), (33, 70, 1), (300, 128, 1)]) {
            let x = values(1 + m as u64, m * k);
            let w = values(2 + k as u64, k * n);
            let y0 = values(3 + n as u64, m * n);
            let mut got = y0.clone();
            matmul_acc(&x, &w, &mut got, k, n);
            let mut want = y0;
            naive_matmul_acc(&x, &w, &mut want, k, n);
            assert_close(&got, &want, 1e-5);
        }
    }

    /// `a` read as a row-major `[rows, cols]` matrix, transposed.
    fn transpose(a: &[f32], rows: usize, cols: usize) -> Vec<f32> {
        (0..cols * rows).map(|i| a[(i % rows) * cols + i / rows]).collect()
    }

    #[test]
    fn transposed_products_match_naive() {
        for (m, k, n) in
            [(1, 1, 1), (1, 7, 3), (3, 13, 17), (64, 2, 9), (8, 5, 6), (33, 70, 65), (64, 256, 1), (9, 3, 1)]
        {
            let c0 = values(3 + n as u64, m * n);
            // a is [k, m], b is [k, n]: c += aᵀ·b.
            let (a, b) = (values(1 + m as u64, k * m), values(2 + k as u64, k * n));
            let mut got = c0.clone();
            matmul_tn_acc(&a, &b, &mut got, m, n);
            let mut want = c0.clone();
            naive_matmul_acc(&transpose(&a, k, m), &b, &mut want, k, n);
            assert_close(&got, &want, 1e-5);
            // a is [m, k], b is [n, k]: c += a·bᵀ.
            let (a, b) = (values(4 + m as u64, m * k), values(5 + k as u64, n * k));
            let mut got = c0.clone();
            matmul_nt_acc(&a, &b, &mut got, k, n);
            let mut want = c0;
            naive_matmul_acc(&a, &transpose(&b, n, k), &mut want, k, n);
            assert_close(&got, &want, 1e-5);
        }
    }

    /// Rows taken two at a time give each row the bits it gets alone, with
    /// blocks of inputs where both rows are nonzero (one pass for both),
    /// blocks where one has zeros, and a tail shorter than a block.
    #[test]
    fn rows_together_give_the_bits_of_each_row_alone() {
        let (k, n) = (8 * 9 + 5, 40);
        let w = values(7, k * n);
        for m in 2..SGEMM_MIN_ROWS {
            let mut x = values(8 + m as u64, m * k);
            // Rows without zeros in their first half, so both-nonzero blocks occur.
            for row in x.chunks_exact_mut(k) {
                row[..k / 2].iter_mut().filter(|v| **v == 0.0).for_each(|v| *v = 0.75);
            }
            let y0 = values(9, m * n);
            let mut together = y0.clone();
            matmul_acc(&x, &w, &mut together, k, n);
            let mut alone = y0;
            for (xr, yr) in x.chunks_exact(k).zip(alone.chunks_exact_mut(n)) {
                matmul_acc(xr, &w, yr, k, n);
            }
            let bits = |v: &[f32]| v.iter().map(|f| f.to_bits()).collect::<Vec<_>>();
            assert_eq!(bits(&together), bits(&alone), "{m} rows");
        }
    }

    /// A single output column gives a row the same bits in any batch of
    /// [`SGEMM_MIN_ROWS`] rows or more, on the FMA path and the portable one.
    #[test]
    fn one_column_gives_a_row_its_bits_in_any_batch() {
        let k = 3 * LANES + 5;
        let (x, w) = (values(11, 40 * k), values(12, k));
        let mut all = vec![0.25; 40];
        matmul_acc(&x, &w, &mut all, k, 1);
        let mut some = vec![0.25; 8];
        matmul_acc(&x[17 * k..25 * k], &w, &mut some, k, 1);
        assert_eq!(
            some.iter().map(|v| v.to_bits()).collect::<Vec<_>>(),
            all[17..25].iter().map(|v| v.to_bits()).collect::<Vec<_>>()
        );
        let mut portable = vec![0.25; 40];
        row_dots_body::<false>(&x, &w, &mut portable);
        let mut want = vec![0.25; 40];
        naive_matmul_acc(&x, &w, &mut want, k, 1);
        assert_close(&portable, &want, 1e-5);
    }

    #[test]
    fn portable_path_matches_naive() {
        let (k, n) = (29, 11);
        let x = values(5, 2 * k);
        let w = values(6, k * n);
        let mut got = vec![0.5; 2 * n];
        small_rows_body::<false>(&x, &w, &mut got, k, n);
        let mut want = vec![0.5; 2 * n];
        naive_matmul_acc(&x, &w, &mut want, k, n);
        assert_close(&got, &want, 1e-5);
    }

    #[test]
    fn empty_batch_is_a_no_op() {
        let mut y: [f32; 0] = [];
        matmul_acc(&[], &[1.0; 6], &mut y, 2, 3);
        matmul_nt_acc(&[], &[1.0; 6], &mut y, 2, 3);
        // An empty inner dimension leaves c as it was.
        let mut c = [1.5; 6];
        matmul_tn_acc(&[], &[], &mut c, 2, 3);
        assert_eq!(c, [1.5; 6]);
    }

    #[test]
    #[should_panic(expected = "is not 1x3")]
    fn rejects_mismatched_output() {
        matmul_acc(&[1.0, 2.0], &[1.0; 6], &mut [0.0; 2], 2, 3);
    }
}
