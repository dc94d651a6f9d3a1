//! A field of 3D vectors over a frame's pixels, held by tiles: a tile
//! where nothing moves holds nothing.
//!
//! One channel of the bundled maps moves a quarter of the frame's pixels on
//! average (the eyes, the lips, the brows: a part of the face each); held
//! densely, 57 channels at 512² were 180 MB of vectors, most of them zero,
//! and a reader of a maps file spent more time on the kernel's page faults
//! for them than on decoding. Held by 16×16 tiles the same maps are 64 MB.

use glam::Vec3;

/// The side of a tile, pixels.
pub const TILE_PX: usize = 16;

/// The pixels of a tile.
pub const TILE_PIXELS: usize = TILE_PX * TILE_PX;

/// One tile's vectors, row-major.
pub type Tile = [Vec3; TILE_PIXELS];

/// Where a pixel's vector lies in a [`VectorTiles`]: its tile and its place
/// in the tile (`tile * TILE_PIXELS + place`). The same for every field of
/// one frame size, so found once and read from many channels.
pub type TiledIndex = u32;

/// No tile: every vector of it is zero.
const STILL: u32 = 0;

/// A vector per pixel of a `size_px` frame (row-major pixel index
/// `y * width + x`), stored by tiles of [`TILE_PX`]² pixels: a tile whose
/// vectors are all zero (+0.0 or −0.0) is not stored and reads as +0.0.
///
/// Equality is by value: two fields are equal where every pixel's vector
/// is, however their tiles are stored.
#[derive(Clone, Debug)]
pub struct VectorTiles {
    size_px: [u32; 2],
    tiles_x: usize,
    /// Per tile (row-major over the frame's tiles): `STILL`, or its index in
    /// `data` plus one.
    slots: Vec<u32>,
    /// The stored tiles, each its own allocation: storing one never moves
    /// the others (a growing buffer of them was copied at every doubling).
    #[allow(clippy::vec_box)] // Boxed on purpose: see above.
    data: Vec<Box<Tile>>,
}

impl VectorTiles {
    /// A field of zeros: no tile stored.
    pub fn zeros(size_px: [u32; 2]) -> VectorTiles {
        let tiles_x = (size_px[0] as usize).div_ceil(TILE_PX);
        let tiles_y = (size_px[1] as usize).div_ceil(TILE_PX);
        VectorTiles {
            size_px,
            tiles_x,
            slots: vec![STILL; tiles_x * tiles_y],
            data: Vec::new(),
        }
    }

    /// The field whose pixel `(x, y)` holds `value(x, y)`: [`from_runs`]
    /// one pixel at a time.
    ///
    /// [`from_runs`]: VectorTiles::from_runs
    pub fn from_fn(size_px: [u32; 2], value: impl Fn(usize, usize) -> Vec3) -> VectorTiles {
        VectorTiles::from_runs(size_px, |x0, y, out| {
            for (k, o) in out.iter_mut().enumerate() {
                *o = value(x0 + k, y);
            }
        })
    }

    /// The field built from runs of at most [`TILE_PX`] pixels within one
    /// tile: `fill(x0, y, out)` writes pixels `x0..x0 + out.len()` of row
    /// `y` into `out` (which holds zeros: a run that does not move may be
    /// left as it is). Tile by tile, so a tile is stored from its first run
    /// that moves and still tiles cost neither memory nor writes. One
    /// thread (callers build their channels in parallel).
    pub fn from_runs(
        size_px: [u32; 2],
        mut fill: impl FnMut(usize, usize, &mut [Vec3]),
    ) -> VectorTiles {
        let mut field = VectorTiles::zeros(size_px);
        let [w, h] = size_px.map(|v| v as usize);
        // A tile is made whole in this buffer (in the cache), then stored
        // with one copy where it moves.
        let mut tile = [Vec3::ZERO; TILE_PIXELS];
        for ty in 0..h.div_ceil(TILE_PX) {
            for tx in 0..field.tiles_x {
                let n = TILE_PX.min(w - tx * TILE_PX);
                let mut moves = false;
                for dy in 0..TILE_PX.min(h - ty * TILE_PX) {
                    let run = &mut tile[dy * TILE_PX..dy * TILE_PX + n];
                    fill(tx * TILE_PX, ty * TILE_PX + dy, run);
                    moves = moves || run.iter().any(|v| *v != Vec3::ZERO);
                }
                if moves {
                    field.data.push(Box::new(tile));
                    field.slots[ty * field.tiles_x + tx] = field.data.len() as u32;
                }
                tile.fill(Vec3::ZERO);
            }
        }
        field
    }

