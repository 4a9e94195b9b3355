//! Reading the files users hand us (scenes, scenarios, scripts, models)
//! with a stated size cap: a file is parsed whole, so its size bounds the
//! memory its parse takes.

use std::io::Read;
use std::path::Path;

/// The largest text file the tools read (1 MiB: a scene, scenario or
/// script of that size is tens of thousands of entries, far past any real
/// one; a mesh is read by its own reader).
pub const MAX_TEXT_FILE: u64 = 1024 * 1024;

/// The text of `path`, refused (as `InvalidData`, saying the size and the
/// cap) when it is larger than `max` bytes or not UTF-8. Reads at most
/// `max + 1` bytes, whatever the file claims.
pub fn read_capped(path: &Path, max: u64) -> std::io::Result<String> {
    let file = std::fs::File::open(path)?;
    let mut text = String::new();
    let read = file.take(max.saturating_add(1)).read_to_string(&mut text)?;
    if read as u64 > max {
        let size = std::fs::metadata(path).map(|m| m.len()).unwrap_or(read as u64);
        return Err(std::io::Error::new(
            std::io::ErrorKind::InvalidData,
            format!("{size} bytes is more than the {max} bytes such a file may be"),
        ));
    }
    Ok(text)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_file_over_the_cap_is_refused_with_its_size_and_one_under_is_read() {
        let dir = std::env::temp_dir().join(format!("standoff-files-{}", std::process::id()));
        let _ = std::fs::create_dir_all(&dir);
        let p = dir.join("big.toml");
        let _ = std::fs::write(&p, vec![b'#'; 2000]);
        let e = read_capped(&p, 1000).err().map(|e| e.to_string()).unwrap_or_default();
        assert!(e.contains("2000 bytes is more than the 1000 bytes"), "{e}");
        assert_eq!(read_capped(&p, 2000).map(|t| t.len()).unwrap_or(0), 2000);
        let _ = std::fs::remove_dir_all(&dir);
    }
}
