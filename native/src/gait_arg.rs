//! Where a command's gait comes from: a preset, a gait file saved by the page,
//! or the page's share link (which also carries the velocity command), so that
//! a gait designed in the page runs on the robot as it is.

use quadcore::gait::{Gait, GaitPreset};

/// A gait named on the command line (`--gait`), or one read from a share link
/// (`--link`); the last of them given wins.
pub enum GaitArg {
    Named(String),
    Given(Box<Gait>),
}

impl GaitArg {
    /// `--link URL`: the share link's gait, and its command (forward,
    /// lateral, yaw rate) for the command's flags to start from.
    pub fn from_link(url: &str) -> Result<(GaitArg, [f64; 3]), String> {
        let link = parse_share_link(url)?;
        Ok((GaitArg::Given(Box::new(link.gait)), link.command))
    }

    pub fn load(&self) -> Result<Gait, String> {
        match self {
            GaitArg::Named(arg) => load_gait(arg),
            GaitArg::Given(gait) => Ok((**gait).clone()),
        }
    }
}

/// A preset's name, or a gait file's path.
fn load_gait(arg: &str) -> Result<Gait, String> {
    if let Ok(p) = arg.parse::<GaitPreset>() {
        return Ok(Gait::preset(p));
    }
    let text = std::fs::read_to_string(arg).map_err(|e| {
        format!(
            "'{arg}' is neither a gait preset ({}) nor a readable gait file: {e}",
            GaitPreset::ALL
                .iter()
                .map(|p| p.name())
                .collect::<Vec<_>>()
                .join(", ")
        )
    })?;
    Gait::from_json(&text).map_err(|e| format!("{arg}: {e}"))
}

/// What the page's share link holds.
#[derive(Debug)]
struct ShareLink {
    gait: Gait,
    /// Forward, lateral (m/s) and yaw rate (rad/s); zero where the link has none.
    command: [f64; 3],
}

/// Reads the page's share link, `…?gait=<base64url of the gait JSON>&vx=…&vy=…&wz=…`
/// (the page's `shareUrl`). Only the query matters: the host and path may be any.
fn parse_share_link(url: &str) -> Result<ShareLink, String> {
    let bad = |why: String| format!("--link: {why}");
    let query = url
        .split_once('?')
        .map(|(_, q)| q.split('#').next().unwrap_or(""))
        .ok_or_else(|| bad("the link has no query (expected ...?gait=...)".into()))?;
    let mut gait = None;
    let mut command = [0.0; 3];
    for pair in query.split('&').filter(|p| !p.is_empty()) {
        let (key, value) = pair.split_once('=').unwrap_or((pair, ""));
        let value = percent_decode(value).map_err(bad)?;
        let slot = match key {
            "gait" => {
                let bytes = base64url_decode(&value)
                    .map_err(|e| bad(format!("the gait is not base64url: {e}")))?;
                let text = String::from_utf8(bytes)
                    .map_err(|_| bad("the gait is not UTF-8 text".into()))?;
                gait =
                    Some(Gait::from_json(&text).map_err(|e| bad(format!("the link's gait: {e}")))?);
                continue;
            }
            "vx" => 0,
            "vy" => 1,
            "wz" => 2,
            // The page's own settings (backend=...) mean nothing here.
            _ => continue,
        };
        command[slot] = value
            .trim()
            .parse::<f64>()
            .ok()
            .filter(|v| v.is_finite())
            .ok_or_else(|| bad(format!("{key}={value} is not a finite number")))?;
    }
    let gait = gait.ok_or_else(|| bad("the link holds no gait (no gait=...)".into()))?;
    Ok(ShareLink { gait, command })
}

/// `%XX` escapes and `+` (a space in a query) decoded.
fn percent_decode(s: &str) -> Result<String, String> {
    let b = s.as_bytes();
    let mut out = Vec::with_capacity(b.len());
    let mut i = 0;
    while i < b.len() {
        match b[i] {
            b'%' => {
                let hex = b
                    .get(i + 1..i + 3)
                    .and_then(|h| std::str::from_utf8(h).ok())
                    .and_then(|h| u8::from_str_radix(h, 16).ok())
                    .ok_or_else(|| format!("a broken %-escape at character {i}"))?;
                out.push(hex);
                i += 3;
            }
            b'+' => {
                out.push(b' ');
                i += 1;
            }
            c => {
                out.push(c);
                i += 1;
            }
        }
    }
    String::from_utf8(out).map_err(|_| "a %-escape that is not UTF-8".into())
}

