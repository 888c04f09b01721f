//! `examples/custom_system.rs` tells a user to copy it into a crate of their own, which has
//! `sensitivity_tubes` and its normal dependencies but neither `examples/common` nor this
//! crate's dev-dependencies. Cargo compiles every example (`cargo build --examples`, and
//! `cargo test` before it runs any test), so the example's compiling against the public API
//! is checked there; this test checks that it needs nothing else a user would not have.

/// The example's source.
const SOURCE: &str = include_str!("../examples/custom_system.rs");
/// The manifest, for the list of dev-dependencies.
const MANIFEST: &str = include_str!("../Cargo.toml");

/// The package names of a `[section]` of the manifest (`name = ...` lines up to the next
/// section).
fn section(name: &str) -> Vec<String> {
    let header = format!("[{name}]");
    MANIFEST
        .lines()
        .skip_while(|l| l.trim() != header)
        .skip(1)
        .take_while(|l| !l.trim_start().starts_with('['))
        .filter_map(|l| l.split_once('=').map(|(k, _)| k.trim().to_string()))
        .filter(|k| !k.is_empty() && !k.starts_with('#'))
        .collect()
}

#[test]
fn custom_system_needs_only_the_public_api_and_normal_dependencies() {
    assert!(
        !SOURCE.contains("mod common") && !SOURCE.contains("common::"),
        "custom_system uses examples/common, which a user's crate does not have"
    );
    assert!(
        !SOURCE.contains("#[path"),
        "custom_system includes another file"
    );
    let normal = section("dependencies");
    let dev_only: Vec<String> = section("dev-dependencies")
        .into_iter()
        .filter(|d| !normal.contains(d))
        .collect();
    assert!(
        !dev_only.is_empty(),
        "the manifest's dev-dependencies were not read"
    );
    for dep in dev_only {
        let path = format!("{}::", dep.replace('-', "_"));
        assert!(
            !SOURCE.contains(&path),
            "custom_system uses the dev-dependency {dep}, which a user's crate does not have"
        );
    }
}
