//! Readers for Beasley's OR-Library set-cover formats.
//!
//! Row-major (`scp41` … `scpnrh5`, `scpcyc*`, `scpclr*`):
//! ```text
//! m n
//! c_1 … c_n                       (n column costs)
//! for each row i = 1..m:  k_i  j_1 … j_{k_i}   (k_i 1-based column indices)
//! ```
//! Column-major (the rail instances `rail507`, `rail516`, `rail582`, …):
//! ```text
//! m n
//! for each column j = 1..n:  c_j  k_j  i_1 … i_{k_j}   (cost, k_j 1-based row indices)
//! ```
//! Whitespace (spaces, tabs, newlines) is free-form: numbers may wrap across lines anywhere.
//! [`Format::Auto`] tries the row-major layout first and the column-major one when that
//! fails (a real file parses in at most one of them: the token counts differ); when both
//! fail it reports the error of the layout that got further into the file.
//! Anything after the last row (column) other than whitespace is an error, as are a cost
//! that is negative or not a number, an index of 0 or above `n` (`m`), a duplicate index
//! within a row (column), and a file that ends early. Every error names the file, the
//! line, the 1-based token number, what was found and what was expected there.

use std::path::Path;

use super::{CoverError, SetCoverInstance};

/// How to read the costs of an OR-Library file.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub enum Costs {
    /// Use the costs in the file.
    #[default]
    Weighted,
    /// Ignore them and give every column cost 1 (the "unicost" variant).
    Unicost,
}

/// Layout of the matrix in an OR-Library file.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, clap::ValueEnum)]
pub enum Format {
    /// Row-major if the file parses so, else column-major.
    #[default]
    Auto,
    /// Costs, then per row the columns covering it (`scp*` files).
    Rows,
    /// Per column its cost and the rows it covers (`rail*` files).
    Columns,
}

/// Reads an OR-Library set-cover file in either layout ([`Format::Auto`]).
pub fn read(path: impl AsRef<Path>, costs: Costs) -> Result<SetCoverInstance, CoverError> {
    read_as(path, costs, Format::Auto)
}

/// Reads an OR-Library set-cover file in the given layout.
pub fn read_as(
    path: impl AsRef<Path>,
    costs: Costs,
    format: Format,
) -> Result<SetCoverInstance, CoverError> {
    let path = path.as_ref();
    let text = std::fs::read_to_string(path).map_err(|source| CoverError::Io {
        path: path.display().to_string(),
        source,
    })?;
    parse_as(&text, &path.display().to_string(), costs, format)
}

/// Parses OR-Library text in either layout ([`Format::Auto`]); `origin` names the source
/// in errors (a path, or e.g. `"<memory>"`).
pub fn parse(text: &str, origin: &str, costs: Costs) -> Result<SetCoverInstance, CoverError> {
    parse_as(text, origin, costs, Format::Auto)
}

/// Parses OR-Library text in the given layout.
pub fn parse_as(
    text: &str,
    origin: &str,
    costs: Costs,
    format: Format,
) -> Result<SetCoverInstance, CoverError> {
    match format {
        Format::Rows => parse_rows(text, origin, costs),
        Format::Columns => parse_columns(text, origin, costs),
        Format::Auto => match parse_rows(text, origin, costs) {
            Ok(inst) => Ok(inst),
            Err(row_err) => match parse_columns(text, origin, costs) {
                Ok(inst) => Ok(inst),
                Err(col_err) => Err(further(row_err, col_err)),
            },
        },
    }
}

/// Of the row-major error `rows` and the column-major error `cols` of the same text, the
/// one at the later token (ties: `rows`), its expectation noting the other reading.
fn further(rows: CoverError, cols: CoverError) -> CoverError {
    let token = |e: &CoverError| match e {
        CoverError::Parse { token, .. } => *token,
        _ => 0,
    };
    let (mut kept, layout, other, other_layout) = if token(&cols) > token(&rows) {
        (cols, "column-major", rows, "row-major")
    } else {
        (rows, "row-major", cols, "column-major")
    };
    if let (
        CoverError::Parse { expected, .. },
        CoverError::Parse {
            line,
            token,
            expected: e2,
            found: f2,
            ..
        },
    ) = (&mut kept, &other)
    {
        expected.push_str(&format!(
            " (reading the {layout} layout; read as {other_layout} the file fails at line \
             {line}, token {token}: expected {e2}, found {f2})"
        ));
    }
    kept
}

