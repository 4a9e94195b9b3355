//! The `.lcm` type language, as far as fingerprints need it, and lcm-gen's
//! fingerprint algorithm.
//!
//! **Base hash** of a struct (lcm-gen's `lcm_struct_hash`): start at
//! 0x12345678 and, member by member, hash the member name; the type name
//! if it is primitive (a nested struct's name is left out so renaming a
//! type keeps it compatible); the number of dimensions; and for each
//! dimension its mode (0 fixed, 1 variable) and its size as written
//! ("3" or "num_joints"). One step is `v = ((v << 8) ^ (v >> 55)) + c` on
//! a signed 64-bit v (arithmetic shift, wrapping), c a signed byte; a
//! string is its length, then its bytes.
//!
//! **Fingerprint** (`_get_hash_recursive`): `h = base + Σ fingerprint(m)`
//! over the members of struct type (once per member, recursion cut on
//! cycles), then rotated left by one bit.

use std::collections::HashMap;

/// Primitive LCM types.
pub const PRIMITIVES: [&str; 9] =
    ["int8_t", "int16_t", "int32_t", "int64_t", "byte", "float", "double", "string", "boolean"];

/// One dimension of an array member.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Dim {
    /// A size written as a number.
    Fixed(String),
    /// A size given by a member (its name).
    Variable(String),
}

/// A struct member.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Member {
    /// Its type as written (`double`, `proximity_t`).
    pub type_name: String,
    /// Its name.
    pub name: String,
    /// Its array dimensions (none for a scalar).
    pub dims: Vec<Dim>,
}

/// A constant of a struct (`const int32_t A = 1, B = 2;`).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Const {
    /// Its type as written.
    pub type_name: String,
    /// Its name.
    pub name: String,
    /// The value as written.
    pub value: String,
}

/// A parsed struct.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Struct {
    /// The package (`standoff`, `drake`).
    pub package: String,
    /// The struct's name.
    pub name: String,
    /// Its members in order.
    pub members: Vec<Member>,
    /// Its constants (they do not enter the fingerprint).
    pub consts: Vec<Const>,
}

impl Struct {
    /// `package.name`.
    pub fn full_name(&self) -> String {
        if self.package.is_empty() { self.name.clone() } else { format!("{}.{}", self.package, self.name) }
    }
}

/// A schema error.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SchemaError {
    #[error("{0}: parse error: {1}")]
    /// A source that does not parse: the file and why.
    Parse(String, String),
    #[error("unknown type `{0}`")]
    /// A member of a type no source defines.
    UnknownType(String),
}

fn tokens(src: &str) -> Vec<String> {
    // Strip comments, then split on whitespace and the punctuation LCM uses.
    let mut clean = String::with_capacity(src.len());
    let mut rest = src;
    while !rest.is_empty() {
        if let Some(r) = rest.strip_prefix("//") {
            rest = r.find('\n').map_or("", |i| &r[i..]);
        } else if let Some(r) = rest.strip_prefix("/*") {
            rest = r.find("*/").map_or("", |i| &r[i + 2..]);
        } else {
            let c = rest.chars().next().unwrap_or(' ');
            clean.push(c);
            rest = &rest[c.len_utf8()..];
        }
    }
    let mut out = Vec::new();
    let mut cur = String::new();
    for c in clean.chars() {
        if c.is_whitespace() || "{}[];,=".contains(c) {
            if !cur.is_empty() {
                out.push(std::mem::take(&mut cur));
            }
            if !c.is_whitespace() {
                out.push(c.to_string());
            }
        } else {
            cur.push(c);
        }
    }
    if !cur.is_empty() {
        out.push(cur);
    }
    out
}

/// Parse the structs of one `.lcm` source (`file` names it in errors).
pub fn parse(src: &str, file: &str) -> Result<Vec<Struct>, SchemaError> {
    let mut p = Tokens { t: tokens(src), i: 0, file };
    let mut package = String::new();
    let mut out = Vec::new();
    while let Some(tok) = p.t.get(p.i).cloned() {
        p.i += 1;
        match tok.as_str() {
            "package" => {
                package = p.next()?;
                p.expect(";", "after the package name")?;
            }
            "struct" => {
                let name = p.next()?;
                p.expect("{", "after the struct's name")?;
                let (members, consts) = p.body()?;
                out.push(Struct { package: package.clone(), name, members, consts });
            }
            other => return Err(p.err(&format!("unexpected `{other}`"))),
        }
    }
    Ok(out)
}

/// The tokens of one source and the parser's place in them.
struct Tokens<'a> {
    t: Vec<String>,
    i: usize,
    file: &'a str,
}

