//! Generates the message types from `lcmtypes/*.lcm` (the one list of
//! types), with the crate's own schema parser and fingerprint algorithm:
//! one Rust struct per LCM struct, its `.lcm` constants as associated
//! constants, `encode_body` and an allocation-free `decode_body_into`,
//! and the fingerprint computed here, at build time.
//!
//! Rules (documented in `src/types.rs`):
//! - `int8_t`…`int64_t`, `byte`, `float`, `double`, `boolean`, `string`
//!   become `i8`…`i64`, `u8`, `f32`, `f64`, `bool`, `String`; a nested
//!   struct `x_t` (or Drake's `lcmt_x`) becomes `X`.
//! - A fixed array `T a[N]` becomes `[T; N]`; a variable array `T a[n]`
//!   becomes `Vec<T>`, and its length member `n` is not a field: it is
//!   written as the length of the first array that names it, and every
//!   later array naming it is written to that length (missing elements as
//!   their default, extra ones not written), as LCM requires.
//! - Decoding checks each length against what the rest of the message can
//!   hold before it reserves anything.
//! - Arrays of more than one dimension are refused (no shipped type has
//!   one): the build fails and says which member.

#[path = "src/schema.rs"]
#[allow(dead_code)]
mod schema;

use schema::{Dim, Member, PRIMITIVES, Registry, Struct};
use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

fn main() {
    let dir = PathBuf::from(std::env::var("CARGO_MANIFEST_DIR").unwrap_or_default()).join("../lcmtypes");
    println!("cargo:rerun-if-changed={}", dir.display());
    println!("cargo:rerun-if-changed=src/schema.rs");
    match generate(&dir) {
        Ok(code) => {
            let out = PathBuf::from(std::env::var("OUT_DIR").unwrap_or_default()).join("types.rs");
            if let Err(e) = std::fs::write(&out, code) {
                fail(&format!("writing {}: {e}", out.display()));
            }
        }
        Err(e) => fail(&e),
    }
}

fn fail(msg: &str) -> ! {
    eprintln!("standoff-lcm build: {msg}");
    println!("cargo:warning=standoff-lcm: {msg}");
    std::process::exit(1);
}

/// One `.lcm` file: its name, path and text.
struct Source {
    file: String,
    path: PathBuf,
    text: String,
}

fn sources(dir: &Path) -> Result<Vec<Source>, String> {
    let mut out = Vec::new();
    let entries = std::fs::read_dir(dir).map_err(|e| format!("reading {}: {e}", dir.display()))?;
    for e in entries {
        let path = e.map_err(|e| e.to_string())?.path();
        if path.extension().is_some_and(|x| x == "lcm") {
            println!("cargo:rerun-if-changed={}", path.display());
            let text =
                std::fs::read_to_string(&path).map_err(|e| format!("reading {}: {e}", path.display()))?;
            let file = path.file_name().map(|f| f.to_string_lossy().into_owned()).unwrap_or_default();
            out.push(Source { file, path, text });
        }
    }
    out.sort_by(|a, b| a.file.cmp(&b.file));
    Ok(out)
}

/// `servo_command_t` → `ServoCommand`, `lcmt_iiwa_status` → `IiwaStatus`.
fn rust_name(lcm: &str) -> String {
    let base = lcm.rsplit('.').next().unwrap_or(lcm);
    let base = base.strip_prefix("lcmt_").unwrap_or(base);
    let base = base.strip_suffix("_t").unwrap_or(base);
    base.split('_')
        .map(|w| {
            let mut c = w.chars();
            c.next().map(|f| f.to_ascii_uppercase().to_string() + c.as_str()).unwrap_or_default()
        })
        .collect()
}

fn prim_rust(t: &str) -> Option<&'static str> {
    Some(match t {
        "int8_t" => "i8",
        "int16_t" => "i16",
        "int32_t" => "i32",
        "int64_t" => "i64",
        "byte" => "u8",
        "float" => "f32",
        "double" => "f64",
        "boolean" => "bool",
        "string" => "String",
        _ => return None,
    })
}

