//! The 3D viewport: a CPU rasteriser (perspective, z-buffer, Gouraud
//! shading, optional wireframe) that draws a mesh into an RGBA image, which
//! the UI shows as a texture. Measured faster here than GPU callbacks under
//! a software driver, and it shows up in headless snapshots (see
//! ARCHITECTURE.md). Triangles that face the camera are binned into bands
//! of rows, and the bands drawn, in parallel.
//!
//! Coordinates: model space is the mesh's own (x right, y up, z toward the
//! viewer in the frontal view); the camera orbits the mesh's bounding-box
//! centre; image pixels are row-major from the top-left.

use movemap_core::glam::{Mat4, Vec2, Vec3, Vec4Swizzles};
use rayon::prelude::*;

/// An orbit camera around a mesh.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Camera {
    /// Turn about the vertical axis, radians (0: frontal).
    pub yaw: f32,
    /// Tilt, radians (positive: from above).
    pub pitch: f32,
    /// Distance from the centre, in bounding radii.
    pub distance: f32,
    /// Pan of the look-at point, in bounding radii (x right, y up on screen).
    pub pan: Vec2,
}

impl Default for Camera {
    fn default() -> Self {
        Camera {
            yaw: 0.0,
            pitch: 0.0,
            distance: 3.2,
            pan: Vec2::ZERO,
        }
    }
}

impl Camera {
    /// Turns by a drag of `delta` pixels.
    pub fn orbit(&mut self, delta: Vec2) {
        self.yaw -= delta.x * 0.01;
        self.pitch = (self.pitch + delta.y * 0.01).clamp(-1.5, 1.5);
    }

    /// Pans by a drag of `delta` pixels in a view `height_px` high.
    pub fn pan_by(&mut self, delta: Vec2, height_px: f32) {
        let per_px = self.distance * 0.55 / height_px.max(1.0);
        self.pan += Vec2::new(-delta.x, delta.y) * per_px;
    }

    /// Zooms by a scroll of `amount` (positive: closer).
    pub fn zoom(&mut self, amount: f32) {
        self.distance = (self.distance * (-amount * 0.002).exp()).clamp(1.2, 20.0);
    }
}

/// Where the camera looks: the centre and radius of a mesh's bounding box.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Framing {
    /// Box centre, model units.
    pub centre: Vec3,
    /// Half the box diagonal, model units.
    pub radius: f32,
}

impl Framing {
    /// The framing of `positions` (a unit sphere at the origin when empty).
    pub fn of(positions: &[Vec3]) -> Framing {
        let (lo, hi) = positions.iter().fold(
            (Vec3::splat(f32::INFINITY), Vec3::splat(f32::NEG_INFINITY)),
            |(lo, hi), p| (lo.min(*p), hi.max(*p)),
        );
        if !(lo.is_finite() && hi.is_finite()) {
            return Framing {
                centre: Vec3::ZERO,
                radius: 1.0,
            };
        }
        Framing {
            centre: (lo + hi) * 0.5,
            radius: ((hi - lo).length() * 0.5).max(1e-6),
        }
    }
}

/// How to draw.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Style {
    /// Draw triangle edges over the shading.
    pub wireframe: bool,
    /// Surface colour.
    pub colour: [u8; 3],
    /// Skip triangles that face away from the camera: +1 for meshes whose
    /// triangles wind counter-clockwise seen from outside, −1 for the
    /// opposite, 0 to draw both sides (see [`outward_winding`]).
    pub cull: i8,
}

impl Default for Style {
    fn default() -> Self {
        Style {
            wireframe: false,
            colour: [222, 196, 178],
            cull: 0,
        }
    }
}

