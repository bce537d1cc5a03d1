//! The CSV road format: a user's own profile, `x,z` (m, m) or `t,z` (s, m),
//! and for the full car `x,z_left,z_right` (m, m, m: the left and right
//! wheel tracks).
//!
//! One header line (`x,z`, `t,z` or `x,z_left,z_right`), then one row of
//! numbers a line (abscissa, then the heights),
//! abscissa strictly increasing, at least two rows. Blank lines and lines
//! starting with `#` are skipped. Values are linearly interpolated; outside
//! the file's range the first or last height is held. Errors name the file,
//! the 1-based line and what is expected. Parsing only: the caller reads the
//! file.
//!
//! Not the `csv` crate: the format has no quoting or escapes (numbers
//! only), so what the crate would do here is the `split(',')`; the rest
//! (which header, finite numbers, a strictly increasing abscissa, errors
//! with the line) is this module's either way.
use super::{RoadAxis, RoadError};
use std::path::Path;

/// A parsed profile: one abscissa column and one or more height columns.
#[derive(Clone, Debug)]
pub(super) struct Profile {
    pub(super) axis: RoadAxis,
    /// Abscissa, m or s, strictly increasing.
    pub(super) u: Vec<f64>,
    /// Heights, m: one column per track (one for `x,z` and `t,z`; left and
    /// right for `x,z_left,z_right`).
    pub(super) z_m: Vec<Vec<f64>>,
}

/// A header the parser accepts: its column names and the abscissa's axis.
type Header = (&'static [&'static str], RoadAxis);

/// The quarter car's headers.
const SINGLE: [Header; 2] = [
    (&["x", "z"], RoadAxis::Distance),
    (&["t", "z"], RoadAxis::Time),
];
/// The full car's headers: two tracks, or one track for both.
const TWO_TRACK: [Header; 3] = [
    (&["x", "z_left", "z_right"], RoadAxis::Distance),
    (&["x", "z"], RoadAxis::Distance),
    (&["t", "z"], RoadAxis::Time),
];

/// A single-track profile, `x,z` or `t,z`.
pub(super) fn parse(text: &str, path: &Path) -> Result<Profile, RoadError> {
    parse_with(text, path, &SINGLE, "`x,z` or `t,z`")
}

/// A full-car profile: `x,z_left,z_right`, or `x,z` / `t,z` for both tracks.
pub(super) fn parse_two_track(text: &str, path: &Path) -> Result<Profile, RoadError> {
    parse_with(text, path, &TWO_TRACK, "`x,z_left,z_right`, `x,z` or `t,z`")
}

fn parse_with(
    text: &str,
    path: &Path,
    headers: &[Header],
    expected: &str,
) -> Result<Profile, RoadError> {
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
        .ok_or_else(|| err(1, format!("empty file: expected a header {expected}")))?;
    let names: Vec<&str> = header.split(',').map(str::trim).collect();
    let Some(&(cols, axis)) = headers.iter().find(|(h, _)| *h == names.as_slice()) else {
        return Err(err(
            header_line,
            format!("missing header: expected {expected}, found `{header}`"),
        ));
    };
    let name = cols[0];
    let mut u = Vec::new();
    let mut z_m = vec![Vec::new(); cols.len() - 1];
    let mut last_line = header_line;
    for (line, row) in rows {
        last_line = line;
        let fields: Vec<&str> = row.split(',').map(str::trim).collect();
        if fields.len() != cols.len() {
            return Err(err(
                line,
                format!(
                    "expected {} comma-separated numbers `{}`, found {} fields in `{row}`",
                    cols.len(),
                    cols.join(","),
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
        let heights = fields[1..]
            .iter()
            .zip(&cols[1..])
            .map(|(f, c)| number(f, c))
            .collect::<Result<Vec<f64>, _>>()?;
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
        for (col, h) in z_m.iter_mut().zip(heights) {
            col.push(h);
        }
    }
    if u.len() < 2 {
        return Err(err(
            last_line,
            format!("{} data rows: at least 2 are needed", u.len()),
        ));
    }
    Ok(Profile { axis, u, z_m })
}

/// Linear interpolation of one height column for abscissas visited in
/// increasing order (amortised O(1)); any order is correct, just slower when
/// going back.
pub(super) struct Cursor<'a> {
    u: &'a [f64],
    z: &'a [f64],
    i: usize,
}

impl<'a> Cursor<'a> {
    /// Over column `col` of `p`.
    pub(super) fn new(p: &'a Profile, col: usize) -> Self {
        Cursor {
            u: &p.u,
            z: &p.z_m[col],
            i: 0,
        }
    }

    pub(super) fn at(&mut self, u: f64) -> f64 {
        let (us, zs) = (self.u, self.z);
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
        let mut c = Cursor::new(&prof, 0);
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

    #[test]
    fn two_track_files_have_a_column_per_track() {
        let prof =
            parse_two_track("x,z_left,z_right\n0,0,0.1\n2,0.2,0.3\n", Path::new("r.csv")).unwrap();
        assert_eq!(prof.z_m.len(), 2);
        assert_eq!(Cursor::new(&prof, 0).at(1.0), 0.1);
        assert_eq!(Cursor::new(&prof, 1).at(1.0), 0.2);
        let one = parse_two_track("x,z\n0,0\n1,1\n", Path::new("r.csv")).unwrap();
        assert_eq!(one.z_m.len(), 1);
        let e = parse_two_track("x,z_left,z_right\n0,0,0\n1,0\n", Path::new("r.csv"))
            .unwrap_err()
            .to_string();
        assert_eq!(
            e,
            "road CSV r.csv:3: expected 3 comma-separated numbers `x,z_left,z_right`, found 2 fields in `1,0`"
        );
        let e = parse_two_track("x,z_left,z_right\n0,0,0\n1,0,nan\n", Path::new("r.csv"))
            .unwrap_err()
            .to_string();
        assert_eq!(
            e,
            "road CSV r.csv:3: z_right = `nan` is not a finite number"
        );
        let e = parse_two_track("x,left,right\n", Path::new("r.csv"))
            .unwrap_err()
            .to_string();
        assert!(
            e.contains(":1: missing header: expected `x,z_left,z_right`"),
            "{e}"
        );
        // The quarter car does not take two tracks.
        let e = parse("x,z_left,z_right\n0,0,0\n1,0,0\n", Path::new("r.csv"))
            .unwrap_err()
            .to_string();
        assert!(e.contains("expected `x,z` or `t,z`"), "{e}");
    }
}
