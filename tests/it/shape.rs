//! Two checks of the code's shape that any reader can run, each naming every
//! offender it finds:
//!
//! - **no import circle**: the `crate::…`, `super::…` and `self::…` paths in
//!   the non-test code of `src/` and `sitl/src/` make a graph between the
//!   top-level modules of each crate (`scene`, `mission`, …), and one between
//!   the sibling files of each folder (`scene/pipeline.rs`, `scene/ground.rs`,
//!   …; a folder's `mod.rs` is its face, not a node, but a name it re-exports
//!   with `pub use child::…` counts as `child`'s). Neither may have a circle.
//! - **no function over [`MAX_FN_LINES`] lines** outside `#[cfg(test)]` code
//!   (and `tests/`), from its `fn` line to its closing brace.
//!
//! The scanner is a small lexer, not a parser: comments, strings (raw ones
//! too) and char literals are blanked before braces are counted, which is
//! enough for this code base.

use std::collections::{BTreeMap, BTreeSet};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// The longest a function may be, lines from `fn` to its closing brace.
const MAX_FN_LINES: usize = 150;

/// The crates scanned: (name, source root relative to the workspace, the
/// root file's name). A library's `main.rs` is a binary of its own, with no
/// `crate::` paths into the library; `src/bin/` holds the binaries' folders.
const CRATES: [(&str, &str, &str); 3] = [
    ("scanplan", "src", "lib"),
    ("scanplan (binary)", "src/bin/scanplan", "main"),
    ("scanplan-sitl", "sitl/src", "lib"),
];

fn workspace() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// One source file of a crate: where it is, its module path and its code with
/// comments and literals blanked (line breaks kept).
struct SourceFile {
    /// Relative to the workspace, for messages.
    rel: PathBuf,
    /// Module path in its crate: `["scene", "io", "ply"]`; `[]` for the root.
    module: Vec<String>,
    /// Its code, comments and literals blanked, and `#[cfg(test)]` items too.
    code: Vec<char>,
    /// Wholly test code (declared as `#[cfg(test)] mod name;`).
    is_test: bool,
    /// Another crate's root file in this folder (a library's `main.rs`).
    is_other_root: bool,
}

/// Blanks comments, string and char literals (keeping line breaks and the
/// quotes), so that braces and paths can be found in what is left.
fn blank_literals(text: &str) -> Vec<char> {
    let s: Vec<char> = text.chars().collect();
    let mut out = s.clone();
    let blank = |out: &mut Vec<char>, from: usize, to: usize| {
        for c in &mut out[from..to.min(s.len())] {
            if *c != '\n' {
                *c = ' ';
            }
        }
    };
    let ident = |c: char| c.is_alphanumeric() || c == '_';
    let mut i = 0;
    while i < s.len() {
        let c = s[i];
        let next = s.get(i + 1).copied().unwrap_or('\0');
        if c == '/' && next == '/' {
            let end = s[i..]
                .iter()
                .position(|&c| c == '\n')
                .map_or(s.len(), |p| i + p);
            blank(&mut out, i, end);
            i = end;
        } else if c == '/' && next == '*' {
            let (mut depth, mut j) = (1, i + 2);
            while j < s.len() && depth > 0 {
                if s[j] == '/' && s.get(j + 1) == Some(&'*') {
                    depth += 1;
                    j += 2;
                } else if s[j] == '*' && s.get(j + 1) == Some(&'/') {
                    depth -= 1;
                    j += 2;
                } else {
                    j += 1;
                }
            }
            blank(&mut out, i, j);
            i = j;
        } else if c == 'r'
            && (next == '"' || next == '#')
            && (i == 0 || !ident(s[i - 1]) || (s[i - 1] == 'b' && (i < 2 || !ident(s[i - 2]))))
        {
            // A raw string r"…" or r#"…"#: find the quote after the hashes.
            let hashes = s[i + 1..].iter().take_while(|&&c| c == '#').count();
            if s.get(i + 1 + hashes) != Some(&'"') {
                i += 1;
                continue;
            }
            let body = i + 2 + hashes;
            let mut j = body;
            while j < s.len() {
                if s[j] == '"'
                    && s[j + 1..]
                        .iter()
                        .take(hashes)
                        .filter(|&&c| c == '#')
                        .count()
                        == hashes
                {
                    break;
                }
                j += 1;
            }
            blank(&mut out, body, j);
            i = j + 1 + hashes;
        } else if c == '"' {
            let mut j = i + 1;
            while j < s.len() && s[j] != '"' {
                j += if s[j] == '\\' { 2 } else { 1 };
            }
            blank(&mut out, i + 1, j);
            i = j + 1;
        } else if c == '\'' {
            // A char literal ('a', '\n', '\u{1F600}') or a lifetime ('a).
            if next == '\\' {
                let end = s[i + 2..]
                    .iter()
                    .position(|&c| c == '\'')
                    .map_or(s.len(), |p| i + 2 + p + 1);
                blank(&mut out, i + 1, end - 1);
                i = end;
            } else if s.get(i + 2) == Some(&'\'') {
                blank(&mut out, i + 1, i + 2);
                i += 3;
            } else {
                i += 1;
            }
        } else {
            i += 1;
        }
    }
    out
}