/// The codec method for a primitive (`e.i64(…)`, `d.i64()`): the Rust
/// type's name, `string` for strings.
fn method(t: &str) -> &'static str {
    prim_rust(t).filter(|r| *r != "String").unwrap_or("string")
}

/// Doc comments from the `.lcm` text: the `//` lines right above a
/// `struct` line or a member declaration (by member name).
#[derive(Default)]
struct Docs {
    structs: BTreeMap<String, String>,
    members: BTreeMap<(String, String), String>,
}

fn docs(text: &str) -> Docs {
    let mut d = Docs::default();
    let mut pending: Vec<String> = Vec::new();
    let mut current = String::new();
    for line in text.lines() {
        let l = line.trim();
        if let Some(c) = l.strip_prefix("//") {
            pending.push(c.trim().to_owned());
            continue;
        }
        if l.is_empty() {
            pending.clear();
            continue;
        }
        let doc = pending.join("\n");
        pending.clear();
        if let Some(rest) = l.strip_prefix("struct ") {
            current = rest.split(|c: char| c == '{' || c.is_whitespace()).next().unwrap_or("").to_owned();
            d.structs.insert(current.clone(), doc);
        } else if l.ends_with(';') && !l.starts_with("const") && !l.starts_with("package") && !doc.is_empty()
        {
            let body = l.trim_end_matches(';');
            let mut parts = body.splitn(2, char::is_whitespace);
            let _ty = parts.next();
            for name in parts.next().unwrap_or("").split(',') {
                let name = name.split('[').next().unwrap_or("").trim();
                d.members.insert((current.clone(), name.to_owned()), doc.clone());
            }
        }
    }
    d
}

fn doc_lines(out: &mut String, indent: &str, doc: &str) {
    for l in doc.lines() {
        let _ = writeln!(out, "{indent}/// {l}");
    }
}

/// What the generator knows of every struct: for the minimum sizes and
/// the nested types.
struct Ctx<'a> {
    by_name: BTreeMap<String, &'a Struct>,
}

impl Ctx<'_> {
    fn nested(&self, s: &Struct, t: &str) -> Result<&Struct, String> {
        let full = if t.contains('.') { t.to_owned() } else { format!("{}.{t}", s.package) };
        self.by_name.get(&full).copied().ok_or_else(|| format!("{}: unknown type `{t}`", s.full_name()))
    }

    /// The fewest bytes an element of type `t` takes on the wire.
    fn min_size(&self, s: &Struct, t: &str) -> Result<usize, String> {
        Ok(match t {
            "int8_t" | "byte" | "boolean" => 1,
            "int16_t" => 2,
            "int32_t" | "float" => 4,
            "int64_t" | "double" => 8,
            "string" => 5,
            _ => {
                let n = self.nested(s, t)?;
                let mut sum = 0;
                for m in &n.members {
                    sum += match m.dims.as_slice() {
                        [] => self.min_size(n, &m.type_name)?,
                        [Dim::Fixed(k)] => {
                            k.parse::<usize>().map_err(|e| e.to_string())? * self.min_size(n, &m.type_name)?
                        }
                        _ => 0,
                    };
                }
                sum
            }
        })
    }
}

/// The length members of `s`: name → the arrays that name it, in order.
fn length_members(s: &Struct) -> BTreeMap<String, Vec<&Member>> {
    let mut out: BTreeMap<String, Vec<&Member>> = BTreeMap::new();
    for m in &s.members {
        if let [Dim::Variable(n)] = m.dims.as_slice() {
            out.entry(n.clone()).or_default().push(m);
        }
    }
    out
}

