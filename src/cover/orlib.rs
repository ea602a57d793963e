//! Reader for Beasley's OR-Library set-cover format.
//!
//! ```text
//! m n
//! c_1 … c_n                       (n column costs)
//! for each row i = 1..m:  k_i  j_1 … j_{k_i}   (k_i 1-based column indices)
//! ```
//! Whitespace (spaces, tabs, newlines) is free-form: numbers may wrap across lines anywhere.
//! Anything after the last row other than whitespace is an error, as are a cost that is
//! negative or not a number, a column index of 0 or above `n`, a duplicate index within a
//! row, and a file that ends early. Every error names the file, the line, the 1-based token
//! number, what was found and what was expected there.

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

/// Reads an OR-Library set-cover file.
pub fn read(path: impl AsRef<Path>, costs: Costs) -> Result<SetCoverInstance, CoverError> {
    let path = path.as_ref();
    let text = std::fs::read_to_string(path).map_err(|source| CoverError::Io {
        path: path.display().to_string(),
        source,
    })?;
    parse(&text, &path.display().to_string(), costs)
}

/// Parses OR-Library text; `origin` names the source in errors (a path, or e.g. `"<memory>"`).
pub fn parse(text: &str, origin: &str, costs: Costs) -> Result<SetCoverInstance, CoverError> {
    let mut t = Tokens::new(text, origin);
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
    // Every column needs a cost token and every row a count token, each at least a byte:
    // reject absurd headers before allocating (a merely short file gets "end of file").
    if m as u128 + n as u128 > text.len() as u128 {
        return Err(t.error_at_last(
            format!(
                "a header that fits the file ({} bytes cannot hold {m} rows and {n} columns)",
                text.len()
            ),
            format!("m = {m}, n = {n}"),
        ));
    }
    let (m, n) = (m as usize, n as usize);
    let mut cost = Vec::with_capacity(n);
    for j in 0..n {
        let c = t.cost(j + 1, n)?;
        cost.push(c);
    }
    let mut cols: Vec<Vec<u32>> = vec![Vec::new(); n];
    let mut seen = vec![u32::MAX; n];
    for i in 0..m {
        let k = t.integer_with(|| format!("the column count of row {} of {m}", i + 1))?;
        if k > n as u64 {
            return Err(t.error_at_last(
                format!("a column count for row {} of at most n = {n}", i + 1),
                k.to_string(),
            ));
        }
        for p in 0..k {
            let what = || {
                format!(
                    "column index {} of {k} in row {} of {m} (an integer in 1..={n})",
                    p + 1,
                    i + 1
                )
            };
            let j = t.integer_with(what)?;
            if j == 0 || j > n as u64 {
                return Err(t.error_at_last(what(), j.to_string()));
            }
            let j = (j - 1) as usize;
            if seen[j] == i as u32 {
                return Err(t.error_at_last(
                    format!(
                        "{} (row {} lists column {} twice: does its count {k} match?)",
                        what(),
                        i + 1,
                        j + 1
                    ),
                    (j + 1).to_string(),
                ));
            }
            seen[j] = i as u32;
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