/// The index of the brace that closes the one at `open`.
fn closing_brace(code: &[char], open: usize) -> usize {
    let mut depth = 0usize;
    for (j, &c) in code.iter().enumerate().skip(open) {
        match c {
            '{' => depth += 1,
            '}' => {
                depth -= 1;
                if depth == 0 {
                    return j;
                }
            }
            _ => {}
        }
    }
    code.len()
}

fn is_ident(c: char) -> bool {
    c.is_alphanumeric() || c == '_'
}

/// Whether the word `w` stands at `i` (not inside a longer identifier).
fn word_at(code: &[char], i: usize, w: &str) -> bool {
    let n = w.chars().count();
    i + n <= code.len()
        && code[i..i + n].iter().copied().eq(w.chars())
        && (i == 0 || !is_ident(code[i - 1]))
        && code.get(i + n).is_none_or(|&c| !is_ident(c))
}

fn skip_space(code: &[char], mut i: usize) -> usize {
    while i < code.len() && code[i].is_whitespace() {
        i += 1;
    }
    i
}

/// The identifier at `i` (after white space) and the index after it.
fn ident_at(code: &[char], i: usize) -> (String, usize) {
    let i = skip_space(code, i);
    let end = code[i..]
        .iter()
        .position(|&c| !is_ident(c))
        .map_or(code.len(), |p| i + p);
    (code[i..end].iter().collect(), end)
}

/// Blanks every item under `#[cfg(test)]` in `code`, and returns the names of
/// the modules declared that way in another file (`#[cfg(test)] mod tests;`).
fn blank_test_items(code: &mut [char]) -> Vec<String> {
    let attr: Vec<char> = "#[cfg(test)]".chars().collect();
    let mut test_files = Vec::new();
    let mut i = 0;
    while i + attr.len() <= code.len() {
        if code[i..i + attr.len()] != attr[..] {
            i += 1;
            continue;
        }
        // The item: up to its first `;` or its `{…}` block at depth 0.
        let (mut j, mut depth) = (i + attr.len(), 0i32);
        while j < code.len() {
            match code[j] {
                '(' | '[' => depth += 1,
                ')' | ']' => depth -= 1,
                ';' if depth == 0 => break,
                '{' if depth == 0 => {
                    j = closing_brace(code, j);
                    break;
                }
                _ => {}
            }
            j += 1;
        }
        let item: String = code[i + attr.len()..j.min(code.len())].iter().collect();
        let words: Vec<&str> = item.split_whitespace().collect();
        if let Some(p) = words.iter().position(|&w| w == "mod") {
            if let Some(name) = words.get(p + 1) {
                if !item.contains('{') {
                    test_files.push(name.trim_end_matches(';').to_string());
                }
            }
        }
        let end = (j + 1).min(code.len());
        for c in &mut code[i..end] {
            if *c != '\n' {
                *c = ' ';
            }
        }
        i = j + 1;
    }
    test_files
}