impl Tokens<'_> {
    fn err(&self, m: &str) -> SchemaError {
        SchemaError::Parse(self.file.to_owned(), m.to_owned())
    }

    fn next(&mut self) -> Result<String, SchemaError> {
        let tok = self.t.get(self.i).cloned().ok_or_else(|| self.err("unexpected end of file"))?;
        self.i += 1;
        Ok(tok)
    }

    fn expect(&mut self, want: &str, what: &str) -> Result<(), SchemaError> {
        if self.next()? == want { Ok(()) } else { Err(self.err(&format!("expected `{want}` {what}"))) }
    }

    /// `;` ends a declaration, `,` continues it (true).
    fn more(&mut self) -> Result<bool, SchemaError> {
        match self.next()?.as_str() {
            ";" => Ok(false),
            "," => Ok(true),
            other => Err(self.err(&format!("expected `;` or `,`, found `{other}`"))),
        }
    }

    /// A struct's members and constants, up to its closing `}`.
    fn body(&mut self) -> Result<(Vec<Member>, Vec<Const>), SchemaError> {
        let (mut members, mut consts) = (Vec::new(), Vec::new());
        loop {
            let tok = self.next()?;
            match tok.as_str() {
                "}" => return Ok((members, consts)),
                "const" => self.constants(&mut consts)?,
                _ => self.members(tok, &mut members)?,
            }
        }
    }

    /// `const TYPE NAME = VALUE (, NAME = VALUE)* ;`
    fn constants(&mut self, consts: &mut Vec<Const>) -> Result<(), SchemaError> {
        let type_name = self.next()?;
        loop {
            let name = self.next()?;
            self.expect("=", "in a constant")?;
            let value = self.next()?;
            consts.push(Const { type_name: type_name.clone(), name, value });
            if !self.more()? {
                return Ok(());
            }
        }
    }

    /// `TYPE NAME([SIZE])* (, NAME([SIZE])*)* ;`
    fn members(&mut self, type_name: String, members: &mut Vec<Member>) -> Result<(), SchemaError> {
        loop {
            let name = self.next()?;
            let mut dims = Vec::new();
            while self.t.get(self.i).is_some_and(|t| t == "[") {
                self.i += 1;
                let size = self.next()?;
                self.expect("]", "after an array size")?;
                dims.push(if size.chars().all(|c| c.is_ascii_digit()) {
                    Dim::Fixed(size)
                } else {
                    Dim::Variable(size)
                });
            }
            members.push(Member { type_name: type_name.clone(), name, dims });
            if !self.more()? {
                return Ok(());
            }
        }
    }
}

#[inline]
fn step(v: i64, c: i8) -> i64 {
    ((v << 8) ^ (v >> 55)).wrapping_add(c as i64)
}

fn step_str(mut v: i64, s: &str) -> i64 {
    // lcm-gen hashes the length's low byte only.
    v = step(v, s.len().to_le_bytes()[0] as i8);
    for b in s.bytes() {
        v = step(v, b as i8);
    }
    v
}

/// The base hash of a struct (lcm-gen's `lcm_struct_hash`).
pub fn base_hash(s: &Struct) -> i64 {
    let mut v: i64 = 0x12345678;
    for m in &s.members {
        v = step_str(v, &m.name);
        if PRIMITIVES.contains(&m.type_name.as_str()) {
            v = step_str(v, &m.type_name);
        }
        v = step(v, m.dims.len().to_le_bytes()[0] as i8);
        for d in &m.dims {
            let (mode, size) = match d {
                Dim::Fixed(s) => (0, s),
                Dim::Variable(s) => (1, s),
            };
            v = step(v, mode);
            v = step_str(v, size);
        }
    }
    v
}

/// A set of structs, for resolving nested types.
#[derive(Debug, Clone, Default)]
pub struct Registry {
    structs: HashMap<String, Struct>,
}

impl Registry {
    /// Add every struct of a source.
    pub fn add_source(&mut self, src: &str, file: &str) -> Result<(), SchemaError> {
        for s in parse(src, file)? {
            self.structs.insert(s.full_name(), s);
        }
        Ok(())
    }

    /// The struct named `package.name`.
    pub fn get(&self, full_name: &str) -> Option<&Struct> {
        self.structs.get(full_name)
    }

    fn resolve(&self, package: &str, type_name: &str) -> Option<&Struct> {
        if type_name.contains('.') {
            self.get(type_name)
        } else {
            self.get(&format!("{package}.{type_name}"))
        }
    }

    /// The fingerprint of `full_name` (lcm-gen's `_get_hash_recursive`).
    pub fn fingerprint(&self, full_name: &str) -> Result<u64, SchemaError> {
        self.recursive(full_name, &mut Vec::new())
    }

    fn recursive(&self, full_name: &str, parents: &mut Vec<String>) -> Result<u64, SchemaError> {
        if parents.iter().any(|p| p == full_name) {
            return Ok(0);
        }
        let s = self.get(full_name).ok_or_else(|| SchemaError::UnknownType(full_name.to_owned()))?;
        parents.push(full_name.to_owned());
        let mut h = base_hash(s) as u64;
        for m in &s.members {
            if !PRIMITIVES.contains(&m.type_name.as_str()) {
                let nested = self
                    .resolve(&s.package, &m.type_name)
                    .ok_or_else(|| SchemaError::UnknownType(m.type_name.clone()))?;
                h = h.wrapping_add(self.recursive(&nested.full_name(), parents)?);
            }
        }
        parents.pop();
        Ok(h.rotate_left(1))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_members_arrays_and_skips_constants() {
        let s = parse(
            "package p; /* c */ struct t { int32_t n; // x\n double a[n], b[3][n]; const int8_t K = 1, L = 2; string s; }",
            "t.lcm",
        )
        .unwrap(); // ok: unit test
        assert_eq!(s.len(), 1);
        let m = &s[0].members;
        assert_eq!(m.len(), 4);
        assert_eq!(m[1].dims, vec![Dim::Variable("n".into())]);
        assert_eq!(m[2].dims, vec![Dim::Fixed("3".into()), Dim::Variable("n".into())]);
        assert_eq!(m[3].type_name, "string");
        let c = &s[0].consts;
        assert_eq!(c.len(), 2);
        assert_eq!((c[1].type_name.as_str(), c[1].name.as_str(), c[1].value.as_str()), ("int8_t", "L", "2"));
    }

    #[test]
    fn broken_sources_are_refused() {
        assert!(parse("struct t { int32_t n }", "x").is_err());
        assert!(parse("struct t { int32_t n[3; }", "x").is_err());
        assert!(parse("banana", "x").is_err());
        assert!(parse("struct t { const int8_t K 1; }", "x").is_err());
    }
}
