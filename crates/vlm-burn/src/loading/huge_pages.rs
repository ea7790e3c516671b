//! Weight storage on transparent huge pages. A CPU decode step streams every weight matrix once
//! per token; on 4 KiB pages each page of that stream costs a TLB walk and restarts the
//! hardware prefetcher, which on the 2-core AVX-512 host made the f32 head GEMV 1.18× slower.
//! [`onto_huge_pages`] copies a group of tensors into one anonymous mapping whose start is
//! 2 MiB aligned and which is advised `MADV_HUGEPAGE` before its first touch, so that the kernel
//! backs it with 2 MiB pages where it can (the hint is best effort: the system's THP setting
//! `never` or a lack of free huge pages leaves small pages, and only the speed changes).

use burn::tensor::{Device, Tensor, TensorData};

/// One transparent huge page.
#[cfg(target_os = "linux")]
const HUGE_PAGE: usize = 2 << 20;
/// Alignment of each tensor inside the mapping: a cache line, so that rows start where the
/// GEMV kernels' loads do best.
#[cfg(target_os = "linux")]
const PART_ALIGN: usize = 64;

/// The same tensors, their bytes now side by side in one mapping on huge pages (each a
/// zero-copy view of it). Returns the tensors unchanged when their bytes fill less than one huge
/// page, the mapping cannot be made, or the system is not Linux.
pub fn onto_huge_pages(parts: Vec<TensorData>) -> Vec<TensorData> {
    #[cfg(target_os = "linux")]
    return linux::onto_huge_pages(parts);
    #[cfg(not(target_os = "linux"))]
    parts
}

/// [`onto_huge_pages`] for tensors on plain flex, each first made contiguous (tensors on any
/// other device come back as they are: their memory is not the host's).
pub fn tensors_onto_huge_pages<const D: usize>(tensors: Vec<Tensor<D>>) -> Vec<Tensor<D>> {
    let device = Device::flex();
    if tensors.iter().any(|t| t.device() != device) {
        return tensors;
    }
    let data = tensors.into_iter().map(Tensor::into_data).collect();
    onto_huge_pages(data).into_iter().map(|d| Tensor::from_data(d, &device)).collect()
}

#[cfg(target_os = "linux")]
mod linux {
    use burn::tensor::{AllocationProperty, Bytes, TensorData};
    use memmap2::{Advice, MmapMut};

    use super::{HUGE_PAGE, PART_ALIGN};

    pub(super) fn onto_huge_pages(parts: Vec<TensorData>) -> Vec<TensorData> {
        let parts: Vec<_> = parts.into_iter().map(TensorData::into_parts).collect();
        let offsets: Vec<usize> = parts
            .iter()
            .scan(0usize, |end, (bytes, _, _)| {
                let start = end.next_multiple_of(PART_ALIGN);
                *end = start + bytes.len();
                Some(start)
            })
            .collect();
        let used = offsets.last().zip(parts.last()).map_or(0, |(start, (bytes, _, _))| start + bytes.len());
        let unchanged = |parts: Vec<(Bytes, _, _)>| {
            parts.into_iter().map(|(bytes, shape, dtype)| TensorData::from_bytes(bytes, shape, dtype)).collect()
        };
        if used < HUGE_PAGE {
            return unchanged(parts);
        }
        // Room to move the start to a 2 MiB boundary; the pages past the end are never touched.
        let Ok(mut map) = MmapMut::map_anon(used + HUGE_PAGE) else { return unchanged(parts) };
        let base = map.as_ptr().align_offset(HUGE_PAGE);
        // Huge pages for whole 2 MiB spans, and for the last partial one when the tensors fill
        // most of it: a touched huge page is resident in full.
        let advised = match used % HUGE_PAGE {
            tail if tail >= HUGE_PAGE / 2 => used.next_multiple_of(HUGE_PAGE),
            tail => used - tail,
        };
        // A refused hint (THP `never`, a kernel without THP) only leaves small pages.
        let _ = map.advise_range(Advice::HugePage, base, advised);
        for ((bytes, _, _), &start) in parts.iter().zip(&offsets) {
            map[base + start..base + start + bytes.len()].copy_from_slice(bytes);
        }
        let shared = bytes::Bytes::from_owner(map);
        parts
            .into_iter()
            .zip(offsets)
            .map(|((bytes, shape, dtype), start)| {
                let view = shared.slice(base + start..base + start + bytes.len());
                TensorData::from_bytes(Bytes::from_shared(view, AllocationProperty::Native), shape, dtype)
            })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn first_byte(data: &TensorData) -> usize {
        data.as_bytes().as_ptr() as usize
    }

    #[test]
    fn the_views_hold_the_same_values_in_the_same_order() {
        // Three tensors, 3 MiB in all, with sizes that are not multiples of the part alignment.
        let sizes = [(1 << 18) + 3, 5, (1 << 19) + 7];
        let parts: Vec<TensorData> = sizes
            .iter()
            .enumerate()
            .map(|(i, &n)| TensorData::new((0..n).map(|j| (i * 31 + j) as f32 * 0.5).collect::<Vec<f32>>(), [n]))
            .collect();
        let placed = onto_huge_pages(parts.clone());
        assert_eq!(placed.len(), parts.len());
        for (a, b) in parts.iter().zip(&placed) {
            assert_eq!(a.shape(), b.shape());
            assert_eq!(a.as_slice::<f32>().unwrap(), b.as_slice::<f32>().unwrap());
            #[cfg(target_os = "linux")]
            assert_eq!(first_byte(b) % PART_ALIGN, 0, "each part starts on a cache line");
        }
        #[cfg(target_os = "linux")]
        assert_eq!(first_byte(&placed[0]) % HUGE_PAGE, 0, "the mapping starts on a huge page");
    }

    #[test]
    fn tensors_smaller_than_a_huge_page_stay_where_they_are() {
        let part = TensorData::new(vec![1.0f32; 1000], [10, 100]);
        let at = first_byte(&part);
        let placed = onto_huge_pages(vec![part]);
        assert_eq!(first_byte(&placed[0]), at);
    }
}
