//! Is a zip archive whole? Checkpoints are `torch.save` files, which are zip archives (entries
//! stored uncompressed, zip64 end records), so the orchestrator checks them without PyTorch: the
//! end records, the central directory, each entry's local header and data inside the file, and,
//! on a [`Depth::Contents`] check, the CRC-32 of every stored entry.

use std::fs::File;
use std::io::{Read, Seek, SeekFrom};
use std::path::Path;

const END: u32 = 0x0605_4b50;
const ZIP64_LOCATOR: u32 = 0x0706_4b50;
const ZIP64_END: u32 = 0x0606_4b50;
const CENTRAL: u32 = 0x0201_4b50;
const LOCAL: u32 = 0x0403_4b50;
/// The end record: 22 bytes and a comment of up to 65535.
const END_LEN: u64 = 22;
const MAX_COMMENT: u64 = 65_535;

/// How thoroughly [`check`] looks.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Depth {
    /// The records and every entry's extent (reads a few kilobytes): catches a cut file.
    Structure,
    /// Also the CRC-32 of every uncompressed entry (reads the whole file): catches changed bytes.
    Contents,
}

/// Where the central directory is, from the end records.
struct Directory {
    entries: u64,
    size: u64,
    offset: u64,
    /// Where the end records start: the directory must end before.
    end: u64,
}

/// One entry of the central directory.
struct Entry {
    name: String,
    method: u16,
    crc: u32,
    compressed: u64,
    local: u64,
}

/// Check the archive at `path`; the error says what is wrong with it.
pub fn check(path: &Path, depth: Depth) -> Result<(), String> {
    let mut f = File::open(path).map_err(|e| e.to_string())?;
    let len = f.metadata().map_err(|e| e.to_string())?.len();
    let dir = end_records(&mut f, len)?;
    let entries = central_directory(&mut f, &dir)?;
    if entries.is_empty() {
        return Err("the archive holds no entries".into());
    }
    for e in &entries {
        entry(&mut f, e, dir.offset, depth)?;
    }
    Ok(())
}

fn read_at(f: &mut File, offset: u64, len: u64) -> Result<Vec<u8>, String> {
    let mut buf = vec![0u8; usize::try_from(len).map_err(|e| e.to_string())?];
    f.seek(SeekFrom::Start(offset)).map_err(|e| e.to_string())?;
    f.read_exact(&mut buf).map_err(|e| format!("reading {len} bytes at offset {offset}: {e}"))?;
    Ok(buf)
}

fn u16_at(b: &[u8], at: usize) -> u16 {
    u16::from_le_bytes([b[at], b[at + 1]])
}

fn u32_at(b: &[u8], at: usize) -> u32 {
    u32::from_le_bytes([b[at], b[at + 1], b[at + 2], b[at + 3]])
}

fn u64_at(b: &[u8], at: usize) -> u64 {
    let mut x = [0u8; 8];
    x.copy_from_slice(&b[at..at + 8]);
    u64::from_le_bytes(x)
}

/// The end-of-central-directory record (and the zip64 one where it is present).
fn end_records(f: &mut File, len: u64) -> Result<Directory, String> {
    if len < END_LEN {
        return Err(format!("{len} bytes is too short for a zip archive"));
    }
    let tail_len = len.min(END_LEN + MAX_COMMENT);
    let tail = read_at(f, len - tail_len, tail_len)?;
    let pos = (0..=tail.len() - END_LEN as usize)
        .rev()
        .find(|&p| u32_at(&tail, p) == END && usize::from(u16_at(&tail, p + 20)) == tail.len() - p - END_LEN as usize)
        .ok_or("no end-of-archive record: the file is cut short (a torn write) or is not a zip archive")?;
    let end_at = len - tail_len + pos as u64;
    let mut dir = Directory {
        entries: u64::from(u16_at(&tail, pos + 10)),
        size: u64::from(u32_at(&tail, pos + 12)),
        offset: u64::from(u32_at(&tail, pos + 16)),
        end: end_at,
    };
    if end_at >= 20 {
        let locator = read_at(f, end_at - 20, 20)?;
        if u32_at(&locator, 0) == ZIP64_LOCATOR {
            let at = u64_at(&locator, 8);
            if at.checked_add(56).is_none_or(|e| e > end_at - 20) {
                return Err(format!("the zip64 end record's offset {at} is outside the file"));
            }
            let rec = read_at(f, at, 56)?;
            if u32_at(&rec, 0) != ZIP64_END {
                return Err(format!("no zip64 end record at offset {at}"));
            }
            dir = Directory { entries: u64_at(&rec, 32), size: u64_at(&rec, 40), offset: u64_at(&rec, 48), end: at };
        }
    }
    if dir.offset.checked_add(dir.size).is_none_or(|e| e > dir.end) {
        return Err(format!(
            "the central directory ({} bytes at offset {}) runs past the end records at {}",
            dir.size, dir.offset, dir.end
        ));
    }
    Ok(dir)
}

