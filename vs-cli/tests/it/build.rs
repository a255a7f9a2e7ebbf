//! The README's two commands share one build: `cargo run -p vs-cli` must resolve every
//! dependency it shares with `cargo test --workspace` with the same cargo features,
//! or the second command rebuilds that dependency and everything above it.

use std::collections::BTreeMap;
use std::process::Command;

/// `cargo tree` lines `name vX.Y.Z [features]` → features, for `args`, over the
/// dependency `edges`.
fn resolved(args: &[&str], edges: &str) -> BTreeMap<String, String> {
    let out = Command::new(env!("CARGO"))
        .args(["tree", "--offline", "--locked", "--prefix", "none"])
        .args(["-e", edges, "-f", "{p}|{f}"])
        .args(args)
        .current_dir(crate::ROOT)
        .output()
        .expect("cargo runs");
    assert!(
        out.status.success(),
        "cargo tree {args:?}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = String::from_utf8_lossy(&out.stdout).into_owned();
    let mut map = BTreeMap::new();
    for line in text.lines() {
        let line = line.trim_end_matches(" (*)");
        if let Some((pkg, features)) = line.split_once('|') {
            // `{p}` is `name vX.Y.Z` (+ ` (proc-macro)` and/or ` (/path)`).
            let key: Vec<&str> = pkg.split_whitespace().take(2).collect();
            map.insert(key.join(" "), features.trim().to_string());
        }
    }
    map
}

#[test]
fn the_readme_commands_resolve_shared_dependencies_alike() {
    // What the first command builds (no dev-dependencies), as resolver 1 resolves it
    // (the selected package's dev-dependencies count), and what the tests build.
    let cli = resolved(&["-p", "vs-cli"], "normal,build");
    let all = resolved(&["--workspace"], "normal,build,dev");
    assert!(cli.len() > 50, "too few packages parsed: {cli:?}");
    let differ: Vec<String> = cli
        .iter()
        .filter_map(|(pkg, f)| {
            let g = all.get(pkg)?;
            (g != f).then(|| format!("{pkg}: `cargo run -p vs-cli` [{f}], workspace [{g}]"))
        })
        .collect();
    assert!(
        differ.is_empty(),
        "these dependencies are built twice by the README's two commands (enable the same \
         features in vs-cli/Cargo.toml):\n{}",
        differ.join("\n")
    );
}

/// The usage error of a subcommand called without its argument (clap's text, as a user
/// sees it; a change of the CLI's surface shows up here).
#[test]
fn sim_without_a_scenario_prints_its_usage() {
    let (ok, out, err) = crate::vs_at_root(&["sim"]);
    assert!(!ok && out.is_empty(), "{out}");
    insta::assert_snapshot!(err);
}
