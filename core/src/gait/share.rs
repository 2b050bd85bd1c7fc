//! The gait designer page's share link, `…?gait=<base64url>&vx=…&vy=…&wz=…`: the one
//! codec that the page (through its wasm module) and `quadctl --link` both use, so that a
//! gait designed in the page runs on the robot as it is.
//!
//! The `gait` parameter is the gait file ([`Gait::to_json`]) written compactly, as
//! JavaScript's `JSON.stringify` writes it (numbers in JavaScript's shortest form: `0`, not
//! `0.0`), in UTF-8, in base64 with the URL alphabet (RFC 4648 section 5) and no padding.
//! The command's parameters are numbers in the same form. The links this writes are,
//! byte for byte, those of the page's JavaScript encoder before it moved here, so a link
//! shared before reads the same after, and one shared after reads in an older page.

use std::fmt;
use std::fmt::Write as _;

use super::error::GaitError;
use super::pattern::{Gait, GAIT_FORMAT, GAIT_FORMAT_VERSION};

/// The query parameter holding the gait.
pub const GAIT_PARAM: &str = "gait";
/// The command's query parameters: forward, lateral (m/s), yaw rate (rad/s).
pub const COMMAND_PARAMS: [&str; 3] = ["vx", "vy", "wz"];

/// What a share link holds; each part may be missing (a link may set only the command).
#[derive(Clone, Debug, PartialEq)]
pub struct ShareLink {
    pub gait: Option<Gait>,
    /// Forward, lateral (m/s) and yaw rate (rad/s), each where the link gives it.
    pub command: [Option<f64>; 3],
}

/// Why a link was refused. Nothing of a refused link is used: a link is taken whole or not at all.
#[derive(Clone, Debug, PartialEq)]
pub enum LinkError {
    /// The text has no `?`: it is no share link.
    NoQuery,
    /// The link sets no gait where one is needed.
    NoGait,
    /// A `%XX` escape without two hexadecimal digits, at this byte of the value.
    BrokenEscape { at: usize },
    /// `%XX` escapes that decode to bytes which are not UTF-8.
    EscapeNotUtf8,
    /// The gait parameter is not base64url text.
    NotBase64 { why: String },
    /// The gait parameter decodes to bytes which are not UTF-8.
    GaitNotUtf8,
    /// The gait parameter holds a gait file the core refuses.
    Gait(GaitError),
    /// A command parameter is not a finite number.
    BadNumber { key: &'static str, value: String },
}

impl fmt::Display for LinkError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            LinkError::NoQuery => write!(f, "the link has no query (expected ...?gait=...)"),
            LinkError::NoGait => write!(f, "the link holds no gait (no gait=...)"),
            LinkError::BrokenEscape { at } => write!(f, "a broken %-escape at character {at}"),
            LinkError::EscapeNotUtf8 => write!(f, "a %-escape that is not UTF-8"),
            LinkError::NotBase64 { why } => write!(f, "the gait is not base64url: {why}"),
            LinkError::GaitNotUtf8 => write!(f, "the gait is not UTF-8 text"),
            LinkError::Gait(e) => write!(f, "the link's gait: {e}"),
            LinkError::BadNumber { key, value } => {
                write!(f, "{key}={value} is not a finite number")
            }
        }
    }
}

impl std::error::Error for LinkError {}

impl ShareLink {
    /// Reads a whole link (only its query matters: the host and path may be any). A link
    /// without a query is refused; parameters other than the link's own are ignored.
    pub fn from_url(url: &str) -> Result<ShareLink, LinkError> {
        let (_, rest) = url.split_once('?').ok_or(LinkError::NoQuery)?;
        ShareLink::from_query(rest)
    }

    /// Reads a query (`a=b&c=d`, a leading `?` and a trailing `#fragment` allowed). An empty
    /// query is an empty link; of a parameter given twice the last counts.
    pub fn from_query(query: &str) -> Result<ShareLink, LinkError> {
        let query = query.strip_prefix('?').unwrap_or(query);
        let query = query.split('#').next().unwrap_or("");
        let mut link = ShareLink {
            gait: None,
            command: [None; 3],
        };
        for pair in query.split('&').filter(|p| !p.is_empty()) {
            let (key, value) = pair.split_once('=').unwrap_or((pair, ""));
            if key == GAIT_PARAM {
                link.gait = Some(decode_gait(&form_decode(value)?)?);
            } else if let Some(k) = COMMAND_PARAMS.iter().position(|p| *p == key) {
                let value = form_decode(value)?;
                // An empty value says nothing (as the page always read it).
                if value.trim().is_empty() {
                    continue;
                }
                let v = value
                    .trim()
                    .parse::<f64>()
                    .ok()
                    .filter(|v| v.is_finite())
                    .ok_or(LinkError::BadNumber {
                        key: COMMAND_PARAMS[k],
                        value,
                    })?;
                link.command[k] = Some(v);
            }
            // The page's own settings (backend=...) mean nothing to the link.
        }
        Ok(link)
    }

