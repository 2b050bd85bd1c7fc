//! `--flag value` command lines read one flag at a time, with the command's
//! name in every error (shared by the subcommands).

pub struct Flags<'a> {
    command: &'static str,
    it: std::slice::Iter<'a, String>,
    flag: &'a str,
}

impl<'a> Flags<'a> {
    pub fn new(command: &'static str, args: &'a [String]) -> Self {
        Self {
            command,
            it: args.iter(),
            flag: "",
        }
    }

    /// The next flag, if any.
    pub fn next_flag(&mut self) -> Option<&'a str> {
        self.flag = self.it.next()?.as_str();
        Some(self.flag)
    }

    /// The current flag's value.
    pub fn value(&mut self) -> Result<String, String> {
        self.it
            .next()
            .cloned()
            .ok_or_else(|| format!("{}: {} needs a value", self.command, self.flag))
    }

    /// The current flag's value as a finite number.
    pub fn number(&mut self) -> Result<f64, String> {
        let v = self.value()?;
        v.parse::<f64>()
            .ok()
            .filter(|x| x.is_finite())
            .ok_or_else(|| {
                format!(
                    "{}: {} must be a finite number, not '{v}'",
                    self.command, self.flag
                )
            })
    }

    /// The error for a flag the command does not know.
    pub fn unknown(&self, flag: &str) -> String {
        format!("{}: unknown option '{flag}'", self.command)
    }
}
