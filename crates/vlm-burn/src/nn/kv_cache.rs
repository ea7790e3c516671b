//! Per-generation key/value cache: one entry per decoder layer, grown along the sequence.
//!
//! A layer's keys and values live in one of two stores. Tensors serve the forward over several
//! positions (a prefill, a training sequence): the first append is kept as it is; from the second
//! on, keys and values live in buffers with room to spare, `[batch, kv_heads, capacity, head_dim]`,
//! a step writes its positions in place and hands out views of the filled prefix (capacity doubles
//! when it runs out, so growing costs O(1) per position). Host vectors serve a one-token decode
//! step on the CPU ([`LayerCache::append_row`]), which reads them with [`super::attend_row`]. The
//! cache moves between the two stores when the kind of step changes (once per generation).

use burn::tensor::{Device, Tensor, TensorData};

use crate::error::Result;
use crate::nn::to_vec;

/// Positions of room a layer's buffers get beyond what the first decode step needs.
const INITIAL_SPARE: usize = 256;

/// Cached keys and values of one layer.
#[derive(Debug, Clone, Default)]
pub struct LayerCache {
    store: Store,
    len: usize,
}

#[derive(Debug, Clone, Default)]
#[allow(clippy::large_enum_variant, reason = "one store per layer; boxing would only add an indirection")]
enum Store {
    #[default]
    Empty,
    /// `[batch, kv_heads, capacity, head_dim]` each, of which `len` positions are filled.
    Tensors(Tensor<4>, Tensor<4>),
    Host(HostKv),
}

/// Keys and values of one sequence on the host, `[kv_heads, capacity, head_dim]` each.
#[derive(Debug, Clone)]
struct HostKv {
    keys: Vec<f32>,
    values: Vec<f32>,
    heads: usize,
    head_dim: usize,
    capacity: usize,
}

/// The filled positions of a host cache, as [`super::attend_row`] reads them.
#[derive(Debug, Clone, Copy)]
pub struct KvRows<'a> {
    /// `[kv_heads, capacity, head_dim]`; head `h`'s position `p` starts at `(h·capacity + p)·head_dim`.
    pub keys: &'a [f32],
    /// Laid out as `keys`.
    pub values: &'a [f32],
    /// Key/value heads.
    pub heads: usize,
    /// Per-head width.
    pub head_dim: usize,
    /// Positions each head has room for.
    pub capacity: usize,
    /// Filled positions.
    pub len: usize,
}

impl HostKv {
    fn with_capacity(heads: usize, head_dim: usize, capacity: usize) -> Self {
        let size = heads * capacity * head_dim;
        HostKv { keys: vec![0.0; size], values: vec![0.0; size], heads, head_dim, capacity }
    }

    /// The same positions in buffers of `capacity` positions per head.
    fn regrown(&self, filled: usize, capacity: usize) -> Self {
        let mut grown = HostKv::with_capacity(self.heads, self.head_dim, capacity);
        let run = filled * self.head_dim;
        for h in 0..self.heads {
            let (from, to) = (h * self.capacity * self.head_dim, h * capacity * self.head_dim);
            grown.keys[to..to + run].copy_from_slice(&self.keys[from..from + run]);
            grown.values[to..to + run].copy_from_slice(&self.values[from..from + run]);
        }
        grown
    }

    /// `[1, heads, filled, head_dim]` tensors of the filled positions.
    fn to_tensors(&self, filled: usize, device: &Device) -> (Tensor<4>, Tensor<4>) {
        let compact = self.regrown(filled, filled);
        let shape = [1, self.heads, filled, self.head_dim];
        (
            Tensor::from_data(TensorData::new(compact.keys, shape), device),
            Tensor::from_data(TensorData::new(compact.values, shape), device),
        )
    }
}