    /// The gait, or [`LinkError::NoGait`]; and the command, zero where the link gives none
    /// (what `quadctl --link` runs).
    pub fn require_gait(self) -> Result<(Gait, [f64; 3]), LinkError> {
        let gait = self.gait.ok_or(LinkError::NoGait)?;
        Ok((gait, self.command.map(|v| v.unwrap_or(0.0))))
    }
}

/// The link to `page_url` (its query and fragment replaced, but for the parameters named in
/// `keep`, the page's own settings, which stay in front) that opens `gait` at `command`.
pub fn share_url(page_url: &str, keep: &[&str], gait: &Gait, command: [f64; 3]) -> String {
    let (base, fragment) = match page_url.split_once('#') {
        Some((b, f)) => (b, Some(f)),
        None => (page_url, None),
    };
    let (base, query) = base.split_once('?').unwrap_or((base, ""));
    let mut params: Vec<(String, String)> = Vec::new();
    for name in keep {
        // The first of a repeated parameter, as the page's URLSearchParams.get read it.
        let value = query
            .split('&')
            .filter_map(|p| {
                let (k, v) = p.split_once('=').unwrap_or((p, ""));
                if form_decode(k).ok()? != *name {
                    return None;
                }
                form_decode(v).ok()
            })
            .next();
        if let Some(v) = value.filter(|v| !v.is_empty()) {
            params.push(((*name).to_string(), v));
        }
    }
    params.push((GAIT_PARAM.into(), encode_gait(gait)));
    for (name, v) in COMMAND_PARAMS.iter().zip(command) {
        params.push(((*name).into(), js_number(v)));
    }
    let mut url = String::from(base);
    for (i, (k, v)) in params.iter().enumerate() {
        url.push(if i == 0 { '?' } else { '&' });
        url.push_str(&form_encode(k));
        url.push('=');
        url.push_str(&form_encode(v));
    }
    if let Some(f) = fragment {
        url.push('#');
        url.push_str(f);
    }
    url
}

/// The `gait` parameter of a link: the compact gait file in base64url.
pub fn encode_gait(gait: &Gait) -> String {
    base64url_encode(compact_json(gait).as_bytes())
}

/// The gait of a link's `gait` parameter (already %-decoded), validated.
pub fn decode_gait(param: &str) -> Result<Gait, LinkError> {
    let bytes = base64url_decode(param).map_err(|why| LinkError::NotBase64 { why })?;
    let text = String::from_utf8(bytes).map_err(|_| LinkError::GaitNotUtf8)?;
    Gait::from_json(&text).map_err(LinkError::Gait)
}

/// The gait file as `JSON.stringify(JSON.parse(gait.to_json()))` writes it: the fields in the
/// file's order, no white space, JavaScript's numbers.
fn compact_json(g: &Gait) -> String {
    // A string always serializes.
    let string = |s: &str| serde_json::to_string(s).unwrap_or_default();
    let mut out = String::with_capacity(256);
    // Writing into a String cannot fail.
    let _ = write!(
        out,
        "{{\"format\":{},\"version\":{},\"name\":{},\"cycle_s\":{},\"legs\":{{",
        string(GAIT_FORMAT),
        GAIT_FORMAT_VERSION,
        string(&g.name),
        json_number(g.cycle)
    );
    for (i, (leg, p)) in ["LF", "RF", "LH", "RH"].iter().zip(&g.legs).enumerate() {
        let _ = write!(
            out,
            "{}\"{leg}\":{{\"touchdown\":{},\"liftoff\":{}}}",
            if i == 0 { "" } else { "," },
            json_number(p.touchdown),
            json_number(p.liftoff)
        );
    }
    out.push_str("}}");
    out
}

/// A number as JSON.stringify writes it: `null` for what JSON cannot hold.
fn json_number(x: f64) -> String {
    if x.is_finite() {
        js_number(x)
    } else {
        "null".into()
    }
}