/// Every `.rs` file of the crate rooted at `root` (whose root file is
/// `root_file.rs`), with its module path.
fn crate_files(root: &Path, root_file: &str) -> Vec<SourceFile> {
    fn walk(dir: &Path, out: &mut Vec<PathBuf>) {
        let mut entries: Vec<PathBuf> = std::fs::read_dir(dir)
            .unwrap_or_else(|e| panic!("{}: {e}", dir.display()))
            .map(|e| e.expect("directory entry").path())
            .collect();
        entries.sort();
        for p in entries {
            if p.is_dir() && !p.ends_with("src/bin") {
                walk(&p, out);
            } else if p.extension().is_some_and(|e| e == "rs") {
                out.push(p);
            }
        }
    }
    let mut paths = Vec::new();
    walk(root, &mut paths);
    let mut files = Vec::new();
    let mut test_modules: BTreeSet<Vec<String>> = BTreeSet::new();
    for p in paths {
        let rel_root = p.strip_prefix(root).expect("under the root");
        let mut module: Vec<String> = rel_root
            .with_extension("")
            .iter()
            .map(|s| s.to_string_lossy().into_owned())
            .collect();
        let is_other_root = module.len() == 1
            && matches!(module[0].as_str(), "main" | "lib")
            && module[0] != root_file;
        if module.last().is_some_and(|m| m == "mod" || m == root_file) {
            module.pop();
        }
        let text = std::fs::read_to_string(&p).unwrap_or_else(|e| panic!("{}: {e}", p.display()));
        let mut code = blank_literals(&text);
        for name in blank_test_items(&mut code) {
            let mut m = module.clone();
            m.push(name);
            test_modules.insert(m);
        }
        files.push(SourceFile {
            rel: p.strip_prefix(workspace()).unwrap_or(&p).to_path_buf(),
            module,
            code,
            is_test: false,
            is_other_root,
        });
    }
    for f in &mut files {
        f.is_test = test_modules.iter().any(|t| f.module.starts_with(t));
    }
    files
}

/// The inline (non-test) modules of a file: (name, first index, last index).
fn inline_modules(code: &[char]) -> Vec<(String, usize, usize)> {
    let mut found = Vec::new();
    for i in 0..code.len() {
        if word_at(code, i, "mod") {
            let (name, after) = ident_at(code, i + 3);
            let open = skip_space(code, after);
            if !name.is_empty() && code.get(open) == Some(&'{') {
                found.push((name, open, closing_brace(code, open)));
            }
        }
    }
    found
}

/// A path tree at `i` (after `crate`, `super` or `self`): its expansions as
/// segment lists, `a::{b, c::d}` giving `[a, b]` and `[a, c, d]`.
fn path_tree(code: &[char], i: usize) -> Vec<Vec<String>> {
    fn tree(code: &[char], i: &mut usize) -> Vec<Vec<String>> {
        *i = skip_space(code, *i);
        if code.get(*i) == Some(&'{') {
            *i += 1;
            let mut all = Vec::new();
            loop {
                *i = skip_space(code, *i);
                match code.get(*i) {
                    Some('}') => {
                        *i += 1;
                        return all;
                    }
                    Some(',') => *i += 1,
                    None => return all,
                    _ => {
                        let before = *i;
                        all.extend(tree(code, i));
                        if *i == before {
                            *i += 1; // not a path (a `*`): step over it
                        }
                    }
                }
            }
        }
        let (name, after) = ident_at(code, *i);
        if name.is_empty() {
            return vec![vec![]];
        }
        *i = after;
        let j = skip_space(code, *i);
        if code.get(j) == Some(&':') && code.get(j + 1) == Some(&':') {
            *i = j + 2;
            let rest = tree(code, i);
            return rest
                .into_iter()
                .map(|mut r| {
                    r.insert(0, name.clone());
                    r
                })
                .collect();
        }
        vec![vec![name]]
    }
    let mut i = i;
    tree(code, &mut i)
}

/// Every module path a file names (`crate::`, `super::`, `self::` and a
/// child's name), resolved to a path from the crate root.
fn referenced_paths(f: &SourceFile, children: &BTreeSet<String>) -> Vec<Vec<String>> {
    let code = &f.code;
    let inline = inline_modules(code);
    let mut found = Vec::new();
    for i in 0..code.len() {
        if i > 0 && (is_ident(code[i - 1]) || code[i - 1] == ':') {
            continue;
        }
        let (word, after) = ident_at(code, i);
        let j = skip_space(code, after);
        if word.is_empty() || !(code.get(j) == Some(&':') && code.get(j + 1) == Some(&':')) {
            continue;
        }
        // The module this path is written in: the file's, then inline ones.
        let mut here = f.module.clone();
        here.extend(
            inline
                .iter()
                .filter(|(_, a, b)| (*a..=*b).contains(&i))
                .map(|m| m.0.clone()),
        );
        let base: Vec<String> = match word.as_str() {
            "crate" => vec![],
            "self" => here.clone(),
            "super" => {
                let mut b = here.clone();
                b.pop();
                // super::super::…
                let mut k = j + 2;
                while word_at(code, skip_space(code, k), "super") {
                    b.pop();
                    k = skip_space(code, skip_space(code, k) + 5) + 2;
                }
                for mut p in path_tree(code, k) {
                    let mut full = b.clone();
                    full.append(&mut p);
                    found.push(full);
                }
                continue;
            }
            w if children.contains(w) && f.module.len() == here.len() => here.clone(),
            _ => continue,
        };
        let start = if matches!(word.as_str(), "crate" | "self") {
            j + 2
        } else {
            i
        };
        for mut p in path_tree(code, start) {
            let mut full = base.clone();
            full.append(&mut p);
            found.push(full);
        }
    }
    found
}