/// How a mesh's triangles wind seen from outside: +1 counter-clockwise, −1
/// clockwise, 0 when it cannot tell (a flat or mixed mesh). The sign of the
/// volume the triangles enclose about their centroid, which is positive when
/// the normals point away from it, for closed heads and open face masks alike.
pub fn outward_winding(positions: &[Vec3], triangles: &[[u32; 3]]) -> i8 {
    let framing = Framing::of(positions);
    let o = framing.centre;
    let volume: f64 = triangles
        .par_iter()
        .map(|t| {
            let [a, b, c] = t.map(|v| positions[v as usize] - o);
            a.dot(b.cross(c)) as f64
        })
        .sum();
    let scale = (framing.radius as f64).powi(3);
    if volume > 1e-3 * scale {
        1
    } else if volume < -1e-3 * scale {
        -1
    } else {
        0
    }
}

/// The camera's clip-from-model matrix for an image of `size_px`.
pub fn clip_from_model(camera: &Camera, framing: &Framing, size_px: [u32; 2]) -> Mat4 {
    let aspect = size_px[0] as f32 / size_px[1].max(1) as f32;
    let r = framing.radius;
    let dir = Vec3::new(
        camera.yaw.sin() * camera.pitch.cos(),
        camera.pitch.sin(),
        camera.yaw.cos() * camera.pitch.cos(),
    );
    let right = Vec3::Y.cross(dir).normalize_or(Vec3::X);
    let up = dir.cross(right);
    let target = framing.centre + (right * camera.pan.x + up * camera.pan.y) * r;
    let eye = target + dir * camera.distance * r;
    let view = movemap_core::glam::camera::rh::view::look_at_mat4(eye, target, up);
    let near = (camera.distance - 1.5).max(0.05) * r;
    let proj = movemap_core::glam::camera::rh::proj::opengl::perspective(
        30f32.to_radians(),
        aspect,
        near,
        (camera.distance + 2.0) * r,
    );
    proj * view
}

const BAND_ROWS: usize = 16;
const BACKGROUND_TOP: [u8; 3] = [58, 62, 70];
const BACKGROUND_BOTTOM: [u8; 3] = [28, 30, 34];

/// What is drawn: a mesh's positions and triangles (vertex ids).
#[derive(Clone, Copy, Debug)]
pub struct Scene<'a> {
    /// Vertex positions, model space.
    pub positions: &'a [Vec3],
    /// Triangles.
    pub triangles: &'a [[u32; 3]],
    /// Per-vertex colours (sRGB), in place of [`Style::colour`] (a
    /// character's materials).
    pub colours: Option<&'a [[u8; 3]]>,
}

/// Triangles are binned in this many runs of consecutive triangles, in
/// parallel; each band draws the runs' bins in order, so the picture is the
/// same as a serial binning's (a tie in depth goes to the earlier triangle).
const BIN_RUNS: usize = 8;

/// Reusable buffers of the rasteriser.
#[derive(Default)]
pub struct Rasteriser {
    screen: Vec<Vec3>,
    shade: Vec<f32>,
    normals: Vec<Vec3>,
    /// Per run of triangles ([`BIN_RUNS`]), per band of rows, the triangles
    /// that face the camera and reach into the band.
    bins: Vec<Vec<Vec<u32>>>,
}

/// The pixels `first..=end` whose centres (`i + 0.5`) lie in `lo..=hi`,
/// clamped to `0..=last` (empty when `first > end`): `(ceil(lo − ½),
/// floor(hi − ½))` without the library calls (the values are clamped at 0
/// first, where truncation is the floor). `lo` and `hi` finite.
fn pixel_span(lo: f32, hi: f32, last: usize) -> (usize, usize) {
    let lo = (lo - 0.5).clamp(0.0, last as f32 + 1.0);
    let first = lo as usize;
    let first = first + usize::from((first as f32) < lo);
    let hi = hi - 0.5;
    if hi < 0.0 {
        return (1, 0);
    }
    (first, (hi as usize).min(last))
}