/// A number as JavaScript's `String(x)` writes it (ECMA-262 Number::toString): the shortest
/// digits that read back to `x`, fixed notation from 1e-6 to below 1e21, else `1.5e-7`,
/// `1e+21`.
pub fn js_number(x: f64) -> String {
    if x.is_nan() {
        return "NaN".into();
    }
    if x.is_infinite() {
        return if x > 0.0 { "Infinity" } else { "-Infinity" }.into();
    }
    if x == 0.0 {
        return "0".into();
    }
    let sign = if x < 0.0 { "-" } else { "" };
    // Rust's `{:e}` is the shortest round-trip form too: `d.ddde±E`.
    let sci = format!("{:e}", x.abs());
    let (mantissa, exp) = sci.split_once('e').unwrap_or((&sci, "0"));
    let digits: String = mantissa.chars().filter(|c| *c != '.').collect();
    let k = digits.len() as i64;
    // x = 0.digits x 10^n
    let n = exp.parse::<i64>().unwrap_or(0) + 1;
    let body = if k <= n && n <= 21 {
        format!("{digits}{}", "0".repeat((n - k) as usize))
    } else if 0 < n && n <= 21 {
        format!("{}.{}", &digits[..n as usize], &digits[n as usize..])
    } else if -6 < n && n <= 0 {
        format!("0.{}{digits}", "0".repeat((-n) as usize))
    } else {
        let e = n - 1;
        let e = if e < 0 {
            format!("-{}", -e)
        } else {
            format!("+{e}")
        };
        if k == 1 {
            format!("{digits}e{e}")
        } else {
            format!("{}.{}e{e}", &digits[..1], &digits[1..])
        }
    };
    format!("{sign}{body}")
}

/// application/x-www-form-urlencoded, as URLSearchParams writes a value: letters, digits and
/// `*-._` as they are, a space as `+`, every other byte of the UTF-8 as `%XX`.
fn form_encode(s: &str) -> String {
    let mut out = String::with_capacity(s.len());
    for b in s.bytes() {
        match b {
            b'A'..=b'Z' | b'a'..=b'z' | b'0'..=b'9' | b'*' | b'-' | b'.' | b'_' => {
                out.push(b as char)
            }
            b' ' => out.push('+'),
            _ => {
                let _ = write!(out, "%{b:02X}");
            }
        }
    }
    out
}

/// `%XX` escapes and `+` (a space in a query) decoded.
fn form_decode(s: &str) -> Result<String, LinkError> {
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
                    .ok_or(LinkError::BrokenEscape { at: i })?;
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
    String::from_utf8(out).map_err(|_| LinkError::EscapeNotUtf8)
}

const BASE64URL: &[u8; 64] = b"ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789-_";

/// Base64 with the URL alphabet, without padding (RFC 4648 section 5).
fn base64url_encode(bytes: &[u8]) -> String {
    let mut s = String::with_capacity(bytes.len().div_ceil(3) * 4);
    for chunk in bytes.chunks(3) {
        let v = chunk
            .iter()
            .enumerate()
            .fold(0u32, |v, (k, &b)| v | u32::from(b) << (16 - 8 * k));
        for k in 0..=chunk.len() {
            s.push(BASE64URL[(v >> (18 - 6 * k) & 63) as usize] as char);
        }
    }
    s
}

