//! Where a command's gait comes from: a preset, a gait file saved by the page,
//! or the page's share link (which also carries the velocity command), so that
//! a gait designed in the page runs on the robot as it is. The link is read by
//! the core's codec, the one the page writes it with.

use quadcore::gait::{Gait, GaitPreset, ShareLink};

/// A gait named on the command line (`--gait`), or one read from a share link
/// (`--link`); the last of them given wins.
pub enum GaitArg {
    Named(String),
    Given(Box<Gait>),
}

impl GaitArg {
    /// `--link URL`: the share link's gait, and its command (forward,
    /// lateral, yaw rate; zero where the link has none) for the command's
    /// flags to start from.
    pub fn from_link(url: &str) -> Result<(GaitArg, [f64; 3]), String> {
        let (gait, command) = ShareLink::from_url(url)
            .and_then(ShareLink::require_gait)
            .map_err(|e| format!("--link: {e}"))?;
        Ok((GaitArg::Given(Box::new(gait)), command))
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

#[cfg(test)]
mod tests {
    use super::*;
    use quadcore::gait::share::{encode_gait, share_url};

    fn link(arg: &str) -> Result<(Gait, [f64; 3]), String> {
        let (g, command) = GaitArg::from_link(arg)?;
        Ok((g.load()?, command))
    }

    #[test]
    fn a_share_link_gives_its_gait_and_command_exactly() {
        let mut gait = Gait::preset(GaitPreset::Pace);
        gait.name = "my pace, edited".into();
        gait.cycle = 0.73;
        let url = share_url(
            "http://127.0.0.1:8000/index.html?backend=webgl#x",
            &["backend"],
            &gait,
            [0.35, -0.1, 0.25],
        );
        let (got, command) = link(&url).unwrap();
        assert_eq!(got.to_json(), gait.to_json());
        assert_eq!(command, [0.35, -0.1, 0.25]);
        // Without a command: standing still.
        let bare = format!("page?gait={}", encode_gait(&gait));
        assert_eq!(link(&bare).unwrap().1, [0.0; 3]);
    }

    #[test]
    fn broken_links_are_refused_with_the_reason() {
        let trot = encode_gait(&Gait::preset(GaitPreset::Trot));
        for (url, why) in [
            ("http://host/index.html", "no query"),
            ("http://host/?vx=0.3", "no gait"),
            ("http://host/?gait=@@@", "not base64url"),
            (
                &format!("http://host/?gait={trot}&vx=fast"),
                "vx=fast is not a finite number",
            ),
            ("http://host/?gait=%zz", "broken %-escape"),
        ] {
            let e = link(url).err().unwrap_or_default();
            assert!(e.starts_with("--link: ") && e.contains(why), "{url}: {e}");
        }
    }
}
