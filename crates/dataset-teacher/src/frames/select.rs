//! Key-frame selection: stride-10 candidates, then K-center greedy on cosine similarity.

/// Frames kept per episode (the 3×3 sheet).
pub const K: usize = 9;

/// Candidate stride (`k_slicing = 0.10`).
pub const STRIDE: usize = 10;

/// The candidate frame indices of an episode of `t` frames: `0, 10, 20, … < t`; with fewer than
/// nine of them, nine uniform indices `round(i·(t−1)/8)` (half to even), repeats included.
/// Empty for `t = 0`.
pub fn candidates(t: usize) -> Vec<usize> {
    let strided: Vec<usize> = (0..t).step_by(STRIDE).collect();
    if strided.len() >= K || t == 0 {
        return strided;
    }
    (0..K).map(|i| round_half_even_div(i * (t - 1), K - 1)).collect()
}

/// `numerator / denominator` rounded to the nearest integer, ties to even (Python's `round`).
fn round_half_even_div(numerator: usize, denominator: usize) -> usize {
    let (quotient, remainder) = (numerator / denominator, numerator % denominator);
    match (2 * remainder).cmp(&denominator) {
        std::cmp::Ordering::Less => quotient,
        std::cmp::Ordering::Greater => quotient + 1,
        std::cmp::Ordering::Equal => quotient + quotient % 2,
    }
}

/// K-center greedy on the rows of `embeddings` (one per candidate), keeping `min(k, n)`:
/// rows are L2-normalised; the first pick is the row most similar to the normalised mean; then
/// repeatedly the row whose best similarity to the picked set is lowest (ties: lowest index; an
/// already picked row gives way to the lowest unpicked one). Returns row positions, ascending.
pub fn kcenter_greedy(embeddings: &[Vec<f32>], k: usize) -> Vec<usize> {
    let n = embeddings.len();
    let k = k.min(n);
    if k == 0 {
        return Vec::new();
    }
    let rows: Vec<Vec<f32>> = embeddings.iter().map(|r| normalised(r)).collect();
    let dim = rows[0].len();
    let mut mean = vec![0.0f32; dim];
    for row in &rows {
        for (m, v) in mean.iter_mut().zip(row) {
            *m += v / n as f32;
        }
    }
    let mean = normalised(&mean);
    let first = argmax(rows.iter().map(|r| dot(r, &mean)));
    let mut selected = vec![first];
    let mut is_selected = vec![false; n];
    is_selected[first] = true;
    let mut best: Vec<f32> = rows.iter().map(|r| dot(r, &rows[first])).collect();
    while selected.len() < k {
        let mut next = argmin(best.iter().copied());
        if is_selected[next] {
            next = is_selected.iter().position(|s| !s).expect("fewer picked than rows");
        }
        is_selected[next] = true;
        selected.push(next);
        for (b, row) in best.iter_mut().zip(&rows) {
            *b = b.max(dot(row, &rows[next]));
        }
    }
    selected.sort_unstable();
    selected
}

fn normalised(row: &[f32]) -> Vec<f32> {
    let norm = row.iter().map(|v| v * v).sum::<f32>().sqrt().max(1e-12);
    row.iter().map(|v| v / norm).collect()
}

fn dot(a: &[f32], b: &[f32]) -> f32 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

/// First index of the maximum (numpy's `argmax`).
fn argmax(values: impl Iterator<Item = f32>) -> usize {
    let mut best = (0, f32::NEG_INFINITY);
    for (i, v) in values.enumerate() {
        if v > best.1 {
            best = (i, v);
        }
    }
    best.0
}

/// First index of the minimum (numpy's `argmin`).
fn argmin(values: impl Iterator<Item = f32>) -> usize {
    argmax(values.map(|v| -v))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn short_episodes_get_nine_uniform_indices_rounded_half_to_even() {
        assert_eq!(candidates(5), [0, 0, 1, 2, 2, 2, 3, 4, 4]);
        assert_eq!(candidates(1), [0; 9]);
        assert_eq!(candidates(0), Vec::<usize>::new());
        // t = 80: 8 strided candidates, so the uniform rule: round(i·79/8).
        assert_eq!(candidates(80), [0, 10, 20, 30, 40, 49, 59, 69, 79]);
        assert_eq!(candidates(81), (0..81).step_by(10).collect::<Vec<_>>());
        assert_eq!(candidates(95).len(), 10);
    }

    #[test]
    fn kcenter_starts_at_the_mean_and_takes_the_farthest_points() {
        let at = |deg: f32| vec![deg.to_radians().cos(), deg.to_radians().sin()];
        // Unit vectors at 0°, 10°, 20°, 90° and 45°. Their mean points at ≈31.5°, nearest to 20°
        // (row 2). Cosines to 20°: .940, .985, 1, .342, .906 → farthest is 90° (row 3). With 90°
        // picked the best similarities are .940, .985, 1, 1, .906 → 45° (row 4), then 0° (row 0).
        let rows = vec![at(0.0), at(10.0), at(20.0), at(90.0), at(45.0)];
        assert_eq!(kcenter_greedy(&rows, 3), [2, 3, 4]);
        assert_eq!(kcenter_greedy(&rows, 4), [0, 2, 3, 4]);
        assert_eq!(kcenter_greedy(&rows, 9), [0, 1, 2, 3, 4]);
        // Duplicate rows: a picked duplicate gives way to the lowest unpicked row.
        let same = vec![at(0.0); 4];
        assert_eq!(kcenter_greedy(&same, 3), [0, 1, 2]);
    }
}