/// Base64 with the URL alphabet (`-` and `_`), padding optional (the page drops it); the
/// standard alphabet is taken too.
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
    use crate::gait::{GaitPreset, LegPhases};

    /// Links written by the page's JavaScript encoder (www/main.js up to commit 74908e1:
    /// `encodeGait` and `shareUrl`, run in node 20) before the codec moved here.
    const OLD_EDITED: &str = "http://127.0.0.1:8080/index.html?backend=webgl&gait=eyJmb3JtYXQiOiJxdWFkY29yZS1nYWl0IiwidmVyc2lvbiI6MSwibmFtZSI6Im15IHBhY2UsIMOpZGl0w6kgXCJ4XCIg4pyTIiwiY3ljbGVfcyI6MC43MywibGVncyI6eyJMRiI6eyJ0b3VjaGRvd24iOjAsImxpZnRvZmYiOjAuNn0sIlJGIjp7InRvdWNoZG93biI6MC41LCJsaWZ0b2ZmIjowLjF9LCJMSCI6eyJ0b3VjaGRvd24iOjVlLTcsImxpZnRvZmYiOjAuNn0sIlJIIjp7InRvdWNoZG93biI6MC41MSwibGlmdG9mZiI6MC4xMX19fQ&vx=0.35&vy=-0.05&wz=0.1#frag";
    const OLD_TROT: &str = "http://127.0.0.1:8080/?gait=eyJmb3JtYXQiOiJxdWFkY29yZS1nYWl0IiwidmVyc2lvbiI6MSwibmFtZSI6InRyb3QiLCJjeWNsZV9zIjowLjgsImxlZ3MiOnsiTEYiOnsidG91Y2hkb3duIjowLCJsaWZ0b2ZmIjowLjV9LCJSRiI6eyJ0b3VjaGRvd24iOjAuNSwibGlmdG9mZiI6MH0sIkxIIjp7InRvdWNoZG93biI6MC41LCJsaWZ0b2ZmIjowfSwiUkgiOnsidG91Y2hkb3duIjowLCJsaWZ0b2ZmIjowLjV9fX0&vx=0&vy=0&wz=0";
    const OLD_ODD: &str = "http://example.test/q/index.html?backend=we+b+gl&gait=eyJmb3JtYXQiOiJxdWFkY29yZS1nYWl0IiwidmVyc2lvbiI6MSwibmFtZSI6InRyb3QiLCJjeWNsZV9zIjowLjgsImxlZ3MiOnsiTEYiOnsidG91Y2hkb3duIjowLCJsaWZ0b2ZmIjowLjV9LCJSRiI6eyJ0b3VjaGRvd24iOjAuNSwibGlmdG9mZiI6MH0sIkxIIjp7InRvdWNoZG93biI6MC41LCJsaWZ0b2ZmIjowfSwiUkgiOnsidG91Y2hkb3duIjowLCJsaWZ0b2ZmIjowLjV9fX0&vx=1.5&vy=0.30000000000000004&wz=-1";

    /// The gait of [`OLD_EDITED`]: a pace edited in the page, its name with quotes and
    /// letters beyond ASCII, a phase written with an exponent.
    fn edited() -> Gait {
        Gait {
            name: "my pace, édité \"x\" ✓".into(),
            cycle: 0.73,
            legs: [
                LegPhases::new(0.0, 0.6),
                LegPhases::new(0.5, 0.1),
                LegPhases::new(5e-7, 0.6),
                LegPhases::new(0.51, 0.11),
            ],
        }
    }

    #[test]
    fn links_of_the_old_javascript_encoder_decode_to_their_gait_and_command() {
        let link = ShareLink::from_url(OLD_EDITED).unwrap();
        assert_eq!(link.gait.as_ref().unwrap(), &edited());
        assert_eq!(link.gait.unwrap().to_json(), edited().to_json());
        assert_eq!(link.command, [Some(0.35), Some(-0.05), Some(0.1)]);
        let trot = ShareLink::from_url(OLD_TROT).unwrap();
        assert_eq!(trot.gait.unwrap(), Gait::preset(GaitPreset::Trot));
        assert_eq!(trot.command, [Some(0.0); 3]);
        let odd = ShareLink::from_url(OLD_ODD).unwrap();
        assert_eq!(
            odd.command,
            [Some(1.5), Some(0.30000000000000004), Some(-1.0)]
        );
    }

    #[test]
    fn the_encoder_writes_the_old_javascript_encoders_links_byte_for_byte() {
        let page = "http://127.0.0.1:8080/index.html?backend=webgl&gait=old&vx=1#frag";
        let url = share_url(page, &["backend"], &edited(), [0.35, -0.05, 0.1]);
        assert_eq!(url, OLD_EDITED);
        let trot = Gait::preset(GaitPreset::Trot);
        assert_eq!(
            share_url("http://127.0.0.1:8080/", &["backend"], &trot, [0.0; 3]),
            OLD_TROT
        );
        // A kept setting re-encoded as the page did; other parameters dropped.
        let odd = "http://example.test/q/index.html?backend=we%20b+gl&x=1";
        assert_eq!(
            share_url(odd, &["backend"], &trot, [1.5, 0.30000000000000004, -1.0]),
            OLD_ODD
        );
    }

    #[test]
    fn every_preset_and_an_edited_gait_round_trip_exactly() {
        let mut gaits: Vec<Gait> = GaitPreset::ALL.iter().map(|p| Gait::preset(*p)).collect();
        gaits.push(edited());
        let mut odd = Gait::preset(GaitPreset::Gallop);
        odd.name = "tab\t, newline\n, slash / and \u{1} and 🐕".into();
        odd.cycle = 1.0 / 3.0;
        odd.legs[1].touchdown = 0.123_456_789_012_345_67;
        gaits.push(odd);
        for g in gaits {
            let command = [0.3, -0.1, 1.0 / 7.0];
            let url = share_url("https://x.test/a/b.html", &[], &g, command);
            let link = ShareLink::from_url(&url).unwrap();
            assert_eq!(link.gait.as_ref(), Some(&g), "{url}");
            assert_eq!(link.command, command.map(Some));
            // The compact text is a gait file of its own, of the same gait.
            assert_eq!(Gait::from_json(&compact_json(&g)).unwrap(), g);
        }
    }

    #[test]
    fn numbers_are_written_as_javascript_writes_them() {
        for (x, js) in [
            (0.0, "0"),
            (-0.0, "0"),
            (1.0, "1"),
            (-1.5, "-1.5"),
            (0.1, "0.1"),
            (0.30000000000000004, "0.30000000000000004"),
            (123456.0, "123456"),
            (1e-6, "0.000001"),
            (1.5e-7, "1.5e-7"),
            (5e-7, "5e-7"),
            (1e21, "1e+21"),
            (1.25e21, "1.25e+21"),
            (1e20, "100000000000000000000"),
            (f64::MAX, "1.7976931348623157e+308"),
            (5e-324, "5e-324"),
            (f64::NAN, "NaN"),
            (f64::NEG_INFINITY, "-Infinity"),
        ] {
            assert_eq!(js_number(x), js, "{x:e}");
        }
        assert_eq!(json_number(f64::INFINITY), "null");
    }

    #[test]
    fn rfc_4648_test_vectors() {
        for (plain, coded) in [
            ("", ""),
            ("f", "Zg"),
            ("fo", "Zm8"),
            ("foo", "Zm9v"),
            ("foob", "Zm9vYg=="),
            ("fooba", "Zm9vYmE="),
            ("foobar", "Zm9vYmFy"),
        ] {
            assert_eq!(base64url_decode(coded).unwrap(), plain.as_bytes());
            assert_eq!(
                base64url_encode(plain.as_bytes()),
                coded.trim_end_matches('=')
            );
        }
        // Bytes whose base64 uses the two alphabets' differing characters.
        let bytes = [0xfb, 0xff, 0xbf];
        assert_eq!(base64url_encode(&bytes), "-_-_");
        assert_eq!(base64url_decode("-_-_").unwrap(), bytes);
        assert_eq!(base64url_decode("+/+/").unwrap(), bytes);
        assert!(base64url_decode("Zm9vY").is_err(), "cut short");
        assert!(base64url_decode("Zm9v!").is_err());
    }

    #[test]
    fn a_link_may_set_only_the_command_and_quadctl_then_asks_for_a_gait() {
        let link = ShareLink::from_url("http://h/?backend=webgl&vx=0.3&wz=").unwrap();
        assert_eq!(link.gait, None);
        assert_eq!(link.command, [Some(0.3), None, None]);
        assert_eq!(link.clone().require_gait(), Err(LinkError::NoGait));
        assert_eq!(ShareLink::from_query("").unwrap().command, [None; 3]);
        let url = format!("page?gait={}", encode_gait(&Gait::preset(GaitPreset::Pace)));
        let (gait, command) = ShareLink::from_url(&url).unwrap().require_gait().unwrap();
        assert_eq!((gait.name.as_str(), command), ("pace", [0.0; 3]));
        // Percent-escaped (a link pasted through a mail client).
        let escaped = OLD_EDITED.replace("vx=0.35", "vx=%30.35");
        assert_eq!(
            ShareLink::from_url(&escaped).unwrap().command[0],
            Some(0.35)
        );
    }

    #[test]
    fn broken_links_are_refused_with_the_reason() {
        let good = base64url_encode(b"{\"name\":\"x\"}");
        let trot = encode_gait(&Gait::preset(GaitPreset::Trot));
        let cut = &OLD_EDITED[..OLD_EDITED.find("gait=").unwrap() + 20];
        for (url, why) in [
            ("http://host/index.html", "no query"),
            ("http://host/?gait=@@@", "not base64url"),
            (&format!("http://host/?gait={good}"), "the link's gait"),
            (cut, "the link's gait"),
            (
                &format!("http://host/?gait={trot}&vx=fast"),
                "vx=fast is not a finite number",
            ),
            (
                &format!("http://host/?gait={trot}&wz=inf"),
                "wz=inf is not a finite number",
            ),
            ("http://host/?gait=%zz", "broken %-escape"),
            ("http://host/?vy=%ff", "not UTF-8"),
            (
                &format!("http://host/?gait={}", base64url_encode(&[0xff, 0xfe])),
                "not UTF-8 text",
            ),
        ] {
            let e = ShareLink::from_url(url).expect_err(url).to_string();
            assert!(e.contains(why), "{url}: {e}");
        }
    }
}