impl LayerCache {
    /// Appends new keys/values `[batch, kv_heads, new, head_dim]` and returns the full (cached +
    /// new) ones.
    pub fn append(&mut self, k: Tensor<4>, v: Tensor<4>) -> (Tensor<4>, Tensor<4>) {
        let new = k.dims()[2];
        let (mut keys, mut values) = match std::mem::take(&mut self.store) {
            Store::Empty => {
                self.store = Store::Tensors(k.clone(), v.clone());
                self.len = new;
                return (k, v);
            }
            Store::Host(host) => host.to_tensors(self.len, &k.device()),
            Store::Tensors(keys, values) => (keys, values),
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
        self.store = Store::Tensors(keys, values);
        out
    }

    /// Appends one position of a single sequence on the host: `k` and `v` hold `heads` rows of
    /// `head_dim` values. Returns every filled position.
    pub fn append_row(&mut self, k: &[f32], v: &[f32], heads: usize, head_dim: usize) -> Result<KvRows<'_>> {
        let mut host = match std::mem::take(&mut self.store) {
            Store::Empty => HostKv::with_capacity(heads, head_dim, INITIAL_SPARE),
            Store::Host(host) => host,
            Store::Tensors(keys, values) => {
                let [_, h, _, d] = keys.dims();
                let filled = |t: Tensor<4>| to_vec(t.slice([0..1, 0..h, 0..self.len, 0..d]));
                let prefix =
                    HostKv { keys: filled(keys)?, values: filled(values)?, heads: h, head_dim: d, capacity: self.len };
                prefix.regrown(self.len, self.len + INITIAL_SPARE)
            }
        };
        debug_assert_eq!((host.heads, host.head_dim), (heads, head_dim), "a layer's cache keeps its shape");
        if self.len == host.capacity {
            host = host.regrown(self.len, 2 * host.capacity);
        }
        for h in 0..heads {
            let at = (h * host.capacity + self.len) * head_dim;
            host.keys[at..at + head_dim].copy_from_slice(&k[h * head_dim..(h + 1) * head_dim]);
            host.values[at..at + head_dim].copy_from_slice(&v[h * head_dim..(h + 1) * head_dim]);
        }
        self.len += 1;
        self.store = Store::Host(host);
        let Store::Host(host) = &self.store else { unreachable!("just stored") };
        Ok(KvRows { keys: &host.keys, values: &host.values, heads, head_dim, capacity: host.capacity, len: self.len })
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

    /// Head `h`'s rows of a host view, `[len, head_dim]` flattened.
    fn host_head(rows: &KvRows, h: usize) -> Vec<f32> {
        let at = h * rows.capacity * rows.head_dim;
        rows.keys[at..at + rows.len * rows.head_dim].to_vec()
    }

    #[test]
    fn positions_survive_moves_between_tensor_and_host_stores() {
        let device = Device::flex();
        let mut cache = LayerCache::default();
        let mut expected = vec![positions(0, 4, &device)];
        cache.append(expected[0].clone(), expected[0].clone());
        // Host rows past the spare room (a regrowth), then a tensor step, then rows again.
        for p in 4..(4 + INITIAL_SPARE + 10) {
            let row = positions(p, 1, &device);
            expected.push(row.clone());
            let flat = to_vec(row).unwrap();
            let rows = cache.append_row(&flat, &flat, 2, 3).unwrap();
            assert_eq!(rows.len, p + 1);
            if p % 61 == 0 {
                let want = to_vec(Tensor::cat(expected.clone(), 2)).unwrap();
                assert_eq!([host_head(&rows, 0), host_head(&rows, 1)].concat(), want);
                assert_eq!(rows.values, rows.keys);
            }
        }
        let next = positions(cache.len(), 2, &device);
        expected.push(next.clone());
        let (keys, values) = cache.append(next.clone(), next);
        let want = Tensor::cat(expected.clone(), 2).into_data();
        assert_eq!(keys.into_data(), want);
        assert_eq!(values.into_data(), want);
        let last = positions(cache.len(), 1, &device);
        expected.push(last.clone());
        let flat = to_vec(last).unwrap();
        let rows = cache.append_row(&flat, &flat, 2, 3).unwrap();
        let want = to_vec(Tensor::cat(expected, 2)).unwrap();
        assert_eq!([host_head(&rows, 0), host_head(&rows, 1)].concat(), want);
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
