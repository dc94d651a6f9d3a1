use std::path::Path;
use std::time::Instant;
use movemap_io::maps_exr::*;
fn main() {
    let path = std::env::args().nth(1).unwrap();
    let t = Instant::now();
    let (maps, _h, reference) = read_maps_exr_with_reference(Path::new(&path)).unwrap();
    println!("read with reference {:.0} ms", t.elapsed().as_secs_f64() * 1e3);
    let t = Instant::now();
    let _ = read_maps_exr(Path::new(&path)).unwrap();
    println!("read maps only {:.0} ms", t.elapsed().as_secs_f64() * 1e3);
    if std::env::args().nth(2).as_deref() == Some("w") {
        for _ in 0..8 {
            let t = Instant::now();
            let b = encode_maps_exr_with(&maps, reference.as_ref(), serde_json::Value::Null, Precision::Half, Path::new("x")).unwrap();
            println!("encode {:.0} ms {}", t.elapsed().as_secs_f64() * 1e3, b.len());
        }
        return;
    }
    if std::env::args().nth(2).is_some() {
        for _ in 0..5 {
            let t = Instant::now();
            let _ = read_maps_exr(Path::new(&path)).unwrap();
            println!("read maps only {:.0} ms", t.elapsed().as_secs_f64() * 1e3);
        }
        return;
    }
    for p in [Precision::Half, Precision::Float] {
        for _ in 0..2 {
            let t = Instant::now();
            let b = encode_maps_exr_with(&maps, reference.as_ref(), serde_json::Value::Null, p, Path::new("x")).unwrap();
            let te = t.elapsed();
            let t = Instant::now();
            write_maps_exr_with(Path::new("/tmp/x.exr"), &maps, reference.as_ref(), serde_json::Value::Null, p).unwrap();
            println!("{p:?}: encode {:.0} ms ({:.1} MB), write file {:.0} ms", te.as_secs_f64() * 1e3, b.len() as f64 / 1e6, t.elapsed().as_secs_f64() * 1e3);
        }
    }
}
#[allow(dead_code)]
fn unused() {}