    /// The field of `values`, one per pixel, row-major.
    ///
    /// # Panics
    /// Where `values` does not hold one vector per pixel of `size_px`.
    pub fn from_dense(size_px: [u32; 2], values: &[Vec3]) -> VectorTiles {
        let w = size_px[0] as usize;
        assert_eq!(
            values.len(),
            w * size_px[1] as usize,
            "one vector per pixel"
        );
        VectorTiles::from_fn(size_px, |x, y| values[y * w + x])
    }

    /// Every pixel holding `value`.
    pub fn uniform(size_px: [u32; 2], value: Vec3) -> VectorTiles {
        VectorTiles::from_fn(size_px, |_, _| value)
    }

    /// The frame's size, pixels.
    pub fn size_px(&self) -> [u32; 2] {
        self.size_px
    }

    /// The frame's pixel count.
    pub fn pixel_count(&self) -> usize {
        self.size_px[0] as usize * self.size_px[1] as usize
    }

    /// Tiles stored (those where something moves).
    pub fn stored_tiles(&self) -> usize {
        self.data.len()
    }

    /// Where pixel `(x, y)` lies in the tiles.
    #[inline]
    pub fn tiled_index_xy(&self, x: usize, y: usize) -> TiledIndex {
        let tile = (y / TILE_PX) * self.tiles_x + x / TILE_PX;
        (tile * TILE_PIXELS + (y % TILE_PX) * TILE_PX + x % TILE_PX) as u32
    }

    /// Where the pixel of row-major index `index` lies in the tiles.
    #[inline]
    pub fn tiled_index(&self, index: usize) -> TiledIndex {
        let w = (self.size_px[0] as usize).max(1);
        self.tiled_index_xy(index % w, index / w)
    }

    /// The vector at a [`TiledIndex`] of this field's frame.
    #[inline]
    pub fn at_tiled(&self, at: TiledIndex) -> Vec3 {
        match self.slots[at as usize / TILE_PIXELS] {
            STILL => Vec3::ZERO,
            slot => self.data[slot as usize - 1][at as usize % TILE_PIXELS],
        }
    }

    /// Whether anything moves in the tile of a [`TiledIndex`].
    #[inline]
    pub fn tile_moves(&self, at: TiledIndex) -> bool {
        self.slots[at as usize / TILE_PIXELS] != STILL
    }

    /// The vector of pixel `(x, y)`.
    #[inline]
    pub fn get(&self, x: usize, y: usize) -> Vec3 {
        self.at_tiled(self.tiled_index_xy(x, y))
    }

    /// The vector of the pixel of row-major index `index`.
    #[inline]
    pub fn at(&self, index: usize) -> Vec3 {
        self.at_tiled(self.tiled_index(index))
    }

    /// Pixels `x0..x0 + out.len()` of row `y`, written into `out`.
    pub fn row_into(&self, y: usize, x0: usize, out: &mut [Vec3]) {
        self.row_map_into(y, x0, out, |v| v);
    }

    /// The runs of pixels `x0..x0 + len` of row `y` that lie in one tile
    /// each: the tile's number, where the run starts in it, and the run's
    /// pixels as offsets from `x0`.
    /// (`tiles_x` tiles to a row of tiles).
    fn runs_of_row(
        tiles_x: usize,
        y: usize,
        x0: usize,
        len: usize,
    ) -> impl Iterator<Item = (usize, usize, std::ops::Range<usize>)> {
        let (ty, dy) = (y / TILE_PX, y % TILE_PX);
        let mut k = 0;
        std::iter::from_fn(move || {
            (k < len).then(|| {
                let x = x0 + k;
                let n = (TILE_PX - x % TILE_PX).min(len - k);
                let run = (
                    ty * tiles_x + x / TILE_PX,
                    dy * TILE_PX + x % TILE_PX,
                    k..k + n,
                );
                k += n;
                run
            })
        })
    }