/// The names a folder's `mod.rs` re-exports from its children
/// (`pub use child::{A, b::C}`): name → child.
fn reexports(f: &SourceFile, children: &BTreeSet<String>) -> BTreeMap<String, String> {
    let code = &f.code;
    let mut names = BTreeMap::new();
    for i in 0..code.len() {
        if !word_at(code, i, "pub") {
            continue;
        }
        let mut j = skip_space(code, i + 3);
        if code.get(j) == Some(&'(') {
            j = code[j..]
                .iter()
                .position(|&c| c == ')')
                .map_or(j, |p| j + p + 1);
        }
        let j = skip_space(code, j);
        if !word_at(code, j, "use") {
            continue;
        }
        let mut k = skip_space(code, j + 3);
        if word_at(code, k, "self") {
            k = skip_space(code, k + 4) + 2;
        }
        for p in path_tree(code, k) {
            if p.len() >= 2 && children.contains(&p[0]) {
                names.insert(p.last().expect("non-empty").clone(), p[0].clone());
            }
        }
    }
    names
}

/// The graph of one crate: (from, to) → the files that make the edge.
type Graph = BTreeMap<(String, String), BTreeSet<String>>;

/// The two graphs of a crate: between top-level modules, and between the
/// sibling files of each folder (nodes `folder::file`).
fn import_graphs(files: &[SourceFile]) -> (Graph, Graph) {
    let modules: BTreeSet<Vec<String>> = files.iter().map(|f| f.module.clone()).collect();
    let children_of = |m: &[String]| -> BTreeSet<String> {
        modules
            .iter()
            .filter(|c| c.len() == m.len() + 1 && c.starts_with(m))
            .map(|c| c[m.len()].clone())
            .collect()
    };
    let reexported: BTreeMap<Vec<String>, BTreeMap<String, String>> = files
        .iter()
        .map(|f| (f.module.clone(), reexports(f, &children_of(&f.module))))
        .collect();
    let (mut top, mut siblings) = (Graph::new(), Graph::new());
    for f in files
        .iter()
        .filter(|f| !f.is_test && !f.is_other_root && !f.module.is_empty())
    {
        for path in referenced_paths(f, &children_of(&f.module)) {
            let Some(first) = path.first() else { continue };
            if first != &f.module[0] && modules.contains(&vec![first.clone()]) {
                top.entry((f.module[0].clone(), first.clone()))
                    .or_default()
                    .insert(f.rel.display().to_string());
            }
            // A sibling: same folder, another file (through the folder's
            // re-exports when the path goes to the folder itself).
            if f.module.len() < 2 {
                continue;
            }
            let folder = &f.module[..f.module.len() - 1];
            if path.len() <= folder.len() || !path.starts_with(folder) {
                continue;
            }
            let mut target = path[folder.len()].clone();
            if !modules.contains(&[folder, &[target.clone()]].concat()) {
                match reexported.get(folder).and_then(|r| r.get(&target)) {
                    Some(child) => target = child.clone(),
                    None => continue,
                }
            }
            let me = &f.module[folder.len()];
            if &target != me {
                let name = |file: &str| format!("{}::{file}", folder.join("::"));
                siblings
                    .entry((name(me), name(&target)))
                    .or_default()
                    .insert(f.rel.display().to_string());
            }
        }
    }
    (top, siblings)
}

/// The shortest path from `from` to `to` in `g`, as its nodes (both ends in).
fn shortest_path(g: &Graph, from: &str, to: &str) -> Option<Vec<String>> {
    let mut came: BTreeMap<String, String> = BTreeMap::new();
    let mut todo = std::collections::VecDeque::from([from.to_string()]);
    while let Some(n) = todo.pop_front() {
        for (a, b) in g.keys() {
            if *a != n || came.contains_key(b) || b == from {
                continue;
            }
            came.insert(b.clone(), n.clone());
            if b == to {
                let mut path = vec![to.to_string()];
                while let Some(p) = came.get(path.last().expect("non-empty")) {
                    path.push(p.clone());
                    if p == from {
                        break;
                    }
                }
                path.reverse();
                return Some(path);
            }
            todo.push_back(b.clone());
        }
    }
    None
}

