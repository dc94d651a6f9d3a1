//! Compressed rows: items grouped by a key, as one list and the start of
//! each group in it.

/// `(key, item)` pairs grouped by key (each key below `groups`): `items`
/// holds the items of key `k` at `start[k]..start[k + 1]`, in the order the
/// pairs come. `pairs` is walked twice (count, then place).
pub(crate) fn grouped(
    groups: usize,
    pairs: impl Iterator<Item = (u32, u32)> + Clone,
) -> (Vec<u32>, Vec<u32>) {
    let mut start = vec![0u32; groups + 1];
    for (key, _) in pairs.clone() {
        start[key as usize + 1] += 1;
    }
    for k in 0..groups {
        start[k + 1] += start[k];
    }
    let mut fill = start.clone();
    let mut items = vec![0u32; start[groups] as usize];
    for (key, item) in pairs {
        items[fill[key as usize] as usize] = item;
        fill[key as usize] += 1;
    }
    (start, items)
}
