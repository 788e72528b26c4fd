//! Rules every stored text shares: no NUL bytes (SQLite would keep them, and every reader,
//! export and page after it would have to cope), media links that stay on this site or use
//! HTTPS, and time zones the bundled IANA database knows.

/// Refuses text holding a NUL byte (`\u{0}`).
pub fn no_nul(s: &str) -> Result<(), String> {
    if s.contains('\0') {
        return Err("text must not contain NUL bytes".into());
    }
    Ok(())
}

/// A media link: `https://host/…` or a path on this site (`/media/x.mp4`), never a
/// protocol-relative `//host/…` (which leaves the site), `http:`, `javascript:` or `data:`.
pub fn media_url(s: &str) -> Result<(), String> {
    no_nul(s)?;
    let ok = if let Some(rest) = s.strip_prefix("https://") {
        let host = rest.split(['/', '?', '#']).next().unwrap_or("");
        !host.is_empty()
    } else {
        s.starts_with('/') && !s.starts_with("//") && !s.starts_with("/\\")
    };
    let printable = s.chars().all(|c| !c.is_control() && !c.is_whitespace());
    if ok && printable && s.len() <= 2000 {
        Ok(())
    } else {
        Err("media link must be an https:// URL or a path on this site such as /media/x.mp4".into())
    }
}

/// An IANA time zone name the bundled time zone database knows (`Europe/Amsterdam`, `UTC`).
pub fn timezone(s: &str) -> Result<(), String> {
    // The database also resolves some odd spellings; keep to plain IANA names.
    let plain = !s.is_empty()
        && s.len() <= 64
        && s.chars()
            .all(|c| c.is_ascii_alphanumeric() || "/_+-".contains(c));
    if plain && jiff::tz::TimeZone::get(s).is_ok() {
        Ok(())
    } else {
        Err("timezone must be an IANA name such as Europe/Amsterdam".into())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn text_with_a_nul_byte_is_refused() {
        assert!(no_nul("Anna de Vries").is_ok());
        assert!(no_nul("Anna\0").is_err());
    }

    #[test]
    fn https_and_site_relative_media_links_are_accepted() {
        assert!(media_url("https://media.example/v.mp4").is_ok());
        assert!(media_url("/media/x.mp4").is_ok());
    }

    #[test]
    fn media_links_leaving_the_site_or_without_tls_are_refused() {
        for bad in [
            "//evil.example/v.mp4",
            "/\\evil.example/v.mp4",
            "http://media.example/v.mp4",
            "javascript:alert(1)",
            "data:video/mp4;base64,AAAA",
            "https://",
            "https:///x",
            "media/x.mp4",
            "/media/x y.mp4",
            "/media/x\0.mp4",
            "",
        ] {
            assert!(media_url(bad).is_err(), "{bad}");
        }
    }

    #[test]
    fn known_iana_zones_are_accepted_and_made_up_ones_refused() {
        assert!(timezone("Europe/Amsterdam").is_ok());
        assert!(timezone("UTC").is_ok());
        for bad in [
            "Mars/Olympus_Mons",
            "Amsterdam",
            "",
            "Europe/Amsterdam\0",
            "../etc/passwd",
        ] {
            assert!(timezone(bad).is_err(), "{bad}");
        }
    }
}
