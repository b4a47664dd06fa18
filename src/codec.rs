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

/// Bytes of a sealed container's header: magic (4), format (4), payload length (8), CRC-32C of
/// the payload (4), all little endian.
pub const SEAL_HEADER: usize = 20;

/// CRC-32C (Castagnoli, reflected polynomial 0x82F63B78) of `bytes`, as iSCSI, ext4 and
/// SSE 4.2's `crc32` instruction compute it.
#[must_use]
pub fn crc32c(bytes: &[u8]) -> u32 {
    const TABLE: [u32; 256] = {
        let mut t = [0u32; 256];
        let mut i = 0;
        while i < 256 {
            let mut c = i as u32;
            let mut k = 0;
            while k < 8 {
                c = if c & 1 != 0 {
                    (c >> 1) ^ 0x82F6_3B78
                } else {
                    c >> 1
                };
                k += 1;
            }
            t[i] = c;
            i += 1;
        }
        t
    };
    let mut c = !0u32;
    for &b in bytes {
        c = TABLE[((c ^ u32::from(b)) & 0xff) as usize] ^ (c >> 8);
    }
    !c
}

/// Wraps `payload` in a sealed container: `magic` names what it holds, `format` its version,
/// and a CRC-32C of the payload lets [`unseal`] refuse damaged bytes.
#[must_use]
pub fn seal(magic: [u8; 4], format: u32, payload: &[u8]) -> Vec<u8> {
    let mut out = Vec::with_capacity(SEAL_HEADER + payload.len());
    out.extend_from_slice(&magic);
    out.extend_from_slice(&format.to_le_bytes());
    out.extend_from_slice(&(payload.len() as u64).to_le_bytes());
    out.extend_from_slice(&crc32c(payload).to_le_bytes());
    out.extend_from_slice(payload);
    out
}

/// The payload of a container written by [`seal`] with `magic` (`what` names it in errors)
/// and format `format`.
///
/// # Errors
/// A text naming what is wrong: not such a container (another magic, too short), another
/// format, a length other than the payload's (truncated or extended), a checksum mismatch
/// (damaged).
pub fn unseal<'a>(
    what: &str,
    magic: [u8; 4],
    format: u32,
    bytes: &'a [u8],
) -> Result<&'a [u8], String> {
    let m = String::from_utf8_lossy(&magic).into_owned();
    if bytes.len() < SEAL_HEADER || bytes[..4] != magic {
        return Err(format!(
            "not a railtrack {what}: {} bytes without the {m:?} header",
            bytes.len()
        ));
    }
    let u32_at =
        |k: usize| u32::from_le_bytes([bytes[k], bytes[k + 1], bytes[k + 2], bytes[k + 3]]);
    let found = u32_at(4);
    if found != format {
        return Err(format!(
            "{what} of format {found}; this build reads format {format}"
        ));
    }
    let mut len = [0u8; 8];
    len.copy_from_slice(&bytes[8..16]);
    let len = u64::from_le_bytes(len);
    let have = (bytes.len() - SEAL_HEADER) as u64;
    if len != have {
        return Err(format!(
            "{what} truncated or extended: its header announces {len} bytes of content, {have} \
             are there"
        ));
    }
    let payload = &bytes[SEAL_HEADER..];
    let (stored, computed) = (u32_at(16), crc32c(payload));
    if stored != computed {
        return Err(format!(
            "{what} damaged: checksum {computed:#010x} of its content, {stored:#010x} recorded"
        ));
    }
    Ok(payload)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn crc32c_has_its_check_value() {
        // The standard check value of CRC-32C: the CRC of the ASCII digits "123456789".
        assert_eq!(crc32c(b"123456789"), 0xE306_9283);
        assert_eq!(crc32c(b""), 0);
    }

    #[test]
    fn every_flipped_byte_and_every_cut_is_refused() {
        let payload: Vec<u8> = (0..200u32).map(|i| (i * 37 % 251) as u8).collect();
        let sealed = seal(*b"RTCK", 4, &payload);
        assert_eq!(
            unseal("checkpoint", *b"RTCK", 4, &sealed).unwrap(),
            &payload[..]
        );
        for i in 0..sealed.len() {
            for bit in [0x01u8, 0x80] {
                let mut b = sealed.clone();
                b[i] ^= bit;
                assert!(unseal("checkpoint", *b"RTCK", 4, &b).is_err(), "byte {i}");
            }
        }
        for cut in 0..sealed.len() {
            assert!(unseal("checkpoint", *b"RTCK", 4, &sealed[..cut]).is_err());
        }
        let e = unseal("checkpoint", *b"RTCK", 5, &sealed).unwrap_err();
        assert!(e.contains("format 4; this build reads format 5"), "{e}");
        let e = unseal("checkpoint", *b"RTCK", 4, b"#!/bin/sh\necho hello\n").unwrap_err();
        assert!(e.starts_with("not a railtrack checkpoint"), "{e}");
    }
}