    /// `f` of pixels `x0..x0 + out.len()` of row `y`, written into `out`
    /// (`f(ZERO)` where a tile is still).
    pub fn row_map_into<T: Copy>(&self, y: usize, x0: usize, out: &mut [T], f: impl Fn(Vec3) -> T) {
        let still = f(Vec3::ZERO);
        for (tile, start, run) in Self::runs_of_row(self.tiles_x, y, x0, out.len()) {
            let part = &mut out[run];
            match self.slots[tile] {
                STILL => part.fill(still),
                slot => {
                    let stored = &self.data[slot as usize - 1][start..start + part.len()];
                    for (o, v) in part.iter_mut().zip(stored) {
                        *o = f(*v);
                    }
                }
            }
        }
    }

    /// Sets pixels `x0..x0 + values.len()` of row `y` to `values`: a tile
    /// is stored only where one of them is not zero (or it was already).
    pub fn set_row(&mut self, y: usize, x0: usize, values: &[Vec3]) {
        for (tile, start, run) in Self::runs_of_row(self.tiles_x, y, x0, values.len()) {
            let part = &values[run];
            let slot = &mut self.slots[tile];
            if *slot == STILL && part.iter().any(|v| *v != Vec3::ZERO) {
                self.data.push(bytemuck::zeroed_box());
                *slot = self.data.len() as u32;
            }
            if *slot != STILL {
                self.data[*slot as usize - 1][start..start + part.len()].copy_from_slice(part);
            }
        }
    }

    /// Sets the vector of the pixel of row-major index `index`.
    pub fn set_at(&mut self, index: usize, value: Vec3) {
        let w = (self.size_px[0] as usize).max(1);
        self.set_row(index / w, index % w, &[value]);
    }

    /// Every pixel's vector, row-major.
    pub fn to_dense(&self) -> Vec<Vec3> {
        let [w, h] = self.size_px.map(|v| v as usize);
        let mut out = vec![Vec3::ZERO; w * h];
        for (y, row) in out.chunks_mut(w.max(1)).enumerate().take(h) {
            self.row_into(y, 0, row);
        }
        out
    }

    /// The stored tiles: the pixel `(x, y)` of their first vector, and
    /// their vectors (row-major, [`TILE_PX`] to a row, the part past the
    /// frame's edge zero). Every pixel outside them is zero.
    pub fn moving_tiles(&self) -> impl Iterator<Item = ([usize; 2], &Tile)> + '_ {
        self.slots
            .iter()
            .enumerate()
            .filter(|(_, &slot)| slot != STILL)
            .map(move |(tile, &slot)| {
                (
                    [
                        (tile % self.tiles_x) * TILE_PX,
                        (tile / self.tiles_x) * TILE_PX,
                    ],
                    &*self.data[slot as usize - 1],
                )
            })
    }

    /// The largest vector length.
    pub fn max_length(&self) -> f32 {
        self.data
            .iter()
            .flat_map(|tile| tile.iter())
            .map(|d| d.length_squared())
            .fold(0.0, f32::max)
            .sqrt()
    }

    /// Adds `other` (of the same frame size) pixel by pixel.
    ///
    /// # Panics
    /// Where the frames' sizes differ.
    pub fn add_assign(&mut self, other: &VectorTiles) {
        assert_eq!(self.size_px, other.size_px, "fields of one frame size");
        for (tile, &theirs) in other.slots.iter().enumerate() {
            if theirs == STILL {
                continue;
            }
            let theirs = &other.data[theirs as usize - 1];
            match self.slots[tile] {
                STILL => {
                    self.data.push(theirs.clone());
                    self.slots[tile] = self.data.len() as u32;
                }
                mine => {
                    for (a, b) in self.data[mine as usize - 1].iter_mut().zip(theirs.iter()) {
                        *a += *b;
                    }
                }
            }
        }
    }
}

impl VectorTiles {
    /// The vectors of the tile in `slot` (zeros for a still one).
    fn tile_in(&self, slot: u32) -> &Tile {
        const ZERO: Tile = [Vec3::ZERO; TILE_PIXELS];
        match slot {
            STILL => &ZERO,
            slot => &self.data[slot as usize - 1],
        }
    }
}

