//! The CSV road format: a user's own profile, `x,z` (m, m) or `t,z` (s, m).
//!
//! One header line `x,z` or `t,z`, then one `abscissa,height` pair a line,
//! abscissa strictly increasing, at least two rows. Blank lines and lines
//! starting with `#` are skipped. Values are linearly interpolated; outside
//! the file's range the first or last height is held. Errors name the file,
//! the 1-based line and what is expected. Parsing only: the caller reads the
//! file.
use super::{RoadAxis, RoadError};
use std::path::Path;

/// A parsed profile.
#[derive(Clone, Debug)]
pub(super) struct Profile {
    pub(super) axis: RoadAxis,
    /// Abscissa, m or s, strictly increasing.
    pub(super) u: Vec<f64>,
    /// Height, m.
    pub(super) z_m: Vec<f64>,
}

pub(super) fn parse(text: &str, path: &Path) -> Result<Profile, RoadError> {
    let err = |line: usize, what: String| RoadError::Csv {
        path: path.to_path_buf(),
        line,
        what,
    };
    let mut rows = text
        .lines()
        .enumerate()
        .map(|(i, l)| (i + 1, l.trim()))
        .filter(|(_, l)| !l.is_empty() && !l.starts_with('#'));
    let (header_line, header) = rows
        .next()
        .ok_or_else(|| err(1, "empty file: expected a header `x,z` or `t,z`".into()))?;
    let names: Vec<&str> = header.split(',').map(str::trim).collect();
    let (axis, name) = match names.as_slice() {
        ["x", "z"] => (RoadAxis::Distance, "x"),
        ["t", "z"] => (RoadAxis::Time, "t"),
        _ => {
            return Err(err(
                header_line,
                format!("missing header: expected `x,z` or `t,z`, found `{header}`"),
            ))
        }
    };
    let mut u = Vec::new();
    let mut z_m = Vec::new();
    let mut last_line = header_line;
    for (line, row) in rows {
        last_line = line;
        let fields: Vec<&str> = row.split(',').map(str::trim).collect();
        if fields.len() != 2 {
            return Err(err(
                line,
                format!(
                    "expected 2 comma-separated numbers `{name},z`, found {} fields in `{row}`",
                    fields.len()
                ),
            ));
        }
        let number = |s: &str, col: &str| -> Result<f64, RoadError> {
            match s.parse::<f64>() {
                Ok(v) if v.is_finite() => Ok(v),
                _ => Err(err(line, format!("{col} = `{s}` is not a finite number"))),
            }
        };
        let a = number(fields[0], name)?;
        let h = number(fields[1], "z")?;
        if let Some(&prev) = u.last() {
            if a <= prev {
                return Err(err(
                    line,
                    format!(
                        "{name} = {a} is not greater than the previous {name} = {prev}: {name} must be strictly increasing"
                    ),
                ));
            }
        }
        u.push(a);
        z_m.push(h);
    }
    if u.len() < 2 {
        return Err(err(
            last_line,
            format!("{} data rows: at least 2 are needed", u.len()),
        ));
    }
    Ok(Profile { axis, u, z_m })
}

/// Linear interpolation for abscissas visited in increasing order (amortised
/// O(1)); any order is correct, just slower when going back.
pub(super) struct Cursor<'a> {
    p: &'a Profile,
    i: usize,
}

impl<'a> Cursor<'a> {
    pub(super) fn new(p: &'a Profile) -> Self {
        Cursor { p, i: 0 }
    }

    pub(super) fn at(&mut self, u: f64) -> f64 {
        let (us, zs) = (&self.p.u, &self.p.z_m);
        let last = us.len() - 1;
        if u <= us[0] {
            return zs[0];
        }
        if u >= us[last] {
            return zs[last];
        }
        if us[self.i] > u {
            self.i = 0;
        }
        while us[self.i + 1] < u {
            self.i += 1;
        }
        let i = self.i;
        let f = (u - us[i]) / (us[i + 1] - us[i]);
        zs[i] + f * (zs[i + 1] - zs[i])
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn p(text: &str) -> Result<Profile, RoadError> {
        parse(text, Path::new("road.csv"))
    }

    #[test]
    fn comments_and_blank_lines_are_skipped() {
        let prof = p("# my road\n\nx,z\n0,0\n\n1,0.5\n").unwrap();
        assert_eq!(prof.axis, RoadAxis::Distance);
        assert_eq!(prof.u, vec![0.0, 1.0]);
        let mut c = Cursor::new(&prof);
        assert_eq!(c.at(0.25), 0.125);
        assert_eq!(c.at(-3.0), 0.0);
        assert_eq!(c.at(9.0), 0.5);
    }

    #[test]
    fn errors_name_file_and_line() {
        let e = p("x,z\n0,0\n1,abc\n").unwrap_err().to_string();
        assert_eq!(e, "road CSV road.csv:3: z = `abc` is not a finite number");
        let e = p("t,z\n0,0\n0.5,1\n0.5,2\n").unwrap_err().to_string();
        assert!(
            e.starts_with("road CSV road.csv:4: t = 0.5 is not greater"),
            "{e}"
        );
        let e = p("0,0\n1,1\n").unwrap_err().to_string();
        assert!(e.starts_with("road CSV road.csv:1: missing header"), "{e}");
        let e = p("x,z\n0,0,1\n").unwrap_err().to_string();
        assert!(e.contains(":2: expected 2"), "{e}");
        let e = p("x,z\n0,0\n").unwrap_err().to_string();
        assert!(e.contains(":2: 1 data rows"), "{e}");
    }
}
