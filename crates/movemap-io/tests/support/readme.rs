//! Figures in the README come from the tests that check them: a block
//! between `<!-- generated:NAME -->` and `<!-- /generated:NAME -->` is
//! written by the test that computes its figures (`MOVEMAP_UPDATE_DOCS=1`)
//! and otherwise compared with what it computes.

use std::path::Path;

/// Checks (or, with `MOVEMAP_UPDATE_DOCS=1`, rewrites) the README block `name`.
pub fn check_readme_block(name: &str, block: &str) {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../README.md");
    let readme = std::fs::read_to_string(&path).expect("README.md");
    let (open, close) = (
        format!("<!-- generated:{name} -->\n"),
        format!("<!-- /generated:{name} -->"),
    );
    let start = readme
        .find(&open)
        .unwrap_or_else(|| panic!("README.md has no block {open:?}"))
        + open.len();
    let end = start
        + readme[start..]
            .find(&close)
            .unwrap_or_else(|| panic!("README.md has no end {close:?}"));
    let block = format!("{}\n", block.trim_end());
    if std::env::var("MOVEMAP_UPDATE_DOCS").is_ok_and(|v| v == "1") {
        let updated = format!("{}{block}{}", &readme[..start], &readme[end..]);
        std::fs::write(&path, updated).expect("write README.md");
        return;
    }
    assert_eq!(
        &readme[start..end],
        block,
        "README.md's block {name} is stale: run with MOVEMAP_UPDATE_DOCS=1"
    );
}
