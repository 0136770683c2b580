//! The workspace's structure: no import cycles between the files of a crate.
//!
//! Each crate's `src/` is read as text: a file belongs to its top-level module (`a.rs`,
//! `a/mod.rs` and `a/b.rs` are all module `a`), and module `a` uses module `b` where its code
//! (comments and the trailing `#[cfg(test)]` module left out) names `crate::b` or
//! `crate::{…, b, …}`. Those uses must form no cycle: a newcomer can then read the modules
//! in an order where each one only needs those read before it.

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

fn root() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

/// Every `.rs` file under `dir`, test modules left out: a `tests.rs` or a `tests/` folder
/// inside `src` is compiled only for the tests, as a trailing `#[cfg(test)]` module is.
fn sources(dir: &Path, found: &mut Vec<PathBuf>) {
    for entry in std::fs::read_dir(dir).unwrap() {
        let path = entry.unwrap().path();
        let test_module = path.file_stem().is_some_and(|stem| stem == "tests");
        if test_module {
            continue;
        }
        if path.is_dir() {
            sources(&path, found);
        } else if path.extension().is_some_and(|e| e == "rs") {
            found.push(path);
        }
    }
}

/// The top-level module a file of `src` belongs to (`None`: the crate root).
fn module_of(src: &Path, file: &Path) -> Option<String> {
    let relative = file.strip_prefix(src).unwrap();
    let first = relative.components().next().unwrap();
    let name = first.as_os_str().to_str().unwrap().trim_end_matches(".rs");
    (!matches!(name, "lib" | "main")).then(|| name.to_string())
}

/// The code of a file without comments and without its test module.
fn code(text: &str) -> String {
    let text = text.split("#[cfg(test)]").next().unwrap();
    text.lines()
        .filter(|line| !line.trim_start().starts_with("//"))
        .collect::<Vec<_>>()
        .join("\n")
}

/// The names right after `crate::` in `code`: one, or each item of a `{…}` group.
fn crate_paths(code: &str) -> BTreeSet<String> {
    let ident = |s: &str| -> String {
        s.trim_start()
            .chars()
            .take_while(|c| c.is_alphanumeric() || *c == '_')
            .collect()
    };
    let mut names = BTreeSet::new();
    for (at, _) in code.match_indices("crate::") {
        let rest = &code[at + "crate::".len()..];
        if let Some(group) = rest.strip_prefix('{') {
            let mut depth = 0;
            let mut item = String::new();
            for c in group.chars() {
                match c {
                    '{' => depth += 1,
                    '}' if depth == 0 => break,
                    '}' => depth -= 1,
                    ',' if depth == 0 => {
                        names.insert(ident(&item));
                        item.clear();
                        continue;
                    }
                    _ => {}
                }
                if depth == 0 || c != '{' {
                    item.push(c);
                }
            }
            names.insert(ident(&item));
        } else {
            names.insert(ident(rest));
        }
    }
    names
}

/// The module graph of the crate whose sources are in `src`.
fn graph(src: &Path) -> BTreeMap<String, BTreeSet<String>> {
    let mut files = Vec::new();
    sources(src, &mut files);
    let modules: BTreeSet<String> = files.iter().filter_map(|f| module_of(src, f)).collect();
    let mut uses: BTreeMap<String, BTreeSet<String>> = BTreeMap::new();
    for file in &files {
        let Some(module) = module_of(src, file) else {
            continue;
        };
        let text = std::fs::read_to_string(file).unwrap();
        let targets = uses.entry(module.clone()).or_default();
        for name in crate_paths(&code(&text)) {
            if name != module && modules.contains(&name) {
                targets.insert(name);
            }
        }
    }
    uses
}

/// A cycle of `graph`, as the modules along it, if there is one.
fn find_cycle(graph: &BTreeMap<String, BTreeSet<String>>) -> Option<Vec<String>> {
    fn visit(
        node: &str,
        graph: &BTreeMap<String, BTreeSet<String>>,
        done: &mut BTreeSet<String>,
        path: &mut Vec<String>,
    ) -> Option<Vec<String>> {
        if let Some(start) = path.iter().position(|n| n == node) {
            let mut cycle = path[start..].to_vec();
            cycle.push(node.to_string());
            return Some(cycle);
        }
        if done.contains(node) {
            return None;
        }
        path.push(node.to_string());
        for next in graph.get(node).into_iter().flatten() {
            if let Some(cycle) = visit(next, graph, done, path) {
                return Some(cycle);
            }
        }
        path.pop();
        done.insert(node.to_string());
        None
    }
    let mut done = BTreeSet::new();
    graph
        .keys()
        .find_map(|node| visit(node, graph, &mut done, &mut Vec::new()))
}