/// Reads the `m n` header shared by both layouts.
fn header(t: &mut Tokens<'_>, text_len: usize) -> Result<(usize, usize), CoverError> {
    let m = t.integer("the row count m (first number of the file)")?;
    let n = t.integer("the column count n (second number of the file)")?;
    if m == 0 || n == 0 {
        return Err(t.error_at_last(
            "a positive row count m and column count n".to_string(),
            format!("m = {m}, n = {n}"),
        ));
    }
    if m > u32::MAX as u64 || n > u32::MAX as u64 {
        return Err(t.error_at_last(
            "m and n below 2^32".to_string(),
            format!("m = {m}, n = {n}"),
        ));
    }
    // Either layout needs a token of at least a byte per row or column: reject absurd
    // headers before allocating (a merely short file gets "end of file").
    if m as u128 + n as u128 > text_len as u128 {
        return Err(t.error_at_last(
            format!(
                "a header that fits the file ({text_len} bytes cannot hold {m} rows and {n} columns)"
            ),
            format!("m = {m}, n = {n}"),
        ));
    }
    Ok((m as usize, n as usize))
}

/// Parses the column-major layout (rail files).
fn parse_columns(text: &str, origin: &str, costs: Costs) -> Result<SetCoverInstance, CoverError> {
    let mut t = Tokens::new(text, origin);
    let (m, n) = header(&mut t, text.len())?;
    let mut cost = Vec::with_capacity(n);
    let mut cols: Vec<Vec<u32>> = Vec::with_capacity(n);
    let mut seen = vec![u32::MAX; m];
    for j in 0..n {
        cost.push(t.cost(j + 1, n)?);
        let rows = index_list(&mut t, &COLUMNS_LIST_ROWS, j, n, m, &mut seen)?;
        cols.push(rows.into_iter().map(|i| i as u32).collect());
    }
    if let Some(tok) = t.next_token() {
        return Err(t.error_here(
            format!("end of file after the {n} columns"),
            tok.to_string(),
        ));
    }
    if costs == Costs::Unicost {
        cost.iter_mut().for_each(|c| *c = 1.0);
    }
    SetCoverInstance::new(m, cost, cols)
}

/// Parses the row-major layout (`scp*` files).
fn parse_rows(text: &str, origin: &str, costs: Costs) -> Result<SetCoverInstance, CoverError> {
    let mut t = Tokens::new(text, origin);
    let (m, n) = header(&mut t, text.len())?;
    let mut cost = Vec::with_capacity(n);
    for j in 0..n {
        let c = t.cost(j + 1, n)?;
        cost.push(c);
    }
    let mut cols: Vec<Vec<u32>> = vec![Vec::new(); n];
    let mut seen = vec![u32::MAX; n];
    for i in 0..m {
        for j in index_list(&mut t, &ROWS_LIST_COLUMNS, i, m, n, &mut seen)? {
            cols[j].push(i as u32);
        }
    }
    if let Some(tok) = t.next_token() {
        return Err(t.error_here(format!("end of file after the {m} rows"), tok.to_string()));
    }
    if costs == Costs::Unicost {
        cost.iter_mut().for_each(|c| *c = 1.0);
    }
    SetCoverInstance::new(m, cost, cols)
}

/// How a layout's lists and their entries are named in messages, and the bound of an
/// entry (`m` rows or `n` columns).
struct Layout {
    list: &'static str,
    entry: &'static str,
    bound: &'static str,
}

/// The column-major layout: each column lists its rows.
const COLUMNS_LIST_ROWS: Layout = Layout {
    list: "column",
    entry: "row",
    bound: "m",
};

/// The row-major layout: each row lists its columns.
const ROWS_LIST_COLUMNS: Layout = Layout {
    list: "row",
    entry: "column",
    bound: "n",
};