impl Rasteriser {
    /// Draws `scene` into `rgba` (resized to `size_px`).
    pub fn draw(
        &mut self,
        scene: Scene,
        camera: &Camera,
        framing: &Framing,
        style: &Style,
        size_px: [u32; 2],
        rgba: &mut Vec<[u8; 4]>,
    ) {
        let Scene {
            positions,
            triangles,
            colours,
        } = scene;
        let colours = colours.filter(|c| c.len() == positions.len());
        let [w, h] = size_px.map(|s| s as usize);
        rgba.clear();
        rgba.resize(w * h, [0, 0, 0, 255]);
        if w == 0 || h == 0 {
            return;
        }
        let clip = clip_from_model(camera, framing, size_px);
        // Vertex normals (area-weighted), then per-vertex shading with a
        // headlight and a fill light, two-sided.
        self.normals.clear();
        self.normals.resize(positions.len(), Vec3::ZERO);
        for t in triangles {
            let [a, b, c] = t.map(|v| positions[v as usize]);
            let n = (b - a).cross(c - a);
            for &v in t {
                self.normals[v as usize] += n;
            }
        }
        let inverse_view = clip.inverse();
        let eye_dir = (inverse_view.project_point3(Vec3::new(0.0, 0.0, -1.0))
            - inverse_view.project_point3(Vec3::new(0.0, 0.0, 1.0)))
        .normalize_or(Vec3::Z);
        let fill = (eye_dir + Vec3::Y * 0.8).normalize_or(Vec3::Y);
        let normals = &self.normals;
        positions
            .par_iter()
            .zip(normals.par_iter())
            .map(|(p, n)| {
                let c = clip * p.extend(1.0);
                let ndc = c.xyz() / c.w;
                let screen = Vec3::new(
                    (ndc.x * 0.5 + 0.5) * w as f32,
                    (0.5 - ndc.y * 0.5) * h as f32,
                    ndc.z,
                );
                let n = n.normalize_or_zero();
                let shade = 0.16 + 0.7 * n.dot(eye_dir).abs() + 0.18 * n.dot(fill).max(0.0);
                (if c.w > 0.0 { screen } else { Vec3::NAN }, shade)
            })
            .unzip_into_vecs(&mut self.screen, &mut self.shade);

        let bands = h.div_ceil(BAND_ROWS);
        let screen = &self.screen;
        let cull = style.cull as f32;
        let run_len = triangles.len().div_ceil(BIN_RUNS).max(1);
        self.bins.resize_with(BIN_RUNS, Vec::new);
        self.bins
            .par_iter_mut()
            .enumerate()
            .for_each(|(run, bins)| {
                bins.resize_with(bands, Vec::new);
                bins.truncate(bands);
                for bin in bins.iter_mut() {
                    bin.clear();
                }
                let start = (run * run_len).min(triangles.len());
                let end = ((run + 1) * run_len).min(triangles.len());
                for (k, t) in triangles[start..end].iter().enumerate() {
                    let [a, b, c] = t.map(|v| screen[v as usize]);
                    if !(a.is_finite() && b.is_finite() && c.is_finite()) {
                        continue;
                    }
                    let area = (b.x - a.x) * (c.y - a.y) - (c.x - a.x) * (b.y - a.y);
                    // Screen y points down: a triangle facing the camera has a
                    // negative area when it winds counter-clockwise from outside.
                    if area.abs() < 1e-12 || area * cull > 0.0 {
                        continue;
                    }
                    let (y_lo, y_hi) =
                        pixel_span(a.y.min(b.y).min(c.y), a.y.max(b.y).max(c.y), h - 1);
                    let (x_lo, x_hi) =
                        pixel_span(a.x.min(b.x).min(c.x), a.x.max(b.x).max(c.x), w - 1);
                    if y_lo > y_hi || x_lo > x_hi {
                        continue;
                    }
                    for bin in &mut bins[y_lo / BAND_ROWS..=y_hi / BAND_ROWS] {
                        bin.push((start + k) as u32);
                    }
                }
            });
        let shade = &self.shade;
        let bins = &self.bins;
        let colour = style.colour.map(|c| c as f32);
        rgba.par_chunks_mut(w * BAND_ROWS)
            .enumerate()
            .for_each(|(band, pixels)| {
                let rows = pixels.len() / w;
                let y0 = band * BAND_ROWS;
                let mut depth = vec![f32::INFINITY; pixels.len()];
                let mut value = vec![f32::NAN; pixels.len()];
                let mut tint = vec![Vec3::ZERO; if colours.is_some() { pixels.len() } else { 0 }];
                for &k in bins.iter().flat_map(|run| &run[band]) {
                    let t = triangles[k as usize];
                    let [a, b, c] = t.map(|v| screen[v as usize]);
                    let area = (b.x - a.x) * (c.y - a.y) - (c.x - a.x) * (b.y - a.y);
                    let inv_area = 1.0 / area;
                    let [sa, sb, sc] = t.map(|v| shade[v as usize]);
                    let [ta, tb, tc] = match colours {
                        Some(c) => t.map(|v| Vec3::from(c[v as usize].map(f32::from))),
                        None => [Vec3::ZERO; 3],
                    };
                    // Distances to the edges for the wireframe: barycentric × 2A / |edge|.
                    let to_px = if style.wireframe {
                        [c - b, a - c, b - a].map(|e| area.abs() / e.truncate().length().max(1e-6))
                    } else {
                        [0.0; 3]
                    };
                    // The pixels whose centres lie in the triangle's bounds.
                    let (x_lo, x_hi) =
                        pixel_span(a.x.min(b.x).min(c.x), a.x.max(b.x).max(c.x), w - 1);
                    let (y_lo, y_hi) =
                        pixel_span(a.y.min(b.y).min(c.y), a.y.max(b.y).max(c.y), h - 1);
                    let (y_lo, y_hi) = (y_lo.max(y0), y_hi.min(y0 + rows - 1));
                    if x_lo > x_hi || y_lo > y_hi {
                        continue;
                    }
                    // Barycentrics are affine in the pixel position: step them.
                    let (x0, y0f) = (x_lo as f32 + 0.5, y_lo as f32 + 0.5);
                    let l0_at = ((b.x - x0) * (c.y - y0f) - (c.x - x0) * (b.y - y0f)) * inv_area;
                    let l1_at = ((c.x - x0) * (a.y - y0f) - (a.x - x0) * (c.y - y0f)) * inv_area;
                    let (l0_dx, l0_dy) = ((b.y - c.y) * inv_area, (c.x - b.x) * inv_area);
                    let (l1_dx, l1_dy) = ((c.y - a.y) * inv_area, (a.x - c.x) * inv_area);
                    for y in y_lo..=y_hi {
                        let dy = (y - y_lo) as f32;
                        let mut l0 = l0_at + l0_dy * dy;
                        let mut l1 = l1_at + l1_dy * dy;
                        let row = (y - y0) * w;
                        for x in x_lo..=x_hi {
                            let l2 = 1.0 - l0 - l1;
                            if l0 >= 0.0 && l1 >= 0.0 && l2 >= 0.0 {
                                let z = l0 * a.z + l1 * b.z + l2 * c.z;
                                let at = row + x;
                                if z < depth[at] && (-1.0..=1.0).contains(&z) {
                                    depth[at] = z;
                                    let s = l0 * sa + l1 * sb + l2 * sc;
                                    let near_edge = style.wireframe
                                        && (l0 * to_px[0]).min(l1 * to_px[1]).min(l2 * to_px[2])
                                            < 0.7;
                                    value[at] = if near_edge { -s } else { s };
                                    if colours.is_some() {
                                        tint[at] = l0 * ta + l1 * tb + l2 * tc;
                                    }
                                }
                            }
                            l0 += l0_dx;
                            l1 += l1_dx;
                        }
                    }
                }
                for (j, row) in pixels.chunks_mut(w).enumerate() {
                    let f = (y0 + j) as f32 / h as f32;
                    let bg: [u8; 3] = std::array::from_fn(|k| {
                        (BACKGROUND_TOP[k] as f32 * (1.0 - f) + BACKGROUND_BOTTOM[k] as f32 * f)
                            as u8
                    });
                    for (i, out) in row.iter_mut().enumerate() {
                        let v = value[j * w + i];
                        *out = if v.is_nan() {
                            [bg[0], bg[1], bg[2], 255]
                        } else if v < 0.0 {
                            let s = (-v * 0.45).min(1.0);
                            [
                                (40.0 * s) as u8 + 30,
                                (60.0 * s) as u8 + 40,
                                (90.0 * s) as u8 + 60,
                                255,
                            ]
                        } else {
                            let s = v.min(1.15);
                            let base = match colours {
                                Some(_) => tint[j * w + i].to_array(),
                                None => colour,
                            };
                            let c = base.map(|c| (c * s).min(255.0) as u8);
                            [c[0], c[1], c[2], 255]
                        };
                    }
                }
            });
    }
}