#[test]
fn the_checker_finds_a_cycle_and_reads_grouped_imports() {
    let paths = crate_paths("use crate::{a, b::{C, D}, e::F};\nlet x = crate::g::h();");
    let expected: BTreeSet<String> = ["a", "b", "e", "g"].map(String::from).into();
    assert_eq!(paths, expected);
    let mut g: BTreeMap<String, BTreeSet<String>> = BTreeMap::new();
    g.entry("a".into()).or_default().insert("b".into());
    g.entry("b".into()).or_default().insert("c".into());
    g.entry("c".into()).or_default();
    assert_eq!(find_cycle(&g), None);
    g.get_mut("c").unwrap().insert("a".into());
    assert_eq!(find_cycle(&g).unwrap(), ["a", "b", "c", "a"]);
}

#[test]
fn no_crate_has_an_import_cycle_between_its_files() {
    let mut crates = vec![root().join("src"), root().join("python/src")];
    for entry in std::fs::read_dir(root().join("crates")).unwrap() {
        crates.push(entry.unwrap().path().join("src"));
    }
    let mut checked = 0;
    for src in crates.iter().filter(|src| src.is_dir()) {
        let graph = graph(src);
        if let Some(cycle) = find_cycle(&graph) {
            panic!("{}: import cycle {}", src.display(), cycle.join(" → "));
        }
        checked += graph.len();
    }
    // The binary, the Python binding and every library crate: dozens of modules.
    assert!(checked > 40, "only {checked} modules found");
}

/// The module path of a file of `src`: `a/b.rs` and `a/b/mod.rs` are `a::b`, the crate root
/// (`lib.rs`, `main.rs`) is empty.
fn module_path(src: &Path, file: &Path) -> Vec<String> {
    let relative = file.strip_prefix(src).unwrap().with_extension("");
    let mut path: Vec<String> = relative
        .components()
        .map(|c| c.as_os_str().to_str().unwrap().to_string())
        .collect();
    if matches!(
        path.last().map(String::as_str),
        Some("mod" | "lib" | "main")
    ) {
        path.pop();
    }
    path
}

/// The paths that a `use` or an expression starting at `text` names, each cut where a
/// `{…}` group begins (the group's items continue it): `a::{b, c::d}` is `a::b`, `a::c::d`.
fn path_tree(text: &str) -> Vec<Vec<String>> {
    let mut segments = Vec::new();
    let mut rest = text;
    loop {
        let ident: String = rest
            .chars()
            .take_while(|c| c.is_alphanumeric() || *c == '_')
            .collect();
        if ident.is_empty() {
            break;
        }
        segments.push(ident.clone());
        rest = &rest[ident.len()..];
        match rest.strip_prefix("::") {
            Some(next) => rest = next.trim_start(),
            None => return vec![segments],
        }
    }
    let Some(group) = rest.strip_prefix('{') else {
        return vec![segments];
    };
    let (mut depth, mut start, mut paths) = (0, 0, Vec::new());
    for (at, c) in group.char_indices() {
        match c {
            '{' => depth += 1,
            '}' | ',' if depth == 0 => {
                for tail in path_tree(group[start..at].trim_start()) {
                    paths.push([segments.clone(), tail].concat());
                }
                if c == '}' {
                    break;
                }
                start = at + 1;
            }
            '}' => depth -= 1,
            _ => {}
        }
    }
    paths
}

/// The absolute module paths (from the crate root) that the code of module `at` names
/// with `crate::…` or `super::…`.
fn absolute_paths(code: &str, at: &[String]) -> Vec<Vec<String>> {
    let mut found = Vec::new();
    for (i, _) in code.match_indices("::") {
        let before = &code[..i];
        let word: String = before
            .chars()
            .rev()
            .take_while(|c| c.is_alphanumeric() || *c == '_')
            .collect::<Vec<_>>()
            .into_iter()
            .rev()
            .collect();
        let start = i - word.len();
        let preceded = code[..start].chars().next_back();
        if !matches!(word.as_str(), "crate" | "super")
            || preceded.is_some_and(|c| c.is_alphanumeric() || c == '_' || c == ':')
        {
            continue;
        }
        for path in path_tree(&code[start..]) {
            let supers = path.iter().take_while(|s| *s == "super").count();
            let absolute = if path[0] == "crate" {
                path[1..].to_vec()
            } else if supers <= at.len() {
                [&at[..at.len() - supers], &path[supers..]].concat()
            } else {
                continue;
            };
            found.push(absolute);
        }
    }
    found
}

