//! Every file in `fuzz/regressions/` (seeds and inputs that once crashed a
//! reader) goes through every reader (meshes, AU CSV, ARKit weights and
//! live datagrams, maps, projects); each must return a result or an error,
//! never panic. Files whose name starts with `ok-` must read successfully.

use std::path::Path;

use movemap_io::{arkit_weights, au_csv, gltf, live, maps_exr, obj, ply, project_json};

#[test]
fn regression_inputs_never_panic() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../fuzz/regressions");
    let mut files: Vec<_> = std::fs::read_dir(&dir)
        .expect("fuzz/regressions exists")
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.is_file())
        .collect();
    files.sort();
    assert!(files.len() >= 4, "seeds are present");
    for path in files {
        let bytes = std::fs::read(&path).expect("read");
        let name = path
            .file_name()
            .and_then(|n| n.to_str())
            .unwrap_or_default();
        let results: [(&str, Result<usize, String>); 8] = [
            (
                "obj",
                obj::read_obj(&bytes, &path)
                    .map(|m| m.vertex_count())
                    .map_err(|e| e.to_string()),
            ),
            (
                "ply",
                ply::read_ply(&bytes, &path)
                    .map(|m| m.vertex_count())
                    .map_err(|e| e.to_string()),
            ),
            (
                "gltf",
                gltf::read_gltf(&bytes, &path, None)
                    .map(|m| m.vertex_count())
                    .map_err(|e| e.to_string()),
            ),
            (
                "csv",
                au_csv::read_au_csv(&bytes, &path, 30.0)
                    .map(|t| t.times_s.len())
                    .map_err(|e| e.to_string()),
            ),
            (
                "exr",
                maps_exr::decode_maps_exr(&bytes, &path)
                    .and_then(|(m, _)| {
                        maps_exr::decode_maps_reference(&bytes, &path).map(|r| (m, r))
                    })
                    .map(|(m, r)| m.channels.len() + r.map_or(0, |r| r.positions().len()))
                    .map_err(|e| e.to_string()),
            ),
            (
                "arkit",
                arkit_weights::read_weights(
                    &bytes,
                    &path,
                    None,
                    None,
                    arkit_weights::WeightScale::Auto,
                )
                .map(|t| t.times_s.len())
                .map_err(|e| e.to_string()),
            ),
            (
                "datagram",
                live::parse_live_link(&bytes)
                    .map(|p| p.shapes.len())
                    .or_else(|_| {
                        let mut n = 0;
                        live::parse_osc(&bytes, &mut |_, _| n += 1).map(|()| n)
                    })
                    .map_err(|e| e.to_string()),
            ),
            (
                "json",
                project_json::Project::parse(&bytes, &path)
                    .map(|p| p.weights.len())
                    .map_err(|e| e.to_string()),
            ),
        ];
        if let Some(format) = name
            .strip_prefix("ok-")
            .and_then(|n| n.split('.').next_back())
        {
            let format = if format == "glb" { "gltf" } else { format };
            let (_, result) = results
                .iter()
                .find(|(f, _)| *f == format)
                .expect("known extension");
            assert!(result.is_ok(), "{name}: {result:?}");
        }
    }
}