/// The drawn pixels as the image the UI uploads (they are opaque, so
/// premultiplied and unmultiplied alpha agree).
pub fn colour_image(rgba: &[[u8; 4]], size_px: [u32; 2]) -> egui::ColorImage {
    let pixels = rgba
        .par_iter()
        .map(|p| egui::Color32::from_rgba_premultiplied(p[0], p[1], p[2], p[3]))
        .collect();
    egui::ColorImage::new(size_px.map(|s| s as usize), pixels)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn quad() -> (Vec<Vec3>, Vec<[u32; 3]>) {
        (
            vec![
                Vec3::new(-1.0, -1.0, 0.0),
                Vec3::new(1.0, -1.0, 0.0),
                Vec3::new(1.0, 1.0, 0.0),
                Vec3::new(-1.0, 1.0, 0.0),
            ],
            vec![[0, 1, 2], [0, 2, 3]],
        )
    }

    fn scene<'a>(positions: &'a [Vec3], triangles: &'a [[u32; 3]]) -> Scene<'a> {
        Scene {
            positions,
            triangles,
            colours: None,
        }
    }

    fn covered(rgba: &[[u8; 4]]) -> usize {
        rgba.iter().filter(|p| p[0] > 100).count()
    }

    #[test]
    fn a_frontal_square_fills_the_expected_share_of_the_image() {
        let (p, t) = quad();
        let framing = Framing::of(&p);
        let mut raster = Rasteriser::default();
        let mut rgba = Vec::new();
        let size = [200, 200];
        raster.draw(
            scene(&p, &t),
            &Camera::default(),
            &framing,
            &Style::default(),
            size,
            &mut rgba,
        );
        // The square (side 2, radius √2) seen from 3.2·√2 at a 30° field of view:
        // its side covers 2 / (2 · d · tan 15°) of the height.
        let d = 3.2 * 2f32.sqrt();
        let side = 2.0 / (2.0 * d * 15f32.to_radians().tan()) * 200.0;
        let expected = side * side;
        let got = covered(&rgba) as f32;
        assert!(
            (got - expected).abs() < 0.03 * expected,
            "covered {got}, expected {expected}"
        );
        // Turned edge-on it almost vanishes; the wireframe draws its diagonal.
        let side_on = Camera {
            yaw: std::f32::consts::FRAC_PI_2,
            ..Camera::default()
        };
        raster.draw(
            scene(&p, &t),
            &side_on,
            &framing,
            &Style::default(),
            size,
            &mut rgba,
        );
        assert!(covered(&rgba) < 450);
        let wire = Style {
            wireframe: true,
            ..Style::default()
        };
        raster.draw(
            scene(&p, &t),
            &Camera::default(),
            &framing,
            &wire,
            size,
            &mut rgba,
        );
        let lines = rgba.iter().filter(|p| p[2] > p[0] && p[2] > 60).count() as f32;
        assert!(lines > side * 2.0, "edges drawn: {lines} px");
    }

    #[test]
    fn back_faces_are_culled_only_for_meshes_of_known_winding() {
        // A closed box wound counter-clockwise from outside.
        let mut p = Vec::new();
        for z in [-1.0, 1.0] {
            for (x, y) in [(-1.0, -1.0), (1.0, -1.0), (1.0, 1.0), (-1.0, 1.0)] {
                p.push(Vec3::new(x, y, z));
            }
        }
        let quads = [
            [4, 5, 6, 7],
            [3, 2, 1, 0],
            [0, 1, 5, 4],
            [2, 3, 7, 6],
            [1, 2, 6, 5],
            [3, 0, 4, 7],
        ];
        let t: Vec<[u32; 3]> = quads
            .iter()
            .flat_map(|q| [[q[0], q[1], q[2]], [q[0], q[2], q[3]]])
            .collect();
        assert_eq!(outward_winding(&p, &t), 1);
        let flipped: Vec<[u32; 3]> = t.iter().map(|t| [t[0], t[2], t[1]]).collect();
        assert_eq!(outward_winding(&p, &flipped), -1);
        let (flat, flat_t) = quad();
        assert_eq!(outward_winding(&flat, &flat_t), 0);
        // Culling does not change the picture of a closed, well-wound mesh.
        let framing = Framing::of(&p);
        let camera = Camera {
            yaw: 0.6,
            pitch: 0.4,
            ..Camera::default()
        };
        let mut raster = Rasteriser::default();
        let (mut both, mut culled, mut wrong) = (Vec::new(), Vec::new(), Vec::new());
        raster.draw(
            scene(&p, &t),
            &camera,
            &framing,
            &Style::default(),
            [120, 120],
            &mut both,
        );
        let style = Style {
            cull: 1,
            ..Style::default()
        };
        raster.draw(
            scene(&p, &t),
            &camera,
            &framing,
            &style,
            [120, 120],
            &mut culled,
        );
        assert_eq!(both, culled);
        // With the wrong sign the front faces go and the inside shows.
        let style = Style {
            cull: -1,
            ..Style::default()
        };
        raster.draw(
            scene(&p, &t),
            &camera,
            &framing,
            &style,
            [120, 120],
            &mut wrong,
        );
        assert_ne!(both, wrong);
    }

    #[test]
    fn a_span_holds_the_pixels_whose_centres_lie_in_the_bounds() {
        // Against the definition: pixel i is in when lo ≤ i + ½ ≤ hi.
        let last = 9;
        for lo10 in -30..130 {
            for width10 in 0..60 {
                let (lo, hi) = (lo10 as f32 / 10.0, (lo10 + width10) as f32 / 10.0);
                let expected: Vec<usize> = (0..=last)
                    .filter(|&i| lo <= i as f32 + 0.5 && i as f32 + 0.5 <= hi)
                    .collect();
                let (first, end) = pixel_span(lo, hi, last);
                let got: Vec<usize> = (first..=end).collect();
                assert_eq!(got, expected, "{lo}..={hi}");
            }
        }
        // A vertex near the camera's plane lands far off the image.
        assert_eq!(pixel_span(-1e30, 1e30, last), (0, last));
        let (first, end) = pixel_span(1e30, 2e30, last);
        assert!(first > end);
    }

    #[test]
    fn nearer_surfaces_hide_farther_ones() {
        let (mut p, mut t) = quad();
        // A second, smaller red-lit square behind the first: it must not show.
        p.extend(p.clone().iter().map(|q| *q * 0.5 - Vec3::Z));
        t.extend([[4, 5, 6], [4, 6, 7]]);
        let framing = Framing::of(&p);
        let mut raster = Rasteriser::default();
        let mut front = Vec::new();
        raster.draw(
            scene(&p[..4], &t[..2]),
            &Camera::default(),
            &framing,
            &Style::default(),
            [120, 120],
            &mut front,
        );
        let mut both = Vec::new();
        raster.draw(
            scene(&p, &t),
            &Camera::default(),
            &framing,
            &Style::default(),
            [120, 120],
            &mut both,
        );
        assert_eq!(front, both);
    }
}
