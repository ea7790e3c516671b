//! Per-generation key/value cache: one entry per decoder layer, grown along the sequence.
//!
//! The first append (a prefill, or a whole training sequence) is kept as it is. From the second
//! on, keys and values live in buffers with room to spare, `[batch, kv_heads, capacity, head_dim]`:
//! a decode step writes its one position in place and hands out views of the filled prefix, so
//! no step copies the cache (capacity doubles when it runs out, so growing costs O(1) per
//! position). Views are read as they are by [`super::attend`]'s one-query path.

use burn::tensor::Tensor;

/// Positions of room a layer's buffers get beyond what the first decode step needs.
const INITIAL_SPARE: usize = 256;

/// Cached keys and values of one layer, `[batch, kv_heads, len, head_dim]` each.
#[derive(Debug, Clone, Default)]
pub struct LayerCache {
    /// Keys and values; their third dimension is the capacity, of which `len` are filled.
    kv: Option<(Tensor<4>, Tensor<4>)>,
    len: usize,
}

impl LayerCache {
    /// Appends new keys/values and returns the full (cached + new) ones.
    pub fn append(&mut self, k: Tensor<4>, v: Tensor<4>) -> (Tensor<4>, Tensor<4>) {
        let new = k.dims()[2];
        let Some((mut keys, mut values)) = self.kv.take() else {
            self.kv = Some((k.clone(), v.clone()));
            self.len = new;
            return (k, v);
        };
        let end = self.len + new;
        if end > keys.dims()[2] {
            let capacity = end.max(2 * keys.dims()[2]).max(self.len + INITIAL_SPARE);
            keys = self.grown(keys, capacity);
            values = self.grown(values, capacity);
        }
        let [b, h, _, d] = keys.dims();
        // The buffers are uniquely owned here (the views handed out last step are gone), so
        // burn writes in place.
        keys = keys.slice_assign([0..b, 0..h, self.len..end, 0..d], k);
        values = values.slice_assign([0..b, 0..h, self.len..end, 0..d], v);
        self.len = end;
        let filled = |t: &Tensor<4>| t.clone().slice([0..b, 0..h, 0..end, 0..d]);
        let out = (filled(&keys), filled(&values));
        self.kv = Some((keys, values));
        out
    }

    /// A buffer of `capacity` positions holding the filled prefix of `buffer`.
    fn grown(&self, buffer: Tensor<4>, capacity: usize) -> Tensor<4> {
        let [b, h, _, d] = buffer.dims();
        let filled = buffer.slice([0..b, 0..h, 0..self.len, 0..d]);
        Tensor::zeros([b, h, capacity, d], &filled.device()).slice_assign([0..b, 0..h, 0..self.len, 0..d], filled)
    }

    /// Number of cached positions.
    pub fn len(&self) -> usize {
        self.len
    }

    /// Whether nothing is cached yet.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }
}

/// The cache of a whole decoder, owned by the caller of a generation.
#[derive(Debug, Clone, Default)]
pub struct KvCache {
    /// One entry per layer.
    pub layers: Vec<LayerCache>,
}

impl KvCache {
    /// An empty cache for `layers` layers.
    pub fn new(layers: usize) -> Self {
        KvCache { layers: vec![LayerCache::default(); layers] }
    }

    /// Positions already processed.
    pub fn len(&self) -> usize {
        self.layers.first().map_or(0, LayerCache::len)
    }

    /// Whether nothing has been processed.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use burn::tensor::{Device, TensorData};

    fn positions(from: usize, n: usize, device: &Device) -> Tensor<4> {
        let values: Vec<f32> = (from..from + n).flat_map(|p| (0..2 * 3).map(move |i| (p * 10 + i) as f32)).collect();
        // [1, 2 heads, n, 3]: head-major, as split_heads leaves it after its swap.
        Tensor::<4>::from_data(TensorData::new(values, [1, n, 2, 3]), device).swap_dims(1, 2)
    }

    #[test]
    fn appends_past_every_capacity_keep_every_position_in_order() {
        let device = Device::flex();
        let mut cache = LayerCache::default();
        let mut expected = vec![positions(0, 5, &device)];
        cache.append(expected[0].clone(), expected[0].clone());
        for step in 0..(INITIAL_SPARE * 3) {
            let k = positions(5 + step, 1, &device);
            expected.push(k.clone());
            let (keys, values) = cache.append(k.clone(), k);
            assert_eq!(keys.dims(), [1, 2, 6 + step, 3]);
            if step % 97 == 0 || step == INITIAL_SPARE * 3 - 1 {
                let want = Tensor::cat(expected.clone(), 2).into_data();
                assert_eq!(keys.into_data(), want);
                assert_eq!(values.into_data(), want);
            }
        }
        assert_eq!(cache.len(), 5 + INITIAL_SPARE * 3);
    }

    #[test]
    fn a_cloned_cache_is_not_changed_by_the_original() {
        let device = Device::flex();
        let mut cache = LayerCache::default();
        cache.append(positions(0, 2, &device), positions(0, 2, &device));
        cache.append(positions(2, 1, &device), positions(2, 1, &device));
        let snapshot = cache.clone();
        cache.append(positions(3, 1, &device), positions(3, 1, &device));
        let mut other = snapshot;
        let (keys, _) = other.append(positions(100, 1, &device), positions(100, 1, &device));
        let want = Tensor::cat(vec![positions(0, 3, &device), positions(100, 1, &device)], 2).into_data();
        assert_eq!(keys.into_data(), want);
        assert_eq!(cache.len(), 4);
    }
}
