//! The evaluation people of issue 17 (`assets/eval/people.json`, `people.bin`,
//! made by `scripts/make_eval_people.py`) and the re-tessellations that give
//! each one a topology of its own with exact truth.
//!
//! Every vertex of a re-tessellated person is a point of the person's skin
//! surface in ICT's topology: a triangle of it and barycentric weights. Its
//! position and its true movement per channel are those weights applied to
//! the triangle's corners, exactly (ICT's expressions are additive deltas, so
//! a person's movement at a surface point is ICT's movement there).

use std::collections::{BTreeSet, BinaryHeap, HashMap, HashSet};
use std::path::Path;

use movemap_core::glam::Vec3;
use movemap_core::rig::surface::SurfaceLookup;

/// A person as the manifest describes it.
pub struct Person {
    pub name: String,
    /// `dev` (tuned on) or `test` (never tuned on).
    pub half: String,
    pub kind: String,
    pub scale: f32,
    pub tessellation: Tessellate,
    pub unit: movemap_core::LengthUnit,
    pub rotation_deg: [f32; 3],
    pub offset_mm: [f32; 3],
    pub noise_mm: f32,
    pub noise_seed: u64,
    /// Per skin vertex, the delta from ICT's neutral, in cm.
    pub deltas_cm: Vec<Vec3>,
}

/// How a person is re-tessellated.
#[derive(Clone, Debug)]
pub enum Tessellate {
    /// Every triangle split into k² on its plane.
    Split(u32),
    /// A vertex at the middle of each edge (the first evaluation's).
    Midpoint,
    /// Quadric edge collapses (meshoptimizer's simplifier) to about this
    /// many vertices, then two steps of tangential relaxation, each vertex
    /// put back on the surface.
    Decimate(usize),
    /// Regions grown over the surface from seeds a grid cell (mm) apart
    /// (approximated centroidal Voronoi, as ACVD): a vertex at each region's
    /// centroid on the surface, a triangle where three regions meet.
    Cluster(f32),
}

impl Tessellate {
    /// A short description for the tables.
    pub fn describe(&self) -> String {
        match self {
            Tessellate::Split(k) => format!("split {k}²"),
            Tessellate::Midpoint => "edge midpoints".into(),
            Tessellate::Decimate(n) => format!("quadric decimation to {n}, relaxed"),
            Tessellate::Cluster(mm) => format!("surface clustering, {mm} mm cells"),
        }
    }
}

/// Reads the manifest and the deltas.
pub fn read_people(root: &Path) -> Vec<Person> {
    let manifest: serde_json::Value = serde_json::from_slice(
        &std::fs::read(root.join("assets/eval/people.json")).expect("people.json"),
    )
    .expect("json");
    let vertices = manifest["vertices"].as_u64().expect("vertices") as usize;
    let bytes = std::fs::read(root.join("assets/eval/people.bin")).expect("people.bin");
    let people = manifest["people"].as_array().expect("people");
    assert_eq!(bytes.len(), people.len() * vertices * 6, "people.bin size");
    let f = |v: &serde_json::Value| v.as_f64().expect("number") as f32;
    let triple = |v: &serde_json::Value| -> [f32; 3] {
        let a = v.as_array().expect("triple");
        [f(&a[0]), f(&a[1]), f(&a[2])]
    };
    people
        .iter()
        .enumerate()
        .map(|(k, p)| {
            let at = k * vertices * 6;
            let deltas_cm = (0..vertices)
                .map(|v| {
                    let c = |a: usize| {
                        let i = at + v * 6 + a * 2;
                        i16::from_le_bytes([bytes[i], bytes[i + 1]]) as f32 / 1000.0
                    };
                    Vec3::new(c(0), c(1), c(2))
                })
                .collect();
            let t = &p["tessellation"];
            let tessellation = match t["kind"].as_str().expect("kind") {
                "split" => Tessellate::Split(t["k"].as_u64().expect("k") as u32),
                "midpoint" => Tessellate::Midpoint,
                "decimate" => Tessellate::Decimate(t["vertices"].as_u64().expect("n") as usize),
                "cluster" => Tessellate::Cluster(f(&t["cell_mm"])),
                other => panic!("tessellation {other}"),
            };
            Person {
                name: p["name"].as_str().expect("name").into(),
                half: p["half"].as_str().expect("half").into(),
                kind: p["kind"].as_str().expect("kind").into(),
                scale: f(&p["scale"]),
                tessellation,
                unit: p["unit"]
                    .as_str()
                    .expect("unit")
                    .parse()
                    .expect("a length unit"),
                rotation_deg: triple(&p["rotation_deg"]),
                offset_mm: triple(&p["offset"]),
                noise_mm: f(&p["noise_mm"]),
                noise_seed: p["noise_seed"].as_u64().expect("seed"),
                deltas_cm,
            }
        })
        .collect()
}