/// The circles of `g`: for each edge a → b that some path b → … → a closes,
/// the shortest such circle, once each, with the files behind each step.
fn circles(g: &Graph) -> Vec<String> {
    let mut seen: BTreeSet<Vec<String>> = BTreeSet::new();
    let mut found = Vec::new();
    for (a, b) in g.keys() {
        let Some(back) = shortest_path(g, b, a) else {
            continue;
        };
        let mut ring: Vec<String> = std::iter::once(a.clone()).chain(back).collect();
        ring.pop(); // a again
                    // One name per circle: rotated to start at its least node.
        let least = (0..ring.len())
            .min_by_key(|&i| &ring[i])
            .expect("non-empty");
        ring.rotate_left(least);
        if !seen.insert(ring.clone()) {
            continue;
        }
        let mut s = format!("circle {} → {}", ring.join(" → "), ring[0]);
        for (i, from) in ring.iter().enumerate() {
            let to = &ring[(i + 1) % ring.len()];
            let files = &g[&(from.clone(), to.clone())];
            let _ = write!(
                s,
                "\n    {from} → {to}: {}",
                files.iter().cloned().collect::<Vec<_>>().join(", ")
            );
        }
        found.push(s);
    }
    found
}

#[test]
fn no_import_circle() {
    let mut found = Vec::new();
    for (name, root, root_file) in CRATES {
        let files = crate_files(&workspace().join(root), root_file);
        assert!(
            !files.is_empty(),
            "{name}: found only {} files under {root}",
            files.len()
        );
        let (top, siblings) = import_graphs(&files);
        assert!(
            !top.is_empty() || files.len() == 1,
            "{name}: no imports found"
        );
        for c in circles(&top).into_iter().chain(circles(&siblings)) {
            found.push(format!("{name}: {c}"));
        }
    }
    assert!(
        found.is_empty(),
        "{} import circle(s) (data should flow one way; see ARCHITECTURE.md):\n{}",
        found.len(),
        found.join("\n")
    );
}

/// Every function of `f` outside test code: (name, first line, lines).
fn functions(f: &SourceFile) -> Vec<(String, usize, usize)> {
    let code = &f.code;
    let line_starts: Vec<usize> = std::iter::once(0)
        .chain(
            code.iter()
                .enumerate()
                .filter(|(_, &c)| c == '\n')
                .map(|(i, _)| i + 1),
        )
        .collect();
    let line_of = |i: usize| line_starts.partition_point(|&s| s <= i);
    let mut found = Vec::new();
    for i in 0..code.len() {
        if !word_at(code, i, "fn") {
            continue;
        }
        let (name, after) = ident_at(code, i + 2);
        if name.is_empty() {
            continue; // a `fn(…)` pointer type
        }
        // The body: the first `{` before any `;` outside parentheses.
        let (mut j, mut depth) = (after, 0i32);
        while j < code.len() {
            match code[j] {
                '(' | '[' | '<' => depth += 1,
                ')' | ']' => depth -= 1,
                '>' if code[j - 1] != '-' && code[j - 1] != '=' => depth -= 1,
                ';' if depth <= 0 => break,
                '{' if depth <= 0 => break,
                _ => {}
            }
            j += 1;
        }
        if code.get(j) != Some(&'{') {
            continue; // a declaration without a body
        }
        let (first, last) = (line_of(i), line_of(closing_brace(code, j)));
        found.push((name, first, last - first + 1));
    }
    found
}

#[test]
fn no_function_over_150_lines() {
    let mut long = Vec::new();
    let mut counted = 0;
    for (_, root, root_file) in CRATES {
        for f in crate_files(&workspace().join(root), root_file)
            .iter()
            .filter(|f| !f.is_test)
        {
            for (name, line, lines) in functions(f) {
                counted += 1;
                if lines > MAX_FN_LINES {
                    long.push((
                        lines,
                        format!("{}:{line} fn {name}: {lines} lines", f.rel.display()),
                    ));
                }
            }
        }
    }
    assert!(
        counted > 500,
        "found only {counted} functions: the scanner is off"
    );
    long.sort_by_key(|l| std::cmp::Reverse(l.0));
    assert!(
        long.is_empty(),
        "{} function(s) over {MAX_FN_LINES} lines (split them into named steps):\n{}",
        long.len(),
        long.into_iter().map(|l| l.1).collect::<Vec<_>>().join("\n")
    );
}