/// For the module directory `dir` of `src` (module path `within`): which of its files'
/// modules (a child `x.rs` or `x/`, with everything under it) name which others. Its own
/// `mod.rs` is left out: like a crate root, it may use all of them.
fn directory_graph(src: &Path, within: &[String]) -> BTreeMap<String, BTreeSet<String>> {
    let mut files = Vec::new();
    sources(src, &mut files);
    let mut uses: BTreeMap<String, BTreeSet<String>> = BTreeMap::new();
    for file in &files {
        let at = module_path(src, file);
        if at.len() <= within.len() || at[..within.len()] != *within {
            continue;
        }
        let child = at[within.len()].clone();
        let text = std::fs::read_to_string(file).unwrap();
        let targets = uses.entry(child.clone()).or_default();
        for path in absolute_paths(&code(&text), &at) {
            if path.len() > within.len() && path[..within.len()] == *within {
                let other = &path[within.len()];
                if *other != child {
                    targets.insert(other.clone());
                }
            }
        }
    }
    // Only names that are modules of the directory.
    let modules: BTreeSet<String> = uses.keys().cloned().collect();
    for targets in uses.values_mut() {
        targets.retain(|t| modules.contains(t));
    }
    uses
}

#[test]
fn the_directory_checker_resolves_super_and_grouped_paths() {
    let at: Vec<String> = ["commands", "reproduce", "report", "intro"]
        .map(String::from)
        .into();
    let code =
        "use super::ReportInputs;\nuse crate::commands::reproduce::{paper, tables::{A, B}};\n\
                let x = super::super::text::sci(1.0);";
    let paths: Vec<String> = absolute_paths(code, &at)
        .iter()
        .map(|p| p.join("::"))
        .collect();
    assert_eq!(
        paths,
        [
            "commands::reproduce::report::ReportInputs",
            "commands::reproduce::paper",
            "commands::reproduce::tables::A",
            "commands::reproduce::tables::B",
            "commands::reproduce::text::sci",
        ]
    );
}

/// Every directory of a module tree under `dir` (module path `within`), itself included.
fn module_directories(dir: &Path, within: Vec<String>, found: &mut Vec<Vec<String>>) {
    for entry in std::fs::read_dir(dir).unwrap() {
        let path = entry.unwrap().path();
        if path.is_dir() {
            let name = path.file_name().unwrap().to_str().unwrap().to_string();
            module_directories(&path, [within.clone(), vec![name]].concat(), found);
        }
    }
    found.push(within);
}

#[test]
fn no_module_directory_has_an_import_cycle_between_its_files() {
    let src = root().join("src");
    let mut directories = Vec::new();
    module_directories(&src, Vec::new(), &mut directories);
    let reproduce: Vec<String> = ["commands", "reproduce"].map(String::from).into();
    assert!(directories.contains(&reproduce));
    for within in directories {
        let graph = directory_graph(&src, &within);
        if within == reproduce {
            // The study's files: the published values, the channels, the runs, the
            // tables, … and the report, which reads most of them.
            assert!(graph.len() >= 8, "{graph:?}");
            assert!(graph["report"].contains("tables"), "{graph:?}");
        }
        if let Some(cycle) = find_cycle(&graph) {
            panic!(
                "src/{}: import cycle {}",
                within.join("/"),
                cycle.join(" → ")
            );
        }
    }
}

/// The functions of `text` (its test module left out) as name and length in lines, from the
/// `fn` line to the closing brace at the same indentation (the layout of `cargo fmt`).
/// Declarations without a body are left out; a function on one line is 1 line long.
fn function_lengths(text: &str) -> Vec<(String, usize)> {
    let text = text.split("#[cfg(test)]").next().unwrap();
    let lines: Vec<&str> = text.lines().collect();
    let mut found = Vec::new();
    for (i, line) in lines.iter().enumerate() {
        let trimmed = line.trim_start();
        let indent = &line[..line.len() - trimmed.len()];
        let mut words = trimmed;
        for prefix in [
            "pub(crate) ",
            "pub(super) ",
            "pub ",
            "const ",
            "async ",
            "unsafe ",
        ] {
            words = words.strip_prefix(prefix).unwrap_or(words);
        }
        let Some(signature) = words.strip_prefix("fn ") else {
            continue;
        };
        let name: String = signature
            .chars()
            .take_while(|c| c.is_alphanumeric() || *c == '_')
            .collect();
        // The line that opens the body, or ends a declaration.
        let Some(open) =
            (i..lines.len()).find(|&k| lines[k].contains('{') || lines[k].ends_with(';'))
        else {
            continue;
        };
        if !lines[open].contains('{') {
            continue;
        }
        if lines[open].trim_end().ends_with('}') {
            found.push((name, open - i + 1));
            continue;
        }
        let close = format!("{indent}}}");
        if let Some(end) = (open..lines.len()).find(|&k| lines[k] == close) {
            found.push((name, end - i + 1));
        }
    }
    found
}