/// A re-tessellation: per new vertex a point of the original surface.
pub struct Tessellation {
    /// Per vertex: the original triangle and barycentric weights on it.
    pub points: Vec<(u32, [f32; 3])>,
    /// Triangles over the new vertices (the original's winding).
    pub triangles: Vec<[u32; 3]>,
}

impl Tessellation {
    /// Per-vertex `values` of the original mesh at the new vertices.
    pub fn at(&self, triangles: &[[u32; 3]], values: &[Vec3]) -> Vec<Vec3> {
        self.points
            .iter()
            .map(|&(t, w)| {
                let [a, b, c] = triangles[t as usize];
                values[a as usize] * w[0] + values[b as usize] * w[1] + values[c as usize] * w[2]
            })
            .collect()
    }
}

/// The triangle and weights of original vertex `v` (any triangle around it).
fn corner_point(triangles: &[[u32; 3]], around: &[Vec<u32>], v: u32) -> (u32, [f32; 3]) {
    let t = around[v as usize][0];
    let mut w = [0.0; 3];
    let k = triangles[t as usize]
        .iter()
        .position(|&c| c == v)
        .expect("a corner");
    w[k] = 1.0;
    (t, w)
}

fn triangles_around(vertex_count: usize, triangles: &[[u32; 3]]) -> Vec<Vec<u32>> {
    let mut around = vec![Vec::new(); vertex_count];
    for (t, tri) in triangles.iter().enumerate() {
        for &v in tri {
            around[v as usize].push(t as u32);
        }
    }
    around
}

/// Re-tessellates the surface (`positions`, `triangles`; `unit_per_mm`
/// model units per millimetre).
pub fn tessellate(
    how: &Tessellate,
    positions: &[Vec3],
    triangles: &[[u32; 3]],
    unit_per_mm: f32,
) -> Tessellation {
    match how {
        Tessellate::Split(k) => split(triangles, *k),
        Tessellate::Midpoint => midpoints(positions.len(), triangles),
        Tessellate::Decimate(n) => decimate(positions, triangles, *n),
        Tessellate::Cluster(mm) => cluster(positions, triangles, mm * unit_per_mm),
    }
}

fn split(triangles: &[[u32; 3]], k: u32) -> Tessellation {
    let mut index: HashMap<[(u32, u32); 3], u32> = HashMap::new();
    let mut points = Vec::new();
    let mut out = Vec::new();
    for (t, &[a, b, c]) in triangles.iter().enumerate() {
        let mut id = |i: u32, j: u32| -> u32 {
            let mut key =
                [(a, k - i - j), (b, i), (c, j)]
                    .map(|(v, w)| if w == 0 { (u32::MAX, 0) } else { (v, w) });
            key.sort();
            *index.entry(key).or_insert_with(|| {
                let kf = k as f32;
                points.push((
                    t as u32,
                    [(k - i - j) as f32 / kf, i as f32 / kf, j as f32 / kf],
                ));
                (points.len() - 1) as u32
            })
        };
        for i in 0..k {
            for j in 0..k - i {
                out.push([id(i, j), id(i + 1, j), id(i, j + 1)]);
                if i + j + 1 < k {
                    out.push([id(i + 1, j), id(i + 1, j + 1), id(i, j + 1)]);
                }
            }
        }
    }
    Tessellation {
        points,
        triangles: out,
    }
}

#[path = "midpoint.rs"]
mod midpoint;

fn midpoints(vertex_count: usize, triangles: &[[u32; 3]]) -> Tessellation {
    let remesh = midpoint::midpoint_mesh(vertex_count, triangles);
    let mut edge_triangle: HashMap<[u32; 2], u32> = HashMap::new();
    for (t, &[a, b, c]) in triangles.iter().enumerate() {
        for (p, q) in [(a, b), (b, c), (c, a)] {
            edge_triangle
                .entry([p.min(q), p.max(q)])
                .or_insert(t as u32);
        }
    }
    let points = remesh
        .edges
        .iter()
        .map(|e| {
            let t = edge_triangle[e];
            let w = triangles[t as usize].map(|v| if e.contains(&v) { 0.5 } else { 0.0 });
            (t, w)
        })
        .collect();
    Tessellation {
        points,
        triangles: remesh.triangles,
    }
}

/// Drops vertices no triangle uses and renumbers.
fn compact(points: Vec<(u32, [f32; 3])>, triangles: Vec<[u32; 3]>) -> Tessellation {
    let mut new_id = vec![u32::MAX; points.len()];
    let mut kept = Vec::new();
    let triangles = triangles
        .iter()
        .map(|t| {
            t.map(|v| {
                if new_id[v as usize] == u32::MAX {
                    new_id[v as usize] = kept.len() as u32;
                    kept.push(points[v as usize]);
                }
                new_id[v as usize]
            })
        })
        .collect();
    Tessellation {
        points: kept,
        triangles,
    }
}