/// Reads list `o` (0-based) of the `of` lists of layout `l`: its entry count (at most
/// `limit`), then that many distinct entries in 1..=`limit`; returns them 0-based.
/// `seen[e] == o` marks an entry this list already has.
fn index_list(
    t: &mut Tokens,
    l: &Layout,
    o: usize,
    of: usize,
    limit: usize,
    seen: &mut [u32],
) -> Result<Vec<usize>, CoverError> {
    let (list, entry) = (l.list, l.entry);
    let k = t.integer_with(|| format!("the {entry} count of {list} {} of {of}", o + 1))?;
    if k > limit as u64 {
        return Err(t.error_at_last(
            format!(
                "a {entry} count for {list} {} of at most {} = {limit}",
                o + 1,
                l.bound
            ),
            k.to_string(),
        ));
    }
    let mut entries = Vec::with_capacity(k as usize);
    for p in 0..k {
        let what = || {
            format!(
                "{entry} index {} of {k} in {list} {} of {of} (an integer in 1..={limit})",
                p + 1,
                o + 1
            )
        };
        let e = t.integer_with(what)?;
        if e == 0 || e > limit as u64 {
            return Err(t.error_at_last(what(), e.to_string()));
        }
        let e = (e - 1) as usize;
        if seen[e] == o as u32 {
            return Err(t.error_at_last(
                format!(
                    "{} ({list} {} lists {entry} {} twice: does its count {k} match?)",
                    what(),
                    o + 1,
                    e + 1
                ),
                (e + 1).to_string(),
            ));
        }
        seen[e] = o as u32;
        entries.push(e);
    }
    Ok(entries)
}

/// Whitespace tokenizer that remembers line and token number for errors.
struct Tokens<'a> {
    origin: &'a str,
    rest: &'a str,
    line: usize,
    /// Line of the last token returned.
    tok_line: usize,
    /// 1-based number of the last token returned.
    tok_index: usize,
}

impl<'a> Tokens<'a> {
    fn new(text: &'a str, origin: &'a str) -> Self {
        Self {
            origin,
            rest: text,
            line: 1,
            tok_line: 1,
            tok_index: 0,
        }
    }

