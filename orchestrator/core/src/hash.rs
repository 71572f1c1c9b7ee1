//! Content hashes: stable ids derived from what a thing contains.

use sha2::{Digest, Sha256};

/// Lower-case hex SHA-256 of `bytes`.
pub fn sha256_hex(bytes: &[u8]) -> String {
    let digest = Sha256::digest(bytes);
    digest.iter().map(|b| format!("{b:02x}")).collect()
}

/// Hash of both embedded catalogs (regions and objects): equal in the orchestrator and in the
/// worker's native module exactly when they were built from the same catalogs.
pub fn catalog_hash() -> String {
    sha256_hex(format!("{}{}", crate::regions::REGIONS_TOML, crate::objects::OBJECTS_TOML).as_bytes())
}

/// Hash of a value's canonical JSON (serde_json with sorted map keys, as `serde_json::Value`
/// sorts object keys), so the same content always gives the same id.
pub fn content_hash<T: serde::Serialize>(value: &T) -> String {
    // Serialising plain data into a Value cannot fail; an error would be a bug in the type.
    let v = serde_json::to_value(value).unwrap_or(serde_json::Value::Null);
    sha256_hex(v.to_string().as_bytes())
}