/// The entries of the central directory.
fn central_directory(f: &mut File, dir: &Directory) -> Result<Vec<Entry>, String> {
    let b = read_at(f, dir.offset, dir.size)?;
    let mut out = Vec::new();
    let mut p = 0usize;
    for i in 0..dir.entries {
        if p + 46 > b.len() || u32_at(&b, p) != CENTRAL {
            return Err(format!("the central directory is cut short at entry {} of {}", i + 1, dir.entries));
        }
        let (n, m, k) =
            (usize::from(u16_at(&b, p + 28)), usize::from(u16_at(&b, p + 30)), usize::from(u16_at(&b, p + 32)));
        if p + 46 + n + m + k > b.len() {
            return Err(format!("the central directory is cut short at entry {} of {}", i + 1, dir.entries));
        }
        let name = String::from_utf8_lossy(&b[p + 46..p + 46 + n]).into_owned();
        let mut e = Entry {
            name,
            method: u16_at(&b, p + 10),
            crc: u32_at(&b, p + 16),
            compressed: u64::from(u32_at(&b, p + 20)),
            local: u64::from(u32_at(&b, p + 42)),
        };
        zip64_sizes(&mut e, u32_at(&b, p + 24), &b[p + 46 + n..p + 46 + n + m]);
        out.push(e);
        p += 46 + n + m + k;
    }
    Ok(out)
}

/// Sizes and offsets too large for 32 bits are in the entry's zip64 extra field (id 1), in the
/// order uncompressed size, compressed size, local header offset, each present only when its
/// 32-bit field is all ones.
fn zip64_sizes(e: &mut Entry, uncompressed: u32, mut extra: &[u8]) {
    while extra.len() >= 4 {
        let (id, len) = (u16_at(extra, 0), usize::from(u16_at(extra, 2)));
        let body = &extra[4..(4 + len).min(extra.len())];
        if id == 1 {
            let mut values = body.chunks_exact(8).map(|c| u64_at(c, 0));
            if uncompressed == u32::MAX {
                values.next();
            }
            if e.compressed == u64::from(u32::MAX) {
                e.compressed = values.next().unwrap_or(e.compressed);
            }
            if e.local == u64::from(u32::MAX) {
                e.local = values.next().unwrap_or(e.local);
            }
            return;
        }
        extra = &extra[(4 + len).min(extra.len())..];
    }
}

/// An entry's local header and data lie inside the file, before the central directory; on a
/// deep check, the data of a stored entry has its CRC-32.
fn entry(f: &mut File, e: &Entry, directory: u64, depth: Depth) -> Result<(), String> {
    if e.local.checked_add(30).is_none_or(|end| end > directory) {
        return Err(format!("entry `{}`: its header offset {} is past the data", e.name, e.local));
    }
    let h = read_at(f, e.local, 30)?;
    if u32_at(&h, 0) != LOCAL {
        return Err(format!("entry `{}`: no local header at offset {}", e.name, e.local));
    }
    let start = e.local + 30 + u64::from(u16_at(&h, 26)) + u64::from(u16_at(&h, 28));
    if start.checked_add(e.compressed).is_none_or(|end| end > directory) {
        return Err(format!("entry `{}`: its {} bytes run into the central directory", e.name, e.compressed));
    }
    if depth == Depth::Contents && e.method == 0 {
        f.seek(SeekFrom::Start(start)).map_err(|err| err.to_string())?;
        let mut crc = 0u32;
        let mut left = e.compressed;
        let mut buf = vec![0u8; 1 << 16];
        while left > 0 {
            let n = usize::try_from(left.min(buf.len() as u64)).unwrap_or(buf.len());
            f.read_exact(&mut buf[..n]).map_err(|err| format!("entry `{}`: {err}", e.name))?;
            crc = crc32(crc, &buf[..n]);
            left -= n as u64;
        }
        if crc != e.crc {
            return Err(format!(
                "entry `{}`: CRC-32 {crc:08x} is not the recorded {:08x} (its bytes were changed)",
                e.name, e.crc
            ));
        }
    }
    Ok(())
}