    fn next_token(&mut self) -> Option<&'a str> {
        let bytes = self.rest.as_bytes();
        let mut p = 0;
        while p < bytes.len() && bytes[p].is_ascii_whitespace() {
            if bytes[p] == b'\n' {
                self.line += 1;
            }
            p += 1;
        }
        if p == bytes.len() {
            self.rest = "";
            return None;
        }
        let start = p;
        while p < bytes.len() && !bytes[p].is_ascii_whitespace() {
            p += 1;
        }
        // Splitting at ASCII whitespace keeps char boundaries valid.
        let tok = &self.rest[start..p];
        self.rest = &self.rest[p..];
        self.tok_line = self.line;
        self.tok_index += 1;
        Some(tok)
    }

    fn error_at_last(&self, expected: String, found: String) -> CoverError {
        CoverError::Parse {
            path: self.origin.to_string(),
            line: self.tok_line,
            token: self.tok_index,
            expected,
            found,
        }
    }

    fn error_here(&self, expected: String, found: String) -> CoverError {
        self.error_at_last(expected, found)
    }

    fn eof(&self, expected: String) -> CoverError {
        CoverError::Parse {
            path: self.origin.to_string(),
            line: self.line,
            token: self.tok_index + 1,
            expected,
            found: "end of file".to_string(),
        }
    }

    fn integer(&mut self, what: &str) -> Result<u64, CoverError> {
        self.integer_with(|| what.to_string())
    }

    fn integer_with(&mut self, what: impl Fn() -> String) -> Result<u64, CoverError> {
        let Some(tok) = self.next_token() else {
            return Err(self.eof(what()));
        };
        tok.parse::<u64>()
            .map_err(|_| self.error_at_last(what(), format!("{tok:?}")))
    }

    fn cost(&mut self, j: usize, n: usize) -> Result<f64, CoverError> {
        let what = || format!("the cost of column {j} of {n} (a finite number ≥ 0)");
        let Some(tok) = self.next_token() else {
            return Err(self.eof(what()));
        };
        match tok.parse::<f64>() {
            Ok(c) if c.is_finite() && c >= 0.0 => Ok(c),
            _ => Err(self.error_at_last(what(), format!("{tok:?}"))),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// 3 rows, 4 columns, column-major: (cost, count, rows) per column.
    const RAIL: &str = "3 4\n2 2 1 2\n1 1 3\n3 2 2 3\n1 1 1\n";

    fn err(text: &str, format: Format) -> (usize, usize, String, String) {
        match parse_as(text, "t.txt", Costs::Weighted, format) {
            Err(CoverError::Parse {
                line,
                token,
                expected,
                found,
                ..
            }) => (line, token, expected, found),
            other => panic!("expected a parse error, got {other:?}"),
        }
    }

    #[test]
    fn column_major_file_reads_costs_and_rows() {
        for format in [Format::Columns, Format::Auto] {
            let inst = parse_as(RAIL, "t.txt", Costs::Weighted, format).unwrap();
            assert_eq!((inst.n_rows(), inst.n_cols()), (3, 4));
            assert_eq!(inst.costs(), &[2.0, 1.0, 3.0, 1.0]);
            assert_eq!(inst.cols(), &[vec![0, 1], vec![2], vec![1, 2], vec![0]]);
            assert_eq!(inst.rows(), &[vec![0, 3], vec![0, 2], vec![1, 2]]);
        }
        let uni = parse_as(RAIL, "t.txt", Costs::Unicost, Format::Columns).unwrap();
        assert!(uni.costs().iter().all(|&c| c == 1.0));
        // The same matrix in the row-major layout reads to the same instance.
        let rows = "3 4\n2 1 3 1\n2 1 4\n2 1 3\n2 2 3\n";
        assert_eq!(
            parse(rows, "r.txt", Costs::Weighted).unwrap(),
            parse(RAIL, "t.txt", Costs::Weighted).unwrap()
        );
    }

    #[test]
    fn malformed_column_major_files_name_line_and_expectation() {
        // Row index 0 in column 2 (line 3, token 3 + 4 + 2 = 9).
        let (line, token, exp, found) = err("3 4\n2 2 1 2\n1 1 0\n", Format::Columns);
        assert_eq!((line, token, found.as_str()), (3, 9, "0"));
        assert!(
            exp.contains("row index 1 of 1 in column 2 of 4 (an integer in 1..=3)"),
            "{exp}"
        );
        // Row index above m.
        let (_, _, exp, found) = err("3 1\n1 2 1 4\n", Format::Columns);
        assert_eq!(found, "4");
        assert!(exp.contains("row index 2 of 2 in column 1 of 1"), "{exp}");
        // A row count above m.
        let (line, _, exp, found) = err("3 1\n1\n9 1 2 3\n", Format::Columns);
        assert_eq!((line, found.as_str()), (3, "9"));
        assert!(
            exp.contains("row count for column 1 of at most m = 3"),
            "{exp}"
        );
        // Duplicate row in a column.
        let (_, _, exp, _) = err("3 1\n1 2 2 2\n", Format::Columns);
        assert!(exp.contains("lists row 2 twice"), "{exp}");
        // Negative cost.
        let (line, _, exp, found) = err("3 2\n1 1 1\n-1 1 2\n", Format::Columns);
        assert_eq!((line, found.as_str()), (3, "\"-1\""));
        assert!(exp.contains("cost of column 2 of 2"), "{exp}");
        // Truncated: the file ends inside column 4.
        let (line, _, exp, found) = err(&RAIL[..RAIL.len() - 3], Format::Columns);
        assert_eq!((line, found.as_str()), (5, "end of file"));
        assert!(exp.contains("in column 4 of 4"), "{exp}");
        // Trailing garbage.
        let (line, _, exp, found) = err(&format!("{RAIL}7\n"), Format::Columns);
        assert_eq!((line, found.as_str()), (6, "7"));
        assert!(exp.contains("end of file after the 4 columns"), "{exp}");
    }

    #[test]
    fn auto_reports_the_further_error_and_the_other_reading() {
        // A rail file truncated in its last column: the column-major reading gets further.
        let (line, _, exp, found) = err(&RAIL[..RAIL.len() - 3], Format::Auto);
        assert_eq!((line, found.as_str()), (5, "end of file"));
        assert!(exp.contains("reading the column-major layout"), "{exp}");
        assert!(
            exp.contains("read as row-major the file fails at line"),
            "{exp}"
        );
        // A row-major file with a bad index: the row-major reading fails and is named.
        let (_, _, exp, _) = err("2 2\n1 1\n1 1\n2 1 1\n", Format::Auto);
        assert!(exp.contains("layout; read as"), "{exp}");
    }
}
