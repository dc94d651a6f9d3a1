use movemap_core::build::*;
use movemap_core::maps::project;
use std::path::Path;
fn main() {
    let mesh = movemap_io::read_mesh(Path::new("assets/ict/reference.glb")).unwrap();
    let name = std::env::args().nth(1).unwrap_or("jawOpen".into());
    let t = mesh.morph_targets().iter().position(|m| m.name == name).unwrap();
    let shapes = vec![(name.clone(), mesh.morph_target_positions(t).unwrap())];
    let built = build_reference_maps(&mesh, &shapes, &BuildOptions { channels: ChannelSelection::Shapes, ..Default::default() }).unwrap();
    let maps = &built.maps;
    let pts = project(&maps.frame, mesh.positions());
    let tol = 1.0 / maps.frame.px_per_unit();
    let mut rows = vec![];
    let mut used = vec![false; mesh.vertex_count()];
    for t in &built.triangles { for &v in t { used[v as usize] = true; } }
    for (v, p) in pts.iter().enumerate() {
        if !used[v] { continue; }
        let front = movemap_core::maps::sample_bilinear(maps.frame.size_px, &maps.covered, &maps.depth, p.truncate());
        let vis = front.is_some_and(|d| p.z as f64 >= d as f64 - tol);
        if !vis { continue; }
        let s = maps.sample(0, p.truncate()).unwrap_or_default();
        let tr = built.vertex_deltas[0][v];
        rows.push(((s - tr).length(), v, tr.length(), *p, front.unwrap()));
    }
    let tot: f32 = rows.iter().map(|r| r.2 * r.2).sum();
    rows.sort_by(|a, b| b.0.partial_cmp(&a.0).unwrap());
    let err: f32 = rows.iter().map(|r| r.0 * r.0).sum();
    println!("visible {} rel {:.4}", rows.len(), (err / tot).sqrt());
    let mut cum = 0.0;
    for (k, r) in rows.iter().take(40).enumerate() {
        cum += r.0 * r.0;
        println!("{k} v{} err {:.4} true {:.4} px ({:.1},{:.1}) z {:.3} front {:.3} cum {:.3}", r.1, r.0, r.2, r.3.x, r.3.y, r.3.z, r.4, cum / err);
    }
}
#[allow(dead_code)]
fn unused() {}
