//! The few statistics the learner's stages share.

/// The mean of `values` (0 when there are none).
pub(crate) fn mean(values: impl Iterator<Item = f64>) -> f64 {
    let (sum, count) = values.fold((0.0, 0usize), |(s, c), x| (s + x, c + 1));
    sum / count.max(1) as f64
}

/// The median of `values` (not empty; sorts them): the mean of the two middle ones for an even
/// number.
pub(crate) fn median(values: &mut [f64]) -> f64 {
    values.sort_unstable_by(f64::total_cmp);
    let m = values.len();
    0.5 * (values[(m - 1) / 2] + values[m / 2])
}

/// The median of counts (not empty): the mean of the two middle ones, rounded up, for an even
/// number; at least 1.
pub(crate) fn median_count(values: &[usize]) -> usize {
    let mut v = values.to_vec();
    v.sort_unstable();
    let m = v.len();
    (v[(m - 1) / 2] + v[m / 2]).div_ceil(2).max(1)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn medians_of_odd_and_even_numbers() {
        assert_eq!(median(&mut [3.0, 1.0, 2.0]), 2.0);
        assert_eq!(median(&mut [4.0, 1.0, 2.0, 3.0]), 2.5);
        assert_eq!(median_count(&[5, 1, 2]), 2);
        assert_eq!(median_count(&[4, 1, 2, 3]), 3);
        assert_eq!(median_count(&[0, 0]), 1);
        assert_eq!(mean([1.0, 2.0, 6.0].into_iter()), 3.0);
        assert_eq!(mean(std::iter::empty()), 0.0);
    }
}