/// The CRC-32 table of the zip format (polynomial 0xEDB88320).
const CRC_TABLE: [u32; 256] = {
    let mut table = [0u32; 256];
    let mut i = 0;
    while i < 256 {
        let mut c = i as u32;
        let mut k = 0;
        while k < 8 {
            c = if c & 1 != 0 { 0xEDB8_8320 ^ (c >> 1) } else { c >> 1 };
            k += 1;
        }
        table[i] = c;
        i += 1;
    }
    table
};

/// Continue the CRC-32 `crc` (0 to start) over `data`.
fn crc32(crc: u32, data: &[u8]) -> u32 {
    let mut c = !crc;
    for &b in data {
        c = CRC_TABLE[((c ^ u32::from(b)) & 0xff) as usize] ^ (c >> 8);
    }
    !c
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A real `torch.save` file (a dict with a tensor), and one from Python's `zipfile`.
    const TORCH: &[u8] = include_bytes!("../testdata/torch-checkpoint.pt");
    const STDLIB: &[u8] = include_bytes!("../testdata/stdlib-zip.pt");

    fn file(bytes: &[u8]) -> (tempfile::TempDir, std::path::PathBuf) {
        let dir = tempfile::tempdir().expect("tmp");
        let p = dir.path().join("epoch-00003.pt");
        std::fs::write(&p, bytes).expect("write");
        (dir, p)
    }

    #[test]
    fn crc32_is_the_zip_one() {
        assert_eq!(crc32(0, b"123456789"), 0xCBF4_3926);
        assert_eq!(crc32(crc32(0, b"1234"), b"56789"), 0xCBF4_3926, "continues across chunks");
    }

    #[test]
    fn whole_archives_pass() {
        for bytes in [TORCH, STDLIB] {
            let (_d, p) = file(bytes);
            check(&p, Depth::Structure).expect("structure");
            check(&p, Depth::Contents).expect("contents");
        }
    }

    #[test]
    fn cut_archives_fail_at_any_length() {
        for keep in [0, 1, 21, TORCH.len() / 2, TORCH.len() - 30, TORCH.len() - 1] {
            let (_d, p) = file(&TORCH[..keep]);
            let e = check(&p, Depth::Structure).expect_err("cut");
            assert!(!e.is_empty(), "{keep}");
        }
        let (_d, p) = file(&TORCH[..TORCH.len() / 2]);
        assert!(check(&p, Depth::Structure).unwrap_err().contains("cut short"));
    }

    #[test]
    fn a_changed_byte_is_found_by_the_contents_check() {
        let mut bytes = TORCH.to_vec();
        // Inside the first entry's data (data.pkl starts after its local header and name).
        let at = 30 + usize::from(u16_at(&bytes, 26)) + usize::from(u16_at(&bytes, 28)) + 5;
        bytes[at] ^= 0xff;
        let (_d, p) = file(&bytes);
        check(&p, Depth::Structure).expect("the records are intact");
        assert!(check(&p, Depth::Contents).unwrap_err().contains("CRC-32"));
    }

    #[test]
    fn other_files_are_not_archives() {
        let (_d, p) = file(br#"{"epoch": 3, "curve": [0.1]}"#);
        assert!(check(&p, Depth::Structure).unwrap_err().contains("not a zip archive"));
    }
}
