//! Counts, rates and mean ± standard deviation.
//!
//! * A [`Ratio`] keeps its numerator and denominator, so a table can print `96.9 % (221/228)` and
//!   a reader can check the arithmetic. Its rate is `None` when the denominator is 0 (nothing to
//!   average), never `NaN`.
//! * [`MeanStd`] is the arithmetic mean and the **population** standard deviation (divisor `n`,
//!   numpy's default `ddof = 0`, which is what the reference's `np.std` computed), with `n`. An
//!   empty sample has none ([`mean_std`] returns `None`); one value has std 0.
//!
//! ```
//! use metrics::stats::{Ratio, mean_std};
//!
//! let r = Ratio::new(3, 4);
//! assert_eq!(r.rate(), Some(0.75));
//! assert_eq!(Ratio::new(0, 0).rate(), None);
//! let m = mean_std([2.0, 4.0, 4.0, 4.0, 5.0, 5.0, 7.0, 9.0]).unwrap();
//! assert_eq!((m.mean, m.std, m.n), (5.0, 2.0, 8));
//! assert!(mean_std(std::iter::empty()).is_none());
//! ```

use serde::Serialize;

/// `count` out of `total`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize)]
pub struct Ratio {
    /// The numerator.
    pub count: usize,
    /// The denominator.
    pub total: usize,
}

impl Ratio {
    /// `count / total`.
    pub fn new(count: usize, total: usize) -> Ratio {
        Ratio { count, total }
    }

    /// Counts one more case, `hit` or not.
    pub fn add(&mut self, hit: bool) {
        self.count += usize::from(hit);
        self.total += 1;
    }

    /// The share in [0, 1]; `None` when `total` is 0.
    pub fn rate(&self) -> Option<f64> {
        (self.total > 0).then(|| self.count as f64 / self.total as f64)
    }
}

/// Mean and population standard deviation of `n` values.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct MeanStd {
    /// The arithmetic mean.
    pub mean: f64,
    /// The population standard deviation (divisor `n`).
    pub std: f64,
    /// How many values.
    pub n: usize,
}

/// Mean and population standard deviation; `None` for an empty sample. Non-finite values are
/// ignored (a time that could not be measured is not a time).
pub fn mean_std(values: impl IntoIterator<Item = f64>) -> Option<MeanStd> {
    let values: Vec<f64> = values.into_iter().filter(|v| v.is_finite()).collect();
    if values.is_empty() {
        return None;
    }
    let n = values.len();
    let mean = values.iter().sum::<f64>() / n as f64;
    let variance = values.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / n as f64;
    Some(MeanStd { mean, std: variance.sqrt(), n })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ratios_count_and_divide() {
        let mut r = Ratio::default();
        assert_eq!(r.rate(), None);
        r.add(true);
        r.add(false);
        r.add(true);
        assert_eq!(r, Ratio::new(2, 3));
        assert!((r.rate().unwrap() - 2.0 / 3.0).abs() < 1e-12);
    }

    #[test]
    fn population_std_by_hand() {
        // (0.5, 1.0, 0.0): mean 0.5, deviations 0, 0.5, -0.5 -> variance 0.5/3.
        let m = mean_std([0.5, 1.0, 0.0]).unwrap();
        assert!((m.mean - 0.5).abs() < 1e-12);
        assert!((m.std - (0.5f64 / 3.0).sqrt()).abs() < 1e-12);
        let one = mean_std([3.25]).unwrap();
        assert_eq!((one.mean, one.std, one.n), (3.25, 0.0, 1));
        let with_nan = mean_std([1.0, f64::NAN, 3.0]).unwrap();
        assert_eq!((with_nan.mean, with_nan.n), (2.0, 2));
    }
}