fn area_normals(positions: &[Vec3], triangles: &[[u32; 3]]) -> Vec<Vec3> {
    let mut normals = vec![Vec3::ZERO; positions.len()];
    for &[a, b, c] in triangles {
        let n = (positions[b as usize] - positions[a as usize])
            .cross(positions[c as usize] - positions[a as usize]);
        for v in [a, b, c] {
            normals[v as usize] += n;
        }
    }
    normals.iter().map(|n| n.normalize_or_zero()).collect()
}

fn decimate(positions: &[Vec3], triangles: &[[u32; 3]], vertices: usize) -> Tessellation {
    let indices: Vec<u32> = triangles.iter().flatten().copied().collect();
    let verts: Vec<[f32; 3]> = positions.iter().map(|p| p.to_array()).collect();
    let mut destination = vec![0u32; indices.len()];
    // About two triangles a vertex on a closed-ish surface.
    let target = (vertices * 2 * 3).min(indices.len());
    let n = meshopt_rs::simplify::simplify(&mut destination, &indices, &verts, target, 1.0);
    let kept: Vec<[u32; 3]> = destination[..n]
        .chunks_exact(3)
        .map(|t| [t[0], t[1], t[2]])
        .collect();
    let around = triangles_around(positions.len(), triangles);
    let points: Vec<(u32, [f32; 3])> = (0..positions.len() as u32)
        .map(|v| {
            if around[v as usize].is_empty() {
                (0, [1.0, 0.0, 0.0])
            } else {
                corner_point(triangles, &around, v)
            }
        })
        .collect();
    let mut mesh = compact(points, kept);
    relax(&mut mesh, positions, triangles, 2);
    mesh
}

/// Tangential relaxation: each inner vertex moved to the mean of its
/// neighbours and put back on the original surface (the closest point whose
/// normal agrees with the vertex's), `steps` times. Border vertices stay.
fn relax(mesh: &mut Tessellation, positions: &[Vec3], triangles: &[[u32; 3]], steps: usize) {
    let extent = positions.iter().fold(
        (Vec3::splat(f32::MAX), Vec3::splat(f32::MIN)),
        |(lo, hi), p| (lo.min(*p), hi.max(*p)),
    );
    let size = (extent.1 - extent.0).max_element();
    let lookup = SurfaceLookup::new(positions, triangles, size / 200.0);
    let n = mesh.points.len();
    // Ordered sets: the mean below sums in the same order in every run.
    let mut neighbours: Vec<BTreeSet<u32>> = vec![BTreeSet::new(); n];
    let mut edge_uses: HashMap<[u32; 2], u32> = HashMap::new();
    for &[a, b, c] in &mesh.triangles {
        for (p, q) in [(a, b), (b, c), (c, a)] {
            neighbours[p as usize].insert(q);
            neighbours[q as usize].insert(p);
            *edge_uses.entry([p.min(q), p.max(q)]).or_default() += 1;
        }
    }
    let mut border = vec![false; n];
    for (e, uses) in &edge_uses {
        if *uses != 2 {
            border[e[0] as usize] = true;
            border[e[1] as usize] = true;
        }
    }
    for _ in 0..steps {
        let at = mesh.at(triangles, positions);
        let normals = area_normals(&at, &mesh.triangles);
        let moved: Vec<(u32, [f32; 3])> = (0..n)
            .map(|v| {
                if border[v] || neighbours[v].is_empty() {
                    return mesh.points[v];
                }
                let mean = neighbours[v].iter().map(|&u| at[u as usize]).sum::<Vec3>()
                    / neighbours[v].len() as f32;
                let reach = (mean - at[v]).length() * 2.0 + size * 1e-4;
                match lookup.closest(mean, normals[v], reach, 0.5) {
                    Some(p) => (p.triangle, p.weights),
                    None => mesh.points[v],
                }
            })
            .collect();
        mesh.points = moved;
    }
}

/// A vertex queued at a distance from a region's seed (smallest first).
struct Queued(f32, u32, u32);
impl PartialEq for Queued {
    fn eq(&self, other: &Self) -> bool {
        self.0 == other.0
    }
}
impl Eq for Queued {}
impl PartialOrd for Queued {
    fn partial_cmp(&self, other: &Self) -> Option<std::cmp::Ordering> {
        Some(self.cmp(other))
    }
}
impl Ord for Queued {
    fn cmp(&self, other: &Self) -> std::cmp::Ordering {
        other.0.total_cmp(&self.0)
    }
}