#[test]
fn function_lengths_are_counted_from_fn_to_its_closing_brace() {
    let text = "/// Doc.\npub fn a(\n    x: u8,\n) -> u8 {\n    x\n}\n\nimpl A {\n    fn b() {}\n    \
                pub(super) fn c() {\n        if true {\n        }\n    }\n}\ntrait T {\n    fn d();\n}\n\
                #[cfg(test)]\nmod tests {\n    fn e() {\n    }\n}\n";
    let lengths = function_lengths(text);
    let expected = [("a", 5), ("b", 1), ("c", 4)].map(|(n, l)| (n.to_string(), l));
    assert_eq!(lengths, expected);
}

/// Lines of the longest function allowed in `src/commands/reproduce/` (the report's
/// sections and the run's steps are functions of their own); and of the longest file.
const REPRODUCE_FUNCTION_LINES: usize = 120;
const REPRODUCE_FILE_LINES: usize = 800;

/// The shape of the code outside the tests (the binary, the library crates, the Python
/// binding), test modules left out: files over 800 lines and functions over 120 lines, printed (run with
/// `--nocapture`); `src/commands/reproduce/` must have none of either.
#[test]
fn the_code_shape_is_reported_and_the_paper_study_has_no_long_function() {
    let mut dirs = vec![root().join("src"), root().join("python/src")];
    for entry in std::fs::read_dir(root().join("crates")).unwrap() {
        dirs.push(entry.unwrap().path().join("src"));
    }
    let mut files = Vec::new();
    for dir in dirs.iter().filter(|d| d.is_dir()) {
        sources(dir, &mut files);
    }
    files.sort();
    let reproduce = root().join("src/commands/reproduce");
    let (mut long_files, mut long_functions) = (Vec::new(), Vec::new());
    let (mut reproduce_files, mut reproduce_longest) = (0, (String::new(), 0));
    for file in &files {
        let text = std::fs::read_to_string(file).unwrap();
        let shown = file.strip_prefix(root()).unwrap().display().to_string();
        // Lines outside the file's test module, as for the functions.
        let lines = text.split("#[cfg(test)]").next().unwrap().lines().count();
        if lines > 800 {
            long_files.push(format!("{shown}: {lines} lines"));
        }
        let in_reproduce = file.starts_with(&reproduce);
        if in_reproduce {
            reproduce_files += 1;
            assert!(lines <= REPRODUCE_FILE_LINES, "{shown}: {lines} lines");
        }
        for (name, length) in function_lengths(&text) {
            if length > 120 {
                long_functions.push(format!("{shown}: {name}, {length} lines"));
            }
            if in_reproduce && length > reproduce_longest.1 {
                reproduce_longest = (format!("{shown}: {name}"), length);
            }
        }
    }
    println!(
        "{} source files; {} over 800 lines:\n  {}",
        files.len(),
        long_files.len(),
        long_files.join("\n  ")
    );
    println!(
        "{} functions over 120 lines:\n  {}",
        long_functions.len(),
        long_functions.join("\n  ")
    );
    println!(
        "src/commands/reproduce: {reproduce_files} files, longest function {} ({} lines)",
        reproduce_longest.0, reproduce_longest.1
    );
    assert!(reproduce_files >= 10, "{reproduce_files} files");
    assert!(
        reproduce_longest.1 <= REPRODUCE_FUNCTION_LINES,
        "{}: {} lines",
        reproduce_longest.0,
        reproduce_longest.1
    );
}

