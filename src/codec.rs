//! Binary encoding of solver state (checkpoints). The one place that names the codec, so it can
//! be swapped: bincode 2 with its standard configuration, through serde.

use serde::{de::DeserializeOwned, Serialize};

/// Encodes a value.
///
/// # Errors
/// The encoder's message.
pub fn encode<T: Serialize>(value: &T) -> Result<Vec<u8>, String> {
    bincode::serde::encode_to_vec(value, bincode::config::standard()).map_err(|e| e.to_string())
}

/// Decodes a value, rejecting trailing bytes.
///
/// # Errors
/// The decoder's message.
pub fn decode<T: DeserializeOwned>(bytes: &[u8]) -> Result<T, String> {
    let (v, n) = bincode::serde::decode_from_slice(bytes, bincode::config::standard())
        .map_err(|e| e.to_string())?;
    if n != bytes.len() {
        return Err(format!("{} trailing bytes", bytes.len() - n));
    }
    Ok(v)
}