fn field_type(ctx: &Ctx<'_>, s: &Struct, m: &Member) -> Result<String, String> {
    let elem = match prim_rust(&m.type_name) {
        Some(p) => p.to_owned(),
        None => rust_name(&ctx.nested(s, &m.type_name)?.full_name()),
    };
    Ok(match m.dims.as_slice() {
        [] => elem,
        [Dim::Fixed(n)] => format!("[{elem}; {n}]"),
        [Dim::Variable(_)] => format!("Vec<{elem}>"),
        _ => {
            return Err(format!(
                "{}.{}: arrays of more than one dimension are not supported",
                s.full_name(),
                m.name
            ));
        }
    })
}

/// Encode one element: `expr` is a field (`self.f`, `by_ref` false) or a
/// reference (`x`, `by_ref` true).
fn encode_one(m: &Member, expr: &str, by_ref: bool) -> String {
    let (val, borrow) =
        if by_ref { (format!("*{expr}"), expr.to_owned()) } else { (expr.to_owned(), format!("&{expr}")) };
    if m.type_name == "string" {
        format!("e.string({borrow});")
    } else if PRIMITIVES.contains(&m.type_name.as_str()) {
        format!("e.{}({val});", method(&m.type_name))
    } else {
        format!("{expr}.encode_body(e);")
    }
}

/// Decode one element into a field (`self.f`) or through a reference (`x`).
fn decode_one(m: &Member, place: &str, by_ref: bool) -> String {
    let (slot, borrow) = if by_ref {
        (format!("*{place}"), place.to_owned())
    } else {
        (place.to_owned(), format!("&mut {place}"))
    };
    if m.type_name == "string" {
        format!("d.string_into({borrow})?;")
    } else if PRIMITIVES.contains(&m.type_name.as_str()) {
        format!("{slot} = d.{}()?;", method(&m.type_name))
    } else {
        format!("{place}.decode_body_into(d)?;")
    }
}

fn generate_struct(
    ctx: &Ctx<'_>,
    s: &Struct,
    src: &Source,
    docs: &Docs,
    out: &mut String,
) -> Result<(), String> {
    let name = rust_name(&s.full_name());
    let lengths = length_members(s);
    let doc = docs.structs.get(&s.name).cloned().unwrap_or_default();
    let _ = writeln!(out, "/// `{}` (`lcmtypes/{}`).", s.full_name(), src.file);
    if !doc.is_empty() {
        let _ = writeln!(out, "///");
        doc_lines(out, "", &doc);
    }
    let _ = writeln!(out, "#[derive(Debug, Clone, PartialEq, Default)]\npub struct {name} {{");
    for m in &s.members {
        if lengths.contains_key(&m.name) {
            continue;
        }
        let dims: String = m
            .dims
            .iter()
            .map(|d| match d {
                Dim::Fixed(n) | Dim::Variable(n) => format!("[{n}]"),
            })
            .collect();
        let _ = writeln!(out, "    /// `{} {}{dims}`", m.type_name, m.name);
        if let Some(d) = docs.members.get(&(s.name.clone(), m.name.clone())) {
            let _ = writeln!(out, "    ///");
            doc_lines(out, "    ", d);
        }
        let _ = writeln!(out, "    pub {}: {},", m.name, field_type(ctx, s, m)?);
    }
    let _ = writeln!(out, "}}\n");
    if !s.consts.is_empty() {
        let _ = writeln!(out, "impl {name} {{");
        for c in &s.consts {
            let ty = prim_rust(&c.type_name)
                .filter(|t| *t != "String" && *t != "bool")
                .ok_or_else(|| format!("{}: constant {} of type {}", s.full_name(), c.name, c.type_name))?;
            let _ =
                writeln!(out, "    /// `const {} {} = {}` in the `.lcm` file.", c.type_name, c.name, c.value);
            let _ = writeln!(out, "    pub const {}: {ty} = {};", c.name, c.value);
        }
        let _ = writeln!(out, "}}\n");
    }
    Ok(())
}