/// The string literals of Rust source `text` (comments, char literals and lifetimes skipped;
/// raw strings included), each with its 1-based line.
fn string_literals(text: &str) -> Vec<(usize, String)> {
    let bytes = text.as_bytes();
    let line_at = |at: usize| text[..at].matches('\n').count() + 1;
    let mut found = Vec::new();
    let mut i = 0;
    while i < bytes.len() {
        match bytes[i] {
            b'/' if bytes.get(i + 1) == Some(&b'/') => {
                i = text[i..].find('\n').map_or(bytes.len(), |n| i + n);
            }
            b'/' if bytes.get(i + 1) == Some(&b'*') => {
                i = text[i + 2..]
                    .find("*/")
                    .map_or(bytes.len(), |n| i + 2 + n + 2);
            }
            b'\'' => {
                // A char literal ('x', '\n', '\'', '"') is skipped whole; a lifetime is not one.
                if bytes.get(i + 1) == Some(&b'\\') {
                    i = text[i + 3..]
                        .find('\'')
                        .map_or(bytes.len(), |n| i + 3 + n + 1);
                } else {
                    let width = text[i + 1..].chars().next().map_or(1, char::len_utf8);
                    i += if bytes.get(i + 1 + width) == Some(&b'\'') {
                        width + 2
                    } else {
                        1
                    };
                }
            }
            b'r' if (i == 0 || !(bytes[i - 1].is_ascii_alphanumeric() || bytes[i - 1] == b'_'))
                && matches!(bytes.get(i + 1), Some(b'"' | b'#')) =>
            {
                let hashes = bytes[i + 1..].iter().take_while(|&&b| b == b'#').count();
                if bytes.get(i + 1 + hashes) != Some(&b'"') {
                    i += 1;
                    continue;
                }
                let start = i + 2 + hashes;
                let close = format!("\"{}", "#".repeat(hashes));
                let end = text[start..]
                    .find(&close)
                    .map_or(bytes.len(), |n| start + n);
                found.push((line_at(start), text[start..end].to_string()));
                i = end + close.len();
            }
            b'"' => {
                let start = i + 1;
                let mut end = start;
                while end < bytes.len() && bytes[end] != b'"' {
                    end += if bytes[end] == b'\\' { 2 } else { 1 };
                }
                found.push((
                    line_at(start),
                    text[start..end.min(bytes.len())].to_string(),
                ));
                i = end + 1;
            }
            _ => i += 1,
        }
    }
    found
}

/// The places in `text` (test module left out) where a string literal names a command-line
/// flag (`--` then a lowercase letter), as `line: literal`.
fn flags_named(text: &str) -> Vec<String> {
    let code = text.split("#[cfg(test)]").next().unwrap();
    string_literals(code)
        .into_iter()
        .filter(|(_, literal)| {
            literal
                .as_bytes()
                .windows(3)
                .any(|w| w[0] == b'-' && w[1] == b'-' && w[2].is_ascii_lowercase())
        })
        .map(|(line, literal)| format!("{line}: \"{literal}\""))
        .collect()
}

#[test]
fn the_flag_checker_finds_a_flag_in_a_literal_and_nothing_else() {
    let planted = "//! Give `--fs` on the command line.\n\
        fn f(x: &'static str) -> String {\n\
            let quote = '\"';\n\
            /* \"--not-this\" */\n\
            let ok = \"x -- y, --5, ---\";\n\
            format!(\"no rate: give --fs HZ {quote}\")\n\
        }\n\
        const RAW: &str = r#\"a \"quoted\" --raw-flag\"#;\n\
        #[cfg(test)]\n\
        mod tests { const T: &str = \"--in-a-test\"; }\n";
    assert_eq!(
        flags_named(planted),
        [
            "6: \"no rate: give --fs HZ {quote}\"",
            "8: \"a \"quoted\" --raw-flag\""
        ]
    );
}

/// The libraries know nothing of the command line: their errors are typed variants that each
/// front end words in its own terms (`--fs HZ` for the command line, `fs=…` for Python).
#[test]
fn no_library_message_names_a_command_line_flag() {
    let mut offenders = Vec::new();
    let mut files = 0;
    for entry in std::fs::read_dir(root().join("crates")).unwrap() {
        let mut found = Vec::new();
        let src = entry.unwrap().path().join("src");
        if src.is_dir() {
            sources(&src, &mut found);
        }
        for file in found {
            files += 1;
            let text = std::fs::read_to_string(&file).unwrap();
            for place in flags_named(&text) {
                offenders.push(format!("{}:{place}", file.display()));
            }
        }
    }
    assert!(files > 20, "only {files} library sources found");
    assert!(
        offenders.is_empty(),
        "library messages naming flags:\n{}",
        offenders.join("\n")
    );
}