impl PartialEq for VectorTiles {
    fn eq(&self, other: &VectorTiles) -> bool {
        self.size_px == other.size_px
            && self
                .slots
                .iter()
                .zip(&other.slots)
                .all(|(&a, &b)| (a == STILL && b == STILL) || self.tile_in(a) == other.tile_in(b))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A 37×21 frame (not a whole number of tiles either way) where a few
    /// scattered pixels move.
    fn scattered() -> (Vec<Vec3>, [u32; 2]) {
        let size = [37u32, 21];
        let values = (0..37 * 21)
            .map(|i| {
                if i % 53 == 0 || (200..215).contains(&i) {
                    Vec3::new(i as f32, -0.5 * i as f32, 1.0)
                } else {
                    Vec3::ZERO
                }
            })
            .collect();
        (values, size)
    }

    #[test]
    fn dense_round_trip_and_lookups_agree() {
        let (values, size) = scattered();
        let field = VectorTiles::from_dense(size, &values);
        assert_eq!(field.to_dense(), values);
        for (i, v) in values.iter().enumerate() {
            assert_eq!(field.at(i), *v);
            assert_eq!(field.get(i % 37, i / 37), *v);
            assert_eq!(field.at_tiled(field.tiled_index(i)), *v);
        }
        // 3 × 2 tiles in the frame; the still ones are not stored.
        assert!(field.stored_tiles() < 6, "{}", field.stored_tiles());
        assert_eq!(VectorTiles::zeros(size).stored_tiles(), 0);
    }

    #[test]
    fn rows_written_and_read_back_match_a_dense_field() {
        let (values, size) = scattered();
        let mut field = VectorTiles::zeros(size);
        for (y, row) in values.chunks(37).enumerate() {
            // In two runs, as a reader of a data window gives them.
            field.set_row(y, 0, &row[..5]);
            field.set_row(y, 5, &row[5..]);
        }
        assert_eq!(field, VectorTiles::from_dense(size, &values));
        let mut out = vec![Vec3::NAN; 30];
        field.row_into(5, 7, &mut out);
        assert_eq!(out, values[5 * 37 + 7..5 * 37 + 37]);
        // Equality is by value, whatever tiles are stored.
        let mut stored_zero = VectorTiles::zeros(size);
        stored_zero.set_row(0, 0, &[Vec3::X]);
        stored_zero.set_row(0, 0, &[Vec3::ZERO]);
        assert_eq!(stored_zero.stored_tiles(), 1);
        assert_eq!(stored_zero, VectorTiles::zeros(size));
        assert_ne!(field, VectorTiles::zeros(size));
    }

    #[test]
    fn sums_by_pixel_and_reads_tiles() {
        let (values, size) = scattered();
        let mut total = VectorTiles::from_dense(size, &values);
        total.add_assign(&VectorTiles::uniform(size, Vec3::ONE));
        for (i, v) in values.iter().enumerate() {
            assert_eq!(total.at(i), *v + Vec3::ONE);
        }
        let longest = values.iter().map(|v| v.length()).fold(0.0, f32::max);
        assert_eq!(VectorTiles::from_dense(size, &values).max_length(), longest);
        let ones: usize = VectorTiles::uniform(size, Vec3::ONE)
            .moving_tiles()
            .map(|(_, tile)| tile.iter().filter(|v| **v == Vec3::ONE).count())
            .sum();
        assert_eq!(ones, 37 * 21);
    }

    proptest::proptest! {
        /// Any frame size, any scattering of moving pixels: tiles built from
        /// a dense field, or row runs written in any split, read back as it.
        #[test]
        fn tiles_hold_any_field(
            w in 1usize..40,
            h in 1usize..40,
            seed in proptest::collection::vec((0usize..1600, -3.0f32..3.0), 0..60),
            split in 0usize..40,
        ) {
            let mut values = vec![Vec3::ZERO; w * h];
            for (at, v) in seed {
                values[at % (w * h)] = Vec3::new(v, -v, 0.5 * v);
            }
            let size = [w as u32, h as u32];
            let field = VectorTiles::from_dense(size, &values);
            proptest::prop_assert_eq!(field.to_dense(), values.clone());
            let mut rows = VectorTiles::zeros(size);
            let cut = split.min(w);
            for (y, row) in values.chunks(w).enumerate() {
                rows.set_row(y, 0, &row[..cut]);
                rows.set_row(y, cut, &row[cut..]);
            }
            proptest::prop_assert!(rows == field);
            for (i, v) in values.iter().enumerate() {
                proptest::prop_assert_eq!(field.at(i), *v);
            }
            let mut out = vec![Vec3::NAN; w - cut];
            field.row_into(h - 1, cut, &mut out);
            proptest::prop_assert_eq!(&out[..], &values[(h - 1) * w + cut..]);
        }
    }
}
