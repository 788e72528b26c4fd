//! Bearer tokens: random, prefixed by kind, stored only as their SHA-256.
use base64::Engine;
use base64::engine::general_purpose::URL_SAFE_NO_PAD;
use sha2::{Digest, Sha256};

/// Prefix of staff personal API tokens.
pub const STAFF_PREFIX: &str = "stf_";
/// Prefix of robot tokens.
pub const ROBOT_PREFIX: &str = "rbt_";

/// `bytes` random bytes from the thread-local CSPRNG, URL-safe base64.
pub fn random_string(bytes: usize) -> String {
    let mut buf = vec![0u8; bytes];
    rand::fill(&mut buf[..]);
    URL_SAFE_NO_PAD.encode(buf)
}

/// A new token of the given kind (256 random bits).
pub fn generate(prefix: &str) -> String {
    format!("{prefix}{}", random_string(32))
}

/// What is stored for a token. Tokens carry 256 random bits, so a fast hash suffices.
pub fn hash(token: &str) -> String {
    hex::encode(Sha256::digest(token.as_bytes()))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn generated_tokens_carry_their_prefix_and_differ() {
        let a = generate(ROBOT_PREFIX);
        let b = generate(ROBOT_PREFIX);
        assert!(a.starts_with("rbt_"));
        assert_ne!(a, b);
        assert_eq!(a.len(), 4 + 43);
    }

    #[test]
    fn a_token_hash_is_stable_hex() {
        assert_eq!(hash("x"), hash("x"));
        assert_eq!(hash("x").len(), 64);
    }
}
