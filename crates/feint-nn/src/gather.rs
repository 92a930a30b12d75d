//! Copying a shuffled minibatch's rows out of a batch: rows in random order
//! of a batch far larger than the caches, where each row's first cache lines
//! would otherwise wait on memory.

/// Rows ahead of the copy whose cache lines [`gather_rows`] asks for.
const AHEAD: usize = 4;

/// Appends rows `rows` (each `width` values) of `src` to `dst`, in order,
/// prefetching the rows [`AHEAD`] ahead of the one it copies.
///
/// # Panics
/// If a row lies outside `src`.
pub fn gather_rows(src: &[f32], width: usize, rows: &[usize], dst: &mut Vec<f32>) {
    dst.reserve(rows.len() * width);
    for (j, &r) in rows.iter().enumerate() {
        if let Some(&next) = rows.get(j + AHEAD) {
            prefetch(&src[next * width..(next + 1) * width]);
        }
        dst.extend_from_slice(&src[r * width..(r + 1) * width]);
    }
}

/// Asks the CPU to start loading `values` into its caches (nothing where it cannot).
#[inline(always)]
fn prefetch(values: &[f32]) {
    #[cfg(target_arch = "x86_64")]
    for line in values.chunks(16) {
        // SAFETY: a prefetch only hints the cache and never faults; the
        // address lies inside `values` anyway.
        unsafe { std::arch::x86_64::_mm_prefetch::<{ std::arch::x86_64::_MM_HINT_T0 }>(line.as_ptr().cast()) };
    }
    #[cfg(not(target_arch = "x86_64"))]
    let _ = values;
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The rows in the order asked, repeats included, after what `dst` held.
    #[test]
    fn gathers_rows_in_order() {
        let src: Vec<f32> = (0..30).map(|v| v as f32).collect();
        let mut dst = vec![-1.0];
        let rows = [4, 0, 9, 4, 2, 7, 1];
        gather_rows(&src, 3, &rows, &mut dst);
        let want: Vec<f32> =
            [-1.0].into_iter().chain(rows.iter().flat_map(|&r| (0..3).map(move |c| (3 * r + c) as f32))).collect();
        assert_eq!(dst, want);
    }
}