/// Base64 with the URL alphabet (`-` and `_`), padding optional (the page
/// drops it); the standard alphabet is taken too.
fn base64url_decode(s: &str) -> Result<Vec<u8>, String> {
    let s = s.trim_end_matches('=');
    let mut out = Vec::with_capacity(s.len() * 3 / 4);
    let (mut acc, mut bits) = (0u32, 0u32);
    for (i, c) in s.bytes().enumerate() {
        let v = match c {
            b'A'..=b'Z' => c - b'A',
            b'a'..=b'z' => c - b'a' + 26,
            b'0'..=b'9' => c - b'0' + 52,
            b'-' | b'+' => 62,
            b'_' | b'/' => 63,
            _ => return Err(format!("'{}' at character {i}", c as char)),
        };
        acc = (acc << 6) | u32::from(v);
        bits += 6;
        if bits >= 8 {
            bits -= 8;
            out.push((acc >> bits) as u8);
            acc &= (1 << bits) - 1;
        }
    }
    // One character left over carries less than a byte: the text was cut.
    if s.len() % 4 == 1 {
        return Err("its length is not that of any base64 text (cut short?)".into());
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The page's encoding (RFC 4648 section 5, no padding), written from the RFC.
    fn encode(bytes: &[u8]) -> String {
        const A: &[u8; 64] = b"ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789-_";
        let mut s = String::new();
        for chunk in bytes.chunks(3) {
            let n = chunk.len();
            let v = chunk
                .iter()
                .enumerate()
                .fold(0u32, |v, (k, &b)| v | u32::from(b) << (16 - 8 * k));
            for k in 0..=n {
                s.push(A[(v >> (18 - 6 * k) & 63) as usize] as char);
            }
        }
        s
    }

    #[test]
    fn rfc_4648_test_vectors_decode() {
        for (plain, coded) in [
            ("", ""),
            ("f", "Zg"),
            ("fo", "Zm8"),
            ("foo", "Zm9v"),
            ("foob", "Zm9vYg=="),
            ("fooba", "Zm9vYmE="),
            ("foobar", "Zm9vYmFy"),
        ] {
            assert_eq!(
                base64url_decode(coded).unwrap(),
                plain.as_bytes(),
                "{coded}"
            );
            assert_eq!(encode(plain.as_bytes()), coded.trim_end_matches('='));
        }
        // Bytes whose base64 uses the two alphabets' differing characters.
        let bytes = [0xfb, 0xff, 0xbf];
        assert_eq!(encode(&bytes), "-_-_");
        assert_eq!(base64url_decode("-_-_").unwrap(), bytes);
        assert_eq!(base64url_decode("+/+/").unwrap(), bytes);
        assert!(base64url_decode("Zm9vY").is_err(), "cut short");
        assert!(base64url_decode("Zm9v!").is_err());
    }

    #[test]
    fn a_share_link_gives_its_gait_and_command_exactly() {
        let mut gait = Gait::preset(GaitPreset::Pace);
        gait.name = "my pace, edited".into();
        gait.cycle = 0.73;
        let json = gait.to_json();
        let compact: serde_json::Value = serde_json::from_str(&json).unwrap();
        let url = format!(
            "http://127.0.0.1:8000/index.html?backend=webgl&gait={}&vx=0.35&vy=-0.1&wz=0.25#x",
            encode(compact.to_string().as_bytes())
        );
        let link = parse_share_link(&url).unwrap();
        assert_eq!(link.gait.to_json(), json);
        assert_eq!(link.command, [0.35, -0.1, 0.25]);
        // Without a command: standing still.
        let bare = format!("page?gait={}", encode(compact.to_string().as_bytes()));
        assert_eq!(parse_share_link(&bare).unwrap().command, [0.0; 3]);
        // Percent-escaped (a link pasted through a mail client).
        let escaped = url.replace("vx=0.35", "vx=%30.35");
        assert_eq!(parse_share_link(&escaped).unwrap().command[0], 0.35);
    }

    #[test]
    fn broken_links_are_refused_with_the_reason() {
        let good = encode(b"{\"name\":\"x\"}");
        for (url, why) in [
            ("http://host/index.html", "no query"),
            ("http://host/?vx=0.3", "no gait"),
            ("http://host/?gait=@@@", "not base64url"),
            (&format!("http://host/?gait={good}"), "the link's gait"),
            (
                &format!(
                    "http://host/?gait={}&vx=fast",
                    encode(Gait::preset(GaitPreset::Trot).to_json().as_bytes())
                ),
                "vx=fast is not a finite number",
            ),
            ("http://host/?gait=%zz", "broken %-escape"),
        ] {
            let e = parse_share_link(url).expect_err(url);
            assert!(e.contains(why), "{url}: {e}");
        }
    }
}
