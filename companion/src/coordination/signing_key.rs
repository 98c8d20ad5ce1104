//! Loading the coordination link's MAVLink 2 signing key from a file (`--signing-key FILE`).
//!
//! A file of exactly 32 bytes is the raw secret key. Anything else is a passphrase (UTF-8,
//! one trailing newline ignored) whose SHA-256 digest is the key, the derivation MAVProxy's
//! `signing key` / `signing setup` commands use, so a MAVProxy on the same link can be given
//! the same passphrase.

use std::path::{Path, PathBuf};

use sha2::{Digest, Sha256};

/// Why a key file was refused.
#[derive(Debug, thiserror::Error)]
pub enum SigningKeyError {
    /// It could not be read.
    #[error("cannot read signing key file {path}")]
    Read {
        /// The file.
        path: PathBuf,
        /// The I/O error.
        #[source]
        source: std::io::Error,
    },
    /// It holds neither 32 raw bytes nor a non-empty UTF-8 passphrase.
    #[error("signing key file {path} holds neither 32 raw bytes nor a non-empty passphrase")]
    Invalid {
        /// The file.
        path: PathBuf,
    },
}

/// The key held by `path`.
pub fn load_signing_key(path: &Path) -> Result<[u8; 32], SigningKeyError> {
    let bytes = std::fs::read(path).map_err(|source| SigningKeyError::Read { path: path.to_path_buf(), source })?;
    key_from_bytes(&bytes).ok_or_else(|| SigningKeyError::Invalid { path: path.to_path_buf() })
}

/// The key a file's contents stand for (see the module documentation).
pub fn key_from_bytes(bytes: &[u8]) -> Option<[u8; 32]> {
    if let Ok(raw) = <[u8; 32]>::try_from(bytes) {
        return Some(raw);
    }
    let text = std::str::from_utf8(bytes).ok()?;
    let passphrase = text.strip_suffix('\n').map(|t| t.strip_suffix('\r').unwrap_or(t)).unwrap_or(text);
    if passphrase.is_empty() {
        return None;
    }
    Some(passphrase_key(passphrase))
}

/// SHA-256 of the passphrase, as MAVProxy derives it.
pub fn passphrase_key(passphrase: &str) -> [u8; 32] {
    Sha256::digest(passphrase.as_bytes()).into()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn raw_and_passphrase_keys() {
        let raw = [7u8; 32];
        assert_eq!(key_from_bytes(&raw), Some(raw));
        // SHA-256("abc"), a published test vector.
        let abc = passphrase_key("abc");
        assert_eq!(abc[..4], [0xba, 0x78, 0x16, 0xbf]);
        assert_eq!(key_from_bytes(b"abc\n"), Some(abc));
        assert_eq!(key_from_bytes(b"abc\r\n"), Some(abc));
        assert_eq!(key_from_bytes(b"\n"), None);
        assert_eq!(key_from_bytes(&[0xff, 0xfe]), None);
    }
}