/// The encode and decode lines of one member (a length member writes the
/// length of its first array; arrays follow the rules in the header).
fn member_codec(
    ctx: &Ctx<'_>,
    s: &Struct,
    m: &Member,
    lengths: &BTreeMap<String, Vec<&Member>>,
    enc: &mut String,
    dec: &mut String,
) -> Result<(), String> {
    let f = &m.name;
    if let Some(arrays) = lengths.get(f) {
        return length_codec(ctx, s, m, arrays, enc, dec);
    }
    match m.dims.as_slice() {
        [] => {
            let _ = writeln!(enc, "        {}", encode_one(m, &format!("self.{f}"), false));
            let _ = writeln!(dec, "        {}", decode_one(m, &format!("self.{f}"), false));
        }
        [Dim::Fixed(_)] => {
            let _ = writeln!(
                enc,
                "        for x in &self.{f} {{\n            {}\n        }}",
                encode_one(m, "x", true)
            );
            if m.type_name == "double" {
                let _ = writeln!(dec, "        self.{f} = d.f64_array()?;");
            } else {
                let _ = writeln!(
                    dec,
                    "        for x in &mut self.{f} {{\n            {}\n        }}",
                    decode_one(m, "x", true)
                );
            }
        }
        [Dim::Variable(n)] => variable_array_codec(ctx, s, m, n, lengths, enc, dec)?,
        _ => {
            return Err(format!(
                "{}.{f}: arrays of more than one dimension are not supported",
                s.full_name()
            ));
        }
    }
    Ok(())
}

/// A length member: it writes its first array's length and, decoding,
/// checks the length against the bytes left (each element's least size).
fn length_codec(
    ctx: &Ctx<'_>,
    s: &Struct,
    m: &Member,
    arrays: &[&Member],
    enc: &mut String,
    dec: &mut String,
) -> Result<(), String> {
    let f = &m.name;
    let first = arrays.first().map(|a| a.name.clone()).unwrap_or_default();
    let ty = prim_rust(&m.type_name)
        .ok_or_else(|| format!("{}.{f}: a length must be an integer", s.full_name()))?;
    let _ = writeln!(enc, "        let n_{f} = self.{first}.len();");
    let _ = writeln!(enc, "        e.{}(n_{f} as {ty});", method(&m.type_name));
    let mut min = 0;
    for a in arrays {
        min += ctx.min_size(s, &a.type_name)?;
    }
    let _ = writeln!(dec, "        let n_{f} = i64::from(d.{}()?);", method(&m.type_name));
    let _ = writeln!(dec, "        let n_{f} = d.length(n_{f}, {min})?;");
    Ok(())
}

/// `T a[n]`: the first array of length `n` is written as it is; a later
/// one is written to the first's length (LCM has one length), padded with
/// defaults or cut.
fn variable_array_codec(
    ctx: &Ctx<'_>,
    s: &Struct,
    m: &Member,
    n: &str,
    lengths: &BTreeMap<String, Vec<&Member>>,
    enc: &mut String,
    dec: &mut String,
) -> Result<(), String> {
    let f = &m.name;
    let first = lengths.get(n).and_then(|a| a.first()).is_some_and(|a| a.name == *f);
    if first {
        let _ = writeln!(
            enc,
            "        for x in &self.{f} {{\n            {}\n        }}",
            encode_one(m, "x", true)
        );
    } else {
        // Written to the first array's length (LCM has one length).
        let one = if m.type_name == "string" {
            format!("e.string(self.{f}.get(i).map_or(\"\", String::as_str));")
        } else if PRIMITIVES.contains(&m.type_name.as_str()) {
            format!("e.{}(self.{f}.get(i).copied().unwrap_or_default());", method(&m.type_name))
        } else {
            let t = rust_name(&ctx.nested(s, &m.type_name)?.full_name());
            format!(
                "match self.{f}.get(i) {{\n                Some(x) => x.encode_body(e),\n                None => {t}::default().encode_body(e),\n            }}"
            )
        };
        let _ = writeln!(enc, "        for i in 0..n_{n} {{\n            {one}\n        }}");
    }
    if m.type_name == "double" {
        let _ = writeln!(dec, "        d.f64s_into(n_{n}, &mut self.{f})?;");
    } else {
        let _ = writeln!(
            dec,
            "        self.{f}.resize_with(n_{n}, Default::default);\n        for x in &mut self.{f} {{\n            {}\n        }}",
            decode_one(m, "x", true)
        );
    }
    Ok(())
}