fn cluster(positions: &[Vec3], triangles: &[[u32; 3]], cell: f32) -> Tessellation {
    // Seeds: per grid cell holding vertices, the vertex nearest its centre.
    let around = triangles_around(positions.len(), triangles);
    let mut seeds: HashMap<[i32; 3], (f32, u32)> = HashMap::new();
    for (v, p) in positions.iter().enumerate() {
        if around[v].is_empty() {
            continue;
        }
        let key = (*p / cell).floor().as_ivec3();
        let centre = (key.as_vec3() + 0.5) * cell;
        let d = (*p - centre).length();
        let e = seeds.entry(key.to_array()).or_insert((f32::MAX, 0));
        if d < e.0 {
            *e = (d, v as u32);
        }
    }
    let mut seed_list: Vec<u32> = seeds.values().map(|s| s.1).collect();
    seed_list.sort();
    // Regions: nearest seed along the surface's edges.
    let mut neighbours: Vec<Vec<u32>> = vec![Vec::new(); positions.len()];
    for &[a, b, c] in triangles {
        for (p, q) in [(a, b), (b, c), (c, a)] {
            neighbours[p as usize].push(q);
            neighbours[q as usize].push(p);
        }
    }
    let mut label = vec![u32::MAX; positions.len()];
    let mut distance = vec![f32::MAX; positions.len()];
    let mut queue = BinaryHeap::new();
    for (r, &s) in seed_list.iter().enumerate() {
        distance[s as usize] = 0.0;
        queue.push(Queued(0.0, s, r as u32));
    }
    while let Some(Queued(d, v, r)) = queue.pop() {
        if label[v as usize] != u32::MAX {
            continue;
        }
        label[v as usize] = r;
        for &u in &neighbours[v as usize] {
            let du = d + (positions[u as usize] - positions[v as usize]).length();
            if du < distance[u as usize] {
                distance[u as usize] = du;
                queue.push(Queued(du, u, r));
            }
        }
    }
    // Each region's area-weighted centroid and normal, put on the surface.
    let regions = seed_list.len();
    let mut centroid = vec![Vec3::ZERO; regions];
    let mut weight = vec![0.0f32; regions];
    let mut normal = vec![Vec3::ZERO; regions];
    for &[a, b, c] in triangles {
        let (pa, pb, pc) = (
            positions[a as usize],
            positions[b as usize],
            positions[c as usize],
        );
        let n = (pb - pa).cross(pc - pa);
        let area = n.length() / 6.0;
        for (v, p) in [(a, pa), (b, pb), (c, pc)] {
            let r = label[v as usize] as usize;
            centroid[r] += p * area;
            weight[r] += area;
            normal[r] += n;
        }
    }
    let lookup = SurfaceLookup::new(positions, triangles, cell / 2.0);
    let points: Vec<(u32, [f32; 3])> = (0..regions)
        .map(|r| {
            let seed = seed_list[r];
            let at = centroid[r] / weight[r].max(f32::MIN_POSITIVE);
            match lookup.closest(at, normal[r].normalize_or_zero(), cell * 2.0, 0.5) {
                Some(p) if weight[r] > 0.0 => (p.triangle, p.weights),
                _ => corner_point(triangles, &around, seed),
            }
        })
        .collect();
    // A triangle where three regions meet.
    let mut seen = HashSet::new();
    let mut out = Vec::new();
    for t in triangles {
        let l = t.map(|v| label[v as usize]);
        if l[0] == l[1] || l[1] == l[2] || l[0] == l[2] {
            continue;
        }
        let mut key = l;
        key.sort();
        if seen.insert(key) {
            out.push(l);
        }
    }
    compact(points, out)
}

/// A rotation by yaw (about y), pitch (about x) and roll (about z), degrees,
/// applied in that order.
pub fn rotation(deg: [f32; 3]) -> movemap_core::glam::Mat3 {
    use movemap_core::glam::Mat3;
    let [yaw, pitch, roll] = deg.map(f32::to_radians);
    Mat3::from_rotation_z(roll) * Mat3::from_rotation_x(pitch) * Mat3::from_rotation_y(yaw)
}

/// Gaussian noise, deterministic per seed (xorshift and Box–Muller).
pub fn noise(seed: u64, count: usize, sigma: f32) -> Vec<Vec3> {
    let mut state = seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) | 1;
    let mut uniform = || {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        ((state >> 11) as f64 + 0.5) / (1u64 << 53) as f64
    };
    let mut gauss = || {
        let (u, v) = (uniform(), uniform());
        ((-2.0 * u.ln()).sqrt() * (std::f64::consts::TAU * v).cos()) as f32
    };
    (0..count)
        .map(|_| Vec3::new(gauss(), gauss(), gauss()) * sigma)
        .collect()
}
