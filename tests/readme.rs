//! The README's and docs/' model snippets run as written: each ```toml fence is a whole
//! model, saved to a file and run by the CLI, as a reader would. A snippet that does not
//! run (an unconnected input, a renamed parameter) fails here, not for the reader.

mod common;

use std::path::{Path, PathBuf};
use std::process::Command;

/// The ```toml fences of a Markdown file, with their line numbers; a fence inside a list
/// item is indented, and loses its indentation here.
fn toml_snippets(path: &Path) -> Vec<(usize, String)> {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let mut snippets = Vec::new();
    let mut open: Option<(usize, usize, String)> = None;
    for (i, line) in text.lines().enumerate() {
        let trimmed = line.trim_start();
        let indent = line.len() - trimmed.len();
        match &mut open {
            None if trimmed == "```toml" => open = Some((i + 1, indent, String::new())),
            Some((start, _, body)) if trimmed == "```" => {
                snippets.push((*start, std::mem::take(body)));
                open = None;
            }
            Some((_, indent, body)) => {
                body.push_str(line.get(*indent..).unwrap_or("").trim_end());
                body.push('\n');
            }
            None => {}
        }
    }
    assert!(open.is_none(), "{}: a ```toml fence is not closed", path.display());
    snippets
}

fn documents() -> Vec<PathBuf> {
    let root = common::repo_root();
    let mut docs = vec![root.join("README.md")];
    let mut in_docs: Vec<PathBuf> = std::fs::read_dir(root.join("docs"))
        .expect("docs/")
        .flatten()
        .map(|e| e.path())
        .filter(|p| p.extension().is_some_and(|e| e == "md"))
        .collect();
    in_docs.sort();
    docs.extend(in_docs);
    docs
}

#[test]
fn every_model_snippet_in_the_readme_and_docs_runs_as_written() {
    let dir = common::Scratch::new("readme");
    let mut ran = 0;
    for doc in documents() {
        let name = doc.file_name().unwrap().to_string_lossy().into_owned();
        for (line, snippet) in toml_snippets(&doc) {
            let model = dir.join(format!("{name}-{line}.toml"));
            std::fs::write(&model, &snippet).unwrap();
            let csv = dir.join(format!("{name}-{line}.csv"));
            let out = Command::new(env!("CARGO_BIN_EXE_blocksim"))
                .args(["run", model.to_str().unwrap(), "--csv", csv.to_str().unwrap(), "--quiet"])
                .env("NO_COLOR", "1")
                .output()
                .expect("run blocksim");
            let stderr = String::from_utf8_lossy(&out.stderr);
            assert!(out.status.success(), "{name}:{line}: the snippet does not run:\n{stderr}\n{snippet}");
            assert!(stderr.is_empty(), "{name}:{line}: the snippet runs with messages:\n{stderr}");
            ran += 1;
        }
    }
    // The README shows a model, a driveline and an equations block.
    assert!(ran >= 3, "only {ran} snippets found");
}

/// The README's first model is the spring-mass x'' = -(k/m) x from x0 = 10 mm: at t = 2 s
/// it is at x0 cos(20 rad/s * 2 s).
#[test]
fn the_readme_spring_mass_follows_its_closed_form() {
    let readme = common::repo_root().join("README.md");
    let (_, snippet) = toml_snippets(&readme).into_iter().next().expect("a model in the README");
    assert!(snippet.contains("name = \"spring_mass\""), "{snippet}");
    let dir = common::Scratch::new("readme-spring");
    let (model, csv) = (dir.join("spring_mass.toml"), dir.join("spring_mass.csv"));
    std::fs::write(&model, &snippet).unwrap();
    let out = Command::new(env!("CARGO_BIN_EXE_blocksim"))
        .args(["run", model.to_str().unwrap(), "--csv", csv.to_str().unwrap(), "--quiet"])
        .output()
        .expect("run blocksim");
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let text = std::fs::read_to_string(&csv).unwrap();
    let header: Vec<&str> = text.lines().next().unwrap().split(',').collect();
    let column = header.iter().position(|h| h.starts_with("position.out")).expect("position.out");
    let last: Vec<f64> = text.lines().last().unwrap().split(',').map(|v| v.parse().unwrap()).collect();
    let exact = 0.01 * (20.0_f64 * 2.0).cos();
    assert_eq!(last[0], 2.0);
    assert!((last[column] - exact).abs() < 1e-8, "x(2 s) = {}, closed form {exact}", last[column]);
}