fn generate_codec(ctx: &Ctx<'_>, s: &Struct, fingerprint: u64, out: &mut String) -> Result<(), String> {
    let name = rust_name(&s.full_name());
    let lengths = length_members(s);
    let mut enc = String::new();
    let mut dec = String::new();
    for m in &s.members {
        member_codec(ctx, s, m, &lengths, &mut enc, &mut dec)?;
    }
    let cast_allow = if lengths.is_empty() {
        ""
    } else {
        // A Vec longer than the length type holds cannot be sent; LCM
        // types hold joint vectors and report lists.
        "    #[allow(clippy::cast_possible_truncation, clippy::cast_possible_wrap)]\n"
    };
    let _ = writeln!(
        out,
        "impl LcmType for {name} {{\n    const NAME: &'static str = \"{}\";\n    fn fingerprint() -> u64 {{\n        {fingerprint:#018x}\n    }}\n{cast_allow}    fn encode_body(&self, e: &mut Encoder<'_>) {{\n{enc}    }}\n    fn decode_body_into(&mut self, d: &mut Decoder<'_>) -> Result<(), DecodeError> {{\n{dec}        Ok(())\n    }}\n}}\n",
        s.full_name()
    );
    Ok(())
}

fn generate(dir: &Path) -> Result<String, String> {
    let sources = sources(dir)?;
    let mut parsed: Vec<(usize, Struct)> = Vec::new();
    let mut registry = Registry::default();
    for (i, src) in sources.iter().enumerate() {
        registry.add_source(&src.text, &src.file).map_err(|e| e.to_string())?;
        for s in schema::parse(&src.text, &src.file).map_err(|e| e.to_string())? {
            parsed.push((i, s));
        }
    }
    let ctx = Ctx { by_name: parsed.iter().map(|(_, s)| (s.full_name(), s)).collect() };
    let mut out = String::from("// Generated by lcm/build.rs from lcmtypes/*.lcm: do not edit.\n\n");
    for (i, s) in &parsed {
        let src = &sources[*i];
        generate_struct(&ctx, s, src, &docs(&src.text), &mut out)?;
        let fp = registry.fingerprint(&s.full_name()).map_err(|e| e.to_string())?;
        generate_codec(&ctx, s, fp, &mut out)?;
    }
    let n = sources.len();
    let _ = writeln!(out, "/// The `.lcm` sources, as shipped in `lcmtypes/`: (file name, text).");
    let _ = writeln!(out, "pub const SOURCES: [(&str, &str); {n}] = [");
    for src in &sources {
        let _ = writeln!(out, "    ({:?}, include_str!({:?})),", src.file, src.path.display().to_string());
    }
    let _ = writeln!(out, "];\n");
    let names: Vec<String> = parsed.iter().map(|(_, s)| rust_name(&s.full_name())).collect();
    let _ = writeln!(out, "/// Every message type, in file order: `v.visit::<T>()` for each.");
    let _ = writeln!(out, "pub fn visit_all<V: Visit>(v: &mut V) {{");
    for n in &names {
        let _ = writeln!(out, "    v.visit::<{n}>();");
    }
    let _ = writeln!(out, "}}\n");
    let _ = writeln!(out, "/// How many message types there are.\npub const COUNT: usize = {};", names.len());
    Ok(out)
}
