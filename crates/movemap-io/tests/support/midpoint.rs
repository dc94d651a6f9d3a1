//! The midpoint re-tessellation shared by the rig evaluation and the rig benchmark.

use std::collections::HashMap;

/// The midpoint re-tessellation of a triangle mesh.
pub struct Midpoints {
    /// Per new vertex, the ICT edge (a < b) it halves.
    pub edges: Vec<[u32; 2]>,
    /// Triangles over the new vertices.
    pub triangles: Vec<[u32; 3]>,
}

/// Every edge becomes a vertex at its midpoint; faces: the midpoint triangle
/// of each triangle and the ring of midpoints around each vertex.
pub fn midpoint_mesh(vertex_count: usize, triangles: &[[u32; 3]]) -> Midpoints {
    let mut index: HashMap<[u32; 2], u32> = HashMap::new();
    let mut edges = Vec::new();
    let mut mid = |a: u32, b: u32| -> u32 {
        let key = [a.min(b), a.max(b)];
        *index.entry(key).or_insert_with(|| {
            edges.push(key);
            (edges.len() - 1) as u32
        })
    };
    let mut out = Vec::new();
    // Per ICT vertex: the links x → y of the triangles (v, x, y) around it.
    let mut links: Vec<Vec<(u32, u32)>> = vec![Vec::new(); vertex_count];
    for &[a, b, c] in triangles {
        out.push([mid(a, b), mid(b, c), mid(c, a)]);
        links[a as usize].push((b, c));
        links[b as usize].push((c, a));
        links[c as usize].push((a, b));
    }
    for (v, link) in links.iter().enumerate() {
        if link.len() < 2 {
            continue;
        }
        // Chain the links into one fan (open at a boundary).
        let next: HashMap<u32, u32> = link.iter().copied().collect();
        if next.len() != link.len() {
            continue; // not a manifold fan
        }
        let targets: std::collections::HashSet<u32> = link.iter().map(|l| l.1).collect();
        let start = link
            .iter()
            .map(|l| l.0)
            .find(|x| !targets.contains(x))
            .unwrap_or(link[0].0);
        let mut ring = vec![start];
        while let Some(&y) = next.get(ring.last().expect("non-empty")) {
            if y == start || ring.len() > link.len() {
                break;
            }
            ring.push(y);
        }
        let ring: Vec<u32> = ring.iter().map(|&x| mid(v as u32, x)).collect();
        for k in 1..ring.len() - 1 {
            out.push([ring[0], ring[k], ring[k + 1]]);
        }
    }
    Midpoints {
        edges,
        triangles: out,
    }
}
