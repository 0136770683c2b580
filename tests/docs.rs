//! The documentation made from the command-line definition: `docs/cli.md` must be what
//! `spectral help-markdown` prints now, and the completions and man pages must come out.

use crate::common::{spectral, stderr};
use std::path::Path;

/// The command that brings `docs/cli.md` up to date.
const REGENERATE: &str = "cargo run -- help-markdown > docs/cli.md";

fn root() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

/// stdout of a successful `spectral ARGS`.
fn stdout_of(args: &[&str]) -> String {
    let output = spectral(args, root());
    assert!(
        output.status.success(),
        "spectral {}: {}",
        args.join(" "),
        stderr(&output)
    );
    String::from_utf8(output.stdout).expect("UTF-8 output")
}

#[test]
fn committed_cli_md_is_the_generated_one() {
    let generated = stdout_of(&["help-markdown"]);
    let path = root().join("docs/cli.md");
    let committed = std::fs::read_to_string(&path).unwrap_or_default();
    if committed != generated {
        let line = committed
            .lines()
            .zip(generated.lines())
            .position(|(a, b)| a != b)
            .map_or_else(
                || committed.lines().count().min(generated.lines().count()) + 1,
                |i| i + 1,
            );
        panic!(
            "docs/cli.md is out of date with the command-line options (first difference at \
             line {line}). Regenerate it with\n\n    {REGENERATE}\n\nand commit the result."
        );
    }
}

#[test]
fn cli_md_has_every_subcommand_and_the_columns() {
    let text = stdout_of(&["help-markdown"]);
    for sub in [
        "coherence",
        "simulate",
        "spectra",
        "info",
        "reproduce",
        "completions",
        "man",
    ] {
        assert!(
            text.contains(&format!("\n## spectral {sub}\n")),
            "no section for {sub}"
        );
        assert!(
            text.contains(&format!("Usage: spectral {sub}")),
            "no usage line for {sub}"
        );
    }
    assert!(!text.contains("## spectral help-markdown"));
    for column in [
        "`frequency_hz`",
        "`output_psd`",
        "`ordinary_<X>`",
        "`partial_<X>`",
        "`multiple`",
    ] {
        assert!(text.contains(column), "no row for {column}");
    }
}

#[test]
fn help_markdown_is_hidden() {
    let help = stdout_of(&["--help"]);
    assert!(!help.contains("help-markdown"));
    assert!(help.contains("completions") && help.contains("man"));
}

#[test]
fn bash_completions_name_the_program_and_its_subcommands() {
    let script = stdout_of(&["completions", "bash"]);
    assert!(script.contains("spectral"));
    assert!(script.contains("coherence"));
    assert!(script.contains("--nperseg"));
}

#[test]
fn completions_for_every_shell() {
    for shell in ["bash", "zsh", "fish", "powershell", "elvish"] {
        let script = stdout_of(&["completions", shell]);
        assert!(
            script.contains("spectral") && script.contains("reproduce"),
            "{shell}"
        );
    }
    let output = spectral(&["completions", "tcsh"], root());
    assert_eq!(output.status.code(), Some(2));
}

/// The first roff request after the string definitions that every page opens with.
fn first_request(page: &str) -> &str {
    page.lines()
        .find(|line| !line.starts_with(".ie ") && !line.starts_with(".el "))
        .unwrap_or("")
}

#[test]
fn man_page_starts_with_a_roff_header() {
    let page = stdout_of(&["man"]);
    assert!(
        first_request(&page).starts_with(".TH spectral 1"),
        "{}",
        &page[..page.len().min(300)]
    );
    assert!(page.contains(".SH NAME"));
    assert!(page.contains("coherence"));

    let page = stdout_of(&["man", "coherence"]);
    assert!(first_request(&page).starts_with(".TH spectral-coherence 1"));
    assert!(page.contains("nperseg"));

    let output = spectral(&["man", "nonesuch"], root());
    assert_eq!(output.status.code(), Some(2));
    assert!(stderr(&output).contains("no subcommand 'nonesuch'"));
}
