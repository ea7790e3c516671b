//! `--shard I/N`: which contiguous slice of a benchmark's work units one process runs.
//!
//! The units are the run's tasks × prompts × attempts in table order (task, then cot before
//! zero-shot, then attempt 1, 2, …). Shard `i` of `n` (1-based) runs units
//! `⌊(i − 1)·U / n⌋ .. ⌊i·U / n⌋` of the `U`: the shards are disjoint, cover every unit, differ in
//! size by at most one, and each touches few tasks (the symbolic planner plans once per task and
//! shard). A shard beyond the number of units is empty.

use serde::{Deserialize, Serialize};
use std::fmt;
use std::ops::Range;
use std::str::FromStr;

/// Shard `index` of `count`, 1-based.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Serialize, Deserialize)]
pub struct Shard {
    /// Which shard, from 1.
    pub index: usize,
    /// How many.
    pub count: usize,
}

impl Shard {
    /// The whole run as one shard.
    pub const WHOLE: Shard = Shard { index: 1, count: 1 };

    /// The units of `units` this shard runs (see the [module docs](self)).
    pub fn range(self, units: usize) -> Range<usize> {
        let at = |i: usize| (i as u128 * units as u128 / self.count as u128) as usize;
        at(self.index - 1)..at(self.index)
    }
}

impl fmt::Display for Shard {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}/{}", self.index, self.count)
    }
}

impl FromStr for Shard {
    type Err = String;

    fn from_str(text: &str) -> Result<Shard, String> {
        let (index, count) = text.split_once('/').ok_or_else(|| format!("`{text}` is not I/N (e.g. 2/3)"))?;
        let number = |part: &str, what: &str| {
            part.trim().parse::<usize>().map_err(|_| format!("`{text}`: the {what} `{part}` is not a whole number"))
        };
        let (index, count) = (number(index, "shard")?, number(count, "shard count")?);
        if count == 0 {
            return Err(format!("`{text}`: the shard count must be at least 1"));
        }
        if index == 0 || index > count {
            return Err(format!("`{text}`: shards are numbered from 1 to the count (1/{count} … {count}/{count})"));
        }
        Ok(Shard { index, count })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn specs_parse_and_refuse() {
        assert_eq!("2/3".parse(), Ok(Shard { index: 2, count: 3 }));
        assert_eq!(" 1 / 1 ".parse(), Ok(Shard::WHOLE));
        for (bad, why) in [
            ("0/3", "numbered from 1"),
            ("4/3", "numbered from 1"),
            ("1/0", "at least 1"),
            ("x/3", "`x` is not a whole number"),
            ("-1/3", "not a whole number"),
            ("3", "is not I/N"),
            ("1/2/3", "`2/3` is not a whole number"),
            ("", "is not I/N"),
        ] {
            let error = bad.parse::<Shard>().expect_err(bad);
            assert!(error.contains(why), "{bad}: {error}");
        }
    }

    #[test]
    fn shards_partition_the_units() {
        for units in [0, 1, 2, 5, 90, 91] {
            for count in 1..=7 {
                let ranges: Vec<Range<usize>> = (1..=count).map(|index| Shard { index, count }.range(units)).collect();
                assert_eq!(ranges[0].start, 0);
                assert_eq!(ranges[count - 1].end, units);
                for pair in ranges.windows(2) {
                    assert_eq!(pair[0].end, pair[1].start, "{units} units, {count} shards");
                }
                let sizes: Vec<usize> = ranges.iter().map(|r| r.len()).collect();
                let (min, max) = (sizes.iter().min().unwrap(), sizes.iter().max().unwrap());
                assert!(max - min <= 1, "{sizes:?}");
            }
        }
        assert_eq!(Shard { index: 2, count: 3 }.range(90), 30..60);
        assert_eq!(Shard { index: 3, count: usize::MAX }.range(90), 0..0);
    }
}
