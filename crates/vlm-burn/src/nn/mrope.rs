//! Multimodal RoPE (M-RoPE) of Qwen2.5-VL (transformers `models/qwen2_5_vl/modeling_qwen2_5_vl.py`,
//! `apply_multimodal_rotary_pos_emb`): every position has three ids (temporal, height, width);
//! the `head_dim/2` frequencies are split by `mrope_section` into three consecutive groups, group
//! `a` rotating by id `a`, and the mixed half-angle vector is then used in rotate-half form like
//! ordinary RoPE. When the three ids are equal (text) this is ordinary 1-D RoPE.

use burn::tensor::Device;

use super::RopeAngles;
use crate::error::{Result, VlmError};

/// A position's three ids: temporal, height, width.
pub type MropePosition = [i64; 3];

/// Which of the three ids each frequency uses, from `mrope_section` (e.g. `[16, 24, 24]`).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct MropeSection {
    axis_of_frequency: Vec<usize>,
}

impl MropeSection {
    /// Builds the split; the section sizes must add up to the number of frequencies
    /// (`head_dim / 2`).
    pub fn new(section: &[usize], frequencies: usize) -> Result<Self> {
        if section.len() != 3 || section.iter().try_fold(0usize, |sum, &n| sum.checked_add(n)) != Some(frequencies) {
            return Err(VlmError::Unsupported(format!(
                "mrope_section {section:?} must have three parts adding up to head_dim/2 = {frequencies}"
            )));
        }
        let axis_of_frequency =
            section.iter().enumerate().flat_map(|(axis, &n)| std::iter::repeat_n(axis, n)).collect();
        Ok(MropeSection { axis_of_frequency })
    }

    /// Number of frequencies covered.
    pub fn frequencies(&self) -> usize {
        self.axis_of_frequency.len()
    }

    /// cos/sin tables `[1, 1, len, 2·frequencies]` for the given positions.
    pub fn angles(&self, inv_freq: &[f64], positions: &[MropePosition], device: &Device) -> RopeAngles {
        let half: Vec<f64> = positions
            .iter()
            .flat_map(|pos| inv_freq.iter().zip(&self.axis_of_frequency).map(move |(f, &axis)| pos[axis] as f64 * f))
            .collect();
        RopeAngles::from_half_angles(&half, positions.len(), device)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn section_must_cover_the_frequencies() {
        assert!(MropeSection::new(&[2, 3, 3], 8).is_ok());
        assert!(MropeSection::new(&[2, 3, 2], 8).is_err());
        assert!(MropeSection::new(&[4, 4], 8).is_err());
        // Sections whose sum wraps around to the right count are refused, not allocated.
        assert!(MropeSection::new(&[1 << 63, 1 << 63, 8], 8).is_err());
    }

    #[test]
    fn frequencies_follow_their_axis() {
        let s = MropeSection::new(&[1, 1, 2], 4).unwrap();
        assert_eq!(s.axis_of_frequency, vec![0, 1, 2, 2]);
        assert_eq!(s.frequencies(), 4);
    }
}
