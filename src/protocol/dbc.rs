//! A small DBC parser, enough to check the code's signal tables against
//! `config/hps.dbc` and to let tools read it.
//!
//! Understood: `VERSION`, `BU_`, `BO_`, `SG_` (both byte orders, signedness,
//! `(factor,offset)`, `[min|max]`, unit, receivers, multiplexer markers kept
//! as text), `VAL_`, `CM_` (global, node, message and signal comments, also
//! spanning lines), `BA_ "GenMsgCycleTime"`, and the frame format: the
//! `VFrameFormat` attribute (Vector's convention, as cantools reads it: an
//! ENUM whose choices 14 and 15 are `StandardCAN_FD` and `ExtendedCAN_FD`,
//! or an INT indexing those standard choices; its `BA_DEF_DEF_` default, or
//! classic without one) on `BA_DEF_`, `BA_DEF_DEF_` and `BA_ … BO_`. A
//! message's DLC is its length in bytes: at most 8 for a classic message, an
//! FD length (0..=8, 12, 16, 20, 24, 32, 48, 64) for an FD one. Other
//! standard sections (`NS_`, `BS_`, other attributes, …) are skipped.
//! Anything else is an error that names the line.
//!
//! Offline tooling: this allocates freely and is not for the control cycle.

use thiserror::Error;

use super::frame::{FrameFormat, MAX_PAYLOAD};

/// A parse error, with the 1-based line where the statement starts.
#[derive(Clone, Debug, PartialEq, Eq, Error)]
#[error("DBC line {line}: {message}")]
pub struct DbcError {
    /// 1-based line number.
    pub line: usize,
    /// What is wrong.
    pub message: String,
}

/// Byte order of a signal.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ByteOrder {
    /// Intel, DBC `@1`.
    LittleEndian,
    /// Motorola, DBC `@0`.
    BigEndian,
}

/// One `SG_` line, with its value table and comment.
#[derive(Clone, Debug, PartialEq)]
pub struct DbcSignal {
    /// Signal name.
    pub name: String,
    /// Multiplexer indicator (`M`, `m3`, …) if any.
    pub multiplex: Option<String>,
    /// Start bit as written in the DBC.
    pub start_bit: u16,
    /// Length in bits.
    pub length: u16,
    /// Byte order.
    pub byte_order: ByteOrder,
    /// `-` (signed) rather than `+`.
    pub signed: bool,
    /// Scale factor.
    pub factor: f64,
    /// Offset.
    pub offset: f64,
    /// Physical minimum.
    pub min: f64,
    /// Physical maximum.
    pub max: f64,
    /// Unit text.
    pub unit: String,
    /// Receiving nodes.
    pub receivers: Vec<String>,
    /// `VAL_` entries (raw value, description).
    pub values: Vec<(i64, String)>,
    /// `CM_ SG_` text.
    pub comment: Option<String>,
}

/// One `BO_` block.
#[derive(Clone, Debug, PartialEq)]
pub struct DbcMessage {
    /// Identifier without the extended flag.
    pub id: u32,
    /// Bit 31 was set in the DBC identifier (29-bit frame).
    pub extended: bool,
    /// Message name.
    pub name: String,
    /// Payload length, bytes (for FD messages too).
    pub dlc: u8,
    /// Its `VFrameFormat` is `StandardCAN_FD` or `ExtendedCAN_FD`.
    pub fd: bool,
    /// 1-based line of the `BO_`.
    pub line: usize,
    /// Sending node.
    pub sender: String,
    /// Signals in file order.
    pub signals: Vec<DbcSignal>,
    /// `CM_ BO_` text.
    pub comment: Option<String>,
    /// `BA_ "GenMsgCycleTime"`, ms.
    pub cycle_time_ms: Option<u32>,
}

impl DbcMessage {
    /// The signal called `name`.
    pub fn signal(&self, name: &str) -> Option<&DbcSignal> {
        self.signals.iter().find(|s| s.name == name)
    }
}

/// A parsed DBC file.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Dbc {
    /// `VERSION` string.
    pub version: Option<String>,
    /// `BU_` nodes.
    pub nodes: Vec<String>,
    /// Messages in file order.
    pub messages: Vec<DbcMessage>,
    /// The global `CM_ "…";` comment.
    pub comment: Option<String>,
    /// `CM_ BU_` comments (node, text).
    pub node_comments: Vec<(String, String)>,
}

impl Dbc {
    /// The message with identifier `id` (without the extended flag).
    pub fn message_by_id(&self, id: u32) -> Option<&DbcMessage> {
        self.messages.iter().find(|m| m.id == id)
    }

    /// The message called `name`.
    pub fn message(&self, name: &str) -> Option<&DbcMessage> {
        self.messages.iter().find(|m| m.name == name)
    }
}

/// The DBC name of `msg`'s message: per-corner messages append the corner
/// index (`CornerSensors2`), the others are their kind's name (`FdSensors`).
pub fn message_name(msg: &super::Message) -> String {
    let base = super::message_spec(msg.kind()).name;
    match msg.corner() {
        Some(c) => format!("{base}{}", c.index()),
        None => base.to_owned(),
    }
}

/// Sections that are valid DBC but carry nothing this parser keeps.
const SKIPPED: &[&str] = &[
    "BS_",
    "BA_DEF_REL_",
    "BA_DEF_DEF_REL_",
    "BA_REL_",
    "BA_DEF_SGTYPE_",
    "BA_SGTYPE_",
    "BU_SG_REL_",
    "BU_EV_REL_",
    "BU_BO_REL_",
    "BO_TX_BU_",
    "VAL_TABLE_",
    "SIG_GROUP_",
    "SIG_VALTYPE_",
    "SIG_TYPE_REF_",
    "SGTYPE_",
    "SGTYPE_VAL_",
    "SG_MUL_VAL_",
    "EV_",
    "ENVVAR_DATA_",
    "CAT_DEF_",
    "CAT_",
    "FILTER",
];

const EXTENDED_FLAG: u32 = 0x8000_0000;

/// Parses DBC text.
pub fn parse(text: &str) -> Result<Dbc, DbcError> {
    let mut dbc = Dbc::default();
    let mut formats = FrameFormats::default();
    let lines: Vec<&str> = text.lines().collect();
    let mut in_ns = false;
    let mut i = 0;
    while i < lines.len() {
        let line_no = i + 1;
        let raw = lines[i];
        i += 1;
        let line = raw.trim();
        if line.is_empty() || line.starts_with("//") {
            continue;
        }
        // The NS_ block is a list of indented symbol names.
        if in_ns {
            if raw.starts_with([' ', '\t']) {
                continue;
            }
            in_ns = false;
        }
        let err = |message: String| DbcError {
            line: line_no,
            message,
        };
        let mut c = Cursor::new(line);
        let keyword = c.word();
        match keyword {
            "VERSION" => dbc.version = Some(c.quoted().map_err(err)?),
            "NS_" => in_ns = true,
            "BU_" => {
                c.expect(':').map_err(err)?;
                dbc.nodes = c.rest().split_whitespace().map(str::to_owned).collect();
            }
            "BO_" => dbc
                .messages
                .push(parse_message(&mut c, line_no).map_err(err)?),
            "SG_" => {
                let signal = parse_signal(&mut c).map_err(err)?;
                let Some(msg) = dbc.messages.last_mut() else {
                    return Err(err("SG_ before any BO_".into()));
                };
                if msg.signal(&signal.name).is_some() {
                    return Err(err(format!(
                        "duplicate signal {} in {}",
                        signal.name, msg.name
                    )));
                }
                msg.signals.push(signal);
            }
            "CM_" => {
                // A comment may span lines: join until the closing quote and ';'.
                let mut statement = line.to_owned();
                while !comment_complete(&statement) {
                    let Some(next) = lines.get(i) else {
                        return Err(err("unterminated CM_".into()));
                    };
                    statement.push('\n');
                    statement.push_str(next);
                    i += 1;
                }
                parse_comment(&mut dbc, &statement).map_err(err)?;
            }
            "VAL_" => parse_values(&mut dbc, &mut c).map_err(err)?,
            "BA_" => parse_attribute(&mut dbc, &mut formats, &mut c, line_no).map_err(err)?,
            "BA_DEF_" => formats.definition(&mut c, line_no).map_err(err)?,
            "BA_DEF_DEF_" => formats.default_value(&mut c).map_err(err)?,
            k if SKIPPED.contains(&k) => {}
            k => return Err(err(format!("unexpected {k:?}"))),
        }
    }
    formats.apply(&mut dbc)?;
    let mut ids: Vec<(u32, bool)> = dbc.messages.iter().map(|m| (m.id, m.extended)).collect();
    ids.sort_unstable();
    if let Some(w) = ids.windows(2).find(|w| w[0] == w[1]) {
        return Err(DbcError {
            line: 0,
            message: format!("duplicate message id {:#x}", w[0].0),
        });
    }
    Ok(dbc)
}

fn parse_message(c: &mut Cursor, line: usize) -> Result<DbcMessage, String> {
    let raw_id = c.uint("message id")?;
    let raw_id = u32::try_from(raw_id).map_err(|_| format!("message id {raw_id} too large"))?;
    let name = c.ident("message name")?;
    c.expect(':')?;
    let dlc = c.uint("DLC")?;
    let dlc = u8::try_from(dlc)
        .ok()
        .filter(|&d| usize::from(d) <= MAX_PAYLOAD)
        .ok_or_else(|| format!("DLC {dlc} over {MAX_PAYLOAD} bytes"))?;
    let sender = c.ident("sender")?;
    c.end()?;
    Ok(DbcMessage {
        id: raw_id & !EXTENDED_FLAG,
        extended: raw_id & EXTENDED_FLAG != 0,
        name,
        dlc,
        fd: false,
        line,
        sender,
        signals: Vec::new(),
        comment: None,
        cycle_time_ms: None,
    })
}

fn parse_signal(c: &mut Cursor) -> Result<DbcSignal, String> {
    let name = c.ident("signal name")?;
    c.skip_ws();
    let multiplex = if c.peek() == Some(':') {
        None
    } else {
        Some(c.ident("multiplexer indicator")?)
    };
    c.expect(':')?;
    let start_bit = u16::try_from(c.uint("start bit")?).map_err(|_| "start bit too large")?;
    c.expect('|')?;
    let length = u16::try_from(c.uint("length")?).map_err(|_| "length too large")?;
    c.expect('@')?;
    let byte_order = match c.next_char() {
        Some('1') => ByteOrder::LittleEndian,
        Some('0') => ByteOrder::BigEndian,
        other => return Err(format!("byte order must be 0 or 1, found {other:?}")),
    };
    let signed = match c.next_char() {
        Some('-') => true,
        Some('+') => false,
        other => return Err(format!("sign must be + or -, found {other:?}")),
    };
    c.expect('(')?;
    let factor = c.float("factor")?;
    c.expect(',')?;
    let offset = c.float("offset")?;
    c.expect(')')?;
    c.expect('[')?;
    let min = c.float("minimum")?;
    c.expect('|')?;
    let max = c.float("maximum")?;
    c.expect(']')?;
    let unit = c.quoted()?;
    let receivers = c
        .rest()
        .split([',', ' ', '\t'])
        .filter(|s| !s.is_empty())
        .map(str::to_owned)
        .collect();
    if length == 0 {
        return Err(format!("signal {name} has length 0"));
    }
    Ok(DbcSignal {
        name,
        multiplex,
        start_bit,
        length,
        byte_order,
        signed,
        factor,
        offset,
        min,
        max,
        unit,
        receivers,
        values: Vec::new(),
        comment: None,
    })
}

/// True once `s` (starting with `CM_`) has its closing quote and `;`.
fn comment_complete(s: &str) -> bool {
    let mut in_quote = false;
    let mut escaped = false;
    let mut last_outside = None;
    for ch in s.chars() {
        if in_quote {
            match ch {
                _ if escaped => escaped = false,
                '\\' => escaped = true,
                '"' => in_quote = false,
                _ => {}
            }
        } else if ch == '"' {
            in_quote = true;
        } else if !ch.is_whitespace() {
            last_outside = Some(ch);
        }
    }
    !in_quote && last_outside == Some(';')
}

fn find_message(dbc: &mut Dbc, raw_id: u64) -> Result<&mut DbcMessage, String> {
    let id = u32::try_from(raw_id).map_err(|_| format!("message id {raw_id} too large"))?;
    let (plain, ext) = (id & !EXTENDED_FLAG, id & EXTENDED_FLAG != 0);
    dbc.messages
        .iter_mut()
        .find(|m| m.id == plain && m.extended == ext)
        .ok_or_else(|| format!("unknown message id {raw_id}"))
}

fn find_signal<'a>(dbc: &'a mut Dbc, raw_id: u64, name: &str) -> Result<&'a mut DbcSignal, String> {
    let msg = find_message(dbc, raw_id)?;
    let msg_name = msg.name.clone();
    msg.signals
        .iter_mut()
        .find(|s| s.name == name)
        .ok_or_else(|| format!("unknown signal {name} in {msg_name}"))
}

fn parse_comment(dbc: &mut Dbc, statement: &str) -> Result<(), String> {
    let mut c = Cursor::new(statement);
    c.word(); // CM_
    c.skip_ws();
    if c.peek() == Some('"') {
        dbc.comment = Some(c.quoted()?);
    } else {
        match c.word() {
            "BU_" => {
                let node = c.ident("node")?;
                let text = c.quoted()?;
                dbc.node_comments.push((node, text));
            }
            "BO_" => {
                let id = c.uint("message id")?;
                let text = c.quoted()?;
                find_message(dbc, id)?.comment = Some(text);
            }
            "SG_" => {
                let id = c.uint("message id")?;
                let name = c.ident("signal name")?;
                let text = c.quoted()?;
                find_signal(dbc, id, &name)?.comment = Some(text);
            }
            // Environment-variable comments carry nothing we use.
            "EV_" => return Ok(()),
            other => return Err(format!("unexpected CM_ object {other:?}")),
        }
    }
    c.expect(';')?;
    c.end()
}

fn parse_values(dbc: &mut Dbc, c: &mut Cursor) -> Result<(), String> {
    let id = c.uint("message id")?;
    let name = c.ident("signal name")?;
    let mut values = Vec::new();
    loop {
        c.skip_ws();
        if c.peek() == Some(';') {
            c.expect(';')?;
            c.end()?;
            break;
        }
        let value = c.int("value")?;
        let text = c.quoted()?;
        values.push((value, text));
    }
    find_signal(dbc, id, &name)?.values = values;
    Ok(())
}

fn parse_attribute(
    dbc: &mut Dbc,
    formats: &mut FrameFormats,
    c: &mut Cursor,
    line: usize,
) -> Result<(), String> {
    let attr = c.quoted()?;
    if attr == VFRAMEFORMAT {
        if c.word() != "BO_" {
            return Err("VFrameFormat must be a BO_ attribute".into());
        }
        let id = c.uint("message id")?;
        let value = c.uint("VFrameFormat value")?;
        c.expect(';')?;
        c.end()?;
        find_message(dbc, id)?;
        formats.values.push((id, value, line));
        return Ok(());
    }
    if attr != "GenMsgCycleTime" {
        return Ok(());
    }
    if c.word() != "BO_" {
        return Err("GenMsgCycleTime must be a BO_ attribute".into());
    }
    let id = c.uint("message id")?;
    let ms = c.uint("cycle time")?;
    let ms = u32::try_from(ms).map_err(|_| format!("cycle time {ms} too large"))?;
    c.expect(';')?;
    c.end()?;
    find_message(dbc, id)?.cycle_time_ms = Some(ms);
    Ok(())
}

/// The frame-format attribute.
const VFRAMEFORMAT: &str = "VFrameFormat";

/// The standard `VFrameFormat` choices (an INT definition indexes these).
const VFRAMEFORMAT_CHOICES: [&str; 16] = [
    "StandardCAN",
    "ExtendedCAN",
    "reserved",
    "J1939PG",
    "reserved",
    "reserved",
    "reserved",
    "reserved",
    "reserved",
    "reserved",
    "reserved",
    "reserved",
    "reserved",
    "reserved",
    "StandardCAN_FD",
    "ExtendedCAN_FD",
];

/// What the file says about `VFrameFormat`, applied once it is all read.
#[derive(Default)]
struct FrameFormats {
    /// The choices of its `BA_DEF_` (the standard ones for an INT), and the
    /// line of that definition.
    choices: Option<(Vec<String>, usize)>,
    /// Its `BA_DEF_DEF_` value, as written (a choice, or an index for INT).
    default: Option<String>,
    /// `BA_` values: (raw message id, value, line).
    values: Vec<(u64, u64, usize)>,
}

impl FrameFormats {
    /// `BA_DEF_ [object] "name" type …;`: keeps VFrameFormat's choices.
    fn definition(&mut self, c: &mut Cursor, line: usize) -> Result<(), String> {
        c.skip_ws();
        if c.peek() != Some('"') {
            c.word(); // the object type: BO_, SG_, BU_, EV_ or none
        }
        if c.quoted()? != VFRAMEFORMAT {
            return Ok(());
        }
        let choices = match c.word() {
            "ENUM" => {
                let mut v = vec![c.quoted()?];
                loop {
                    c.skip_ws();
                    match c.peek() {
                        Some(',') => {
                            c.expect(',')?;
                            v.push(c.quoted()?);
                        }
                        _ => break,
                    }
                }
                v
            }
            "INT" => VFRAMEFORMAT_CHOICES.map(str::to_owned).to_vec(),
            other => return Err(format!("VFrameFormat must be ENUM or INT, found {other:?}")),
        };
        self.choices = Some((choices, line));
        Ok(())
    }

    /// `BA_DEF_DEF_ "name" value;`: keeps VFrameFormat's default.
    fn default_value(&mut self, c: &mut Cursor) -> Result<(), String> {
        if c.quoted()? != VFRAMEFORMAT {
            return Ok(());
        }
        c.skip_ws();
        self.default = Some(if c.peek() == Some('"') {
            c.quoted()?
        } else {
            c.uint("VFrameFormat default")?.to_string()
        });
        Ok(())
    }

    /// Sets every message's `fd` and checks its DLC against its format.
    fn apply(&self, dbc: &mut Dbc) -> Result<(), DbcError> {
        let choices = self.choices.as_ref();
        let name = |index: u64, line: usize| -> Result<&str, DbcError> {
            let (choices, _) = choices.ok_or_else(|| DbcError {
                line,
                message: "VFrameFormat used without its BA_DEF_".into(),
            })?;
            choices
                .get(usize::try_from(index).unwrap_or(usize::MAX))
                .map(String::as_str)
                .ok_or_else(|| DbcError {
                    line,
                    message: format!("VFrameFormat {index} is not one of its choices"),
                })
        };
        let default_fd = match (&self.default, choices) {
            (Some(d), Some((choices, line))) => match d.parse::<u64>() {
                Ok(i) => name(i, *line)?.ends_with("CAN_FD"),
                Err(_) => d.ends_with("CAN_FD") && choices.contains(d),
            },
            _ => false,
        };
        for m in &mut dbc.messages {
            m.fd = default_fd;
        }
        for &(raw_id, value, line) in &self.values {
            let fd = name(value, line)?.ends_with("CAN_FD");
            let err = |message| DbcError { line, message };
            let m = find_message(dbc, raw_id).map_err(err)?;
            m.fd = fd;
        }
        for m in &dbc.messages {
            let format = if m.fd {
                FrameFormat::Fd
            } else {
                FrameFormat::Classic
            };
            if !format.valid_len(usize::from(m.dlc)) {
                return Err(DbcError {
                    line: m.line,
                    message: format!("{}: DLC {} is no {format} length", m.name, m.dlc),
                });
            }
        }
        Ok(())
    }
}

/// A character cursor over one statement.
struct Cursor<'a> {
    s: &'a str,
    pos: usize,
}

impl<'a> Cursor<'a> {
    fn new(s: &'a str) -> Self {
        Self { s, pos: 0 }
    }

    fn rest(&self) -> &'a str {
        &self.s[self.pos..]
    }

    fn peek(&self) -> Option<char> {
        self.rest().chars().next()
    }

    fn next_char(&mut self) -> Option<char> {
        let ch = self.peek()?;
        self.pos += ch.len_utf8();
        Some(ch)
    }

    fn skip_ws(&mut self) {
        let rest = self.rest();
        self.pos += rest.len() - rest.trim_start().len();
    }

    /// The next run of characters up to whitespace or punctuation.
    fn take_while(&mut self, pred: impl Fn(char) -> bool) -> &'a str {
        self.skip_ws();
        let rest = self.rest();
        let end = rest.find(|ch: char| !pred(ch)).unwrap_or(rest.len());
        self.pos += end;
        &rest[..end]
    }

    fn word(&mut self) -> &'a str {
        self.take_while(|ch| ch.is_ascii_alphanumeric() || ch == '_')
    }

    fn ident(&mut self, what: &str) -> Result<String, String> {
        let w = self.word();
        if w.is_empty() || w.starts_with(|ch: char| ch.is_ascii_digit()) {
            let found = self.rest().chars().take(12).collect::<String>();
            return Err(format!("expected {what}, found {found:?}"));
        }
        Ok(w.to_owned())
    }

    fn uint(&mut self, what: &str) -> Result<u64, String> {
        let t = self.take_while(|ch| ch.is_ascii_digit());
        t.parse()
            .map_err(|_| format!("expected {what} (unsigned integer), found {t:?}"))
    }

    fn int(&mut self, what: &str) -> Result<i64, String> {
        let t = self.take_while(|ch| ch.is_ascii_digit() || ch == '-' || ch == '+');
        t.parse()
            .map_err(|_| format!("expected {what} (integer), found {t:?}"))
    }

    fn float(&mut self, what: &str) -> Result<f64, String> {
        let t = self.take_while(|ch| ch.is_ascii_digit() || "+-.eE".contains(ch));
        t.parse::<f64>()
            .ok()
            .filter(|v| v.is_finite())
            .ok_or_else(|| format!("expected {what} (number), found {t:?}"))
    }

    fn expect(&mut self, want: char) -> Result<(), String> {
        self.skip_ws();
        match self.next_char() {
            Some(ch) if ch == want => Ok(()),
            other => Err(format!("expected {want:?}, found {other:?}")),
        }
    }

    /// A `"…"` string; `\"` and `\\` are unescaped.
    fn quoted(&mut self) -> Result<String, String> {
        self.expect('"')?;
        let mut out = String::new();
        loop {
            match self.next_char() {
                None => return Err("unterminated string".into()),
                Some('"') => return Ok(out),
                Some('\\') => match self.next_char() {
                    Some(ch) => out.push(ch),
                    None => return Err("unterminated string".into()),
                },
                Some(ch) => out.push(ch),
            }
        }
    }

    fn end(&mut self) -> Result<(), String> {
        self.skip_ws();
        match self.peek() {
            None => Ok(()),
            Some(_) => Err(format!("unexpected trailing {:?}", self.rest())),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const SMALL: &str = r#"VERSION "x"

NS_ :
	CM_
	VAL_

BS_:

BU_: A B C

BO_ 2147484000 Ext: 8 A
 SG_ Mux M : 0|8@1+ (1,0) [0|255] "" B
 SG_ Big m1 : 7|16@0- (0.5,-3) [-10.5|1e3] "deg C" B,C

CM_ "global
spanning lines";
CM_ BU_ A "node a";
CM_ BO_ 2147484000 "a message";
CM_ SG_ 2147484000 Big "big endian";
BA_DEF_ BO_ "GenMsgCycleTime" INT 0 10000;
BA_ "GenMsgCycleTime" BO_ 2147484000 20;
VAL_ 2147484000 Mux 0 "zero" 1 "one \"q\"" ;
"#;

    #[test]
    fn parses_every_supported_construct() {
        let dbc = parse(SMALL).expect("parses");
        assert_eq!(dbc.version.as_deref(), Some("x"));
        assert_eq!(dbc.nodes, ["A", "B", "C"]);
        assert_eq!(dbc.comment.as_deref(), Some("global\nspanning lines"));
        assert_eq!(dbc.node_comments, [("A".into(), "node a".into())]);
        let m = dbc.message("Ext").unwrap();
        assert_eq!((m.id, m.extended, m.dlc), (0x160, true, 8));
        assert_eq!(m.sender, "A");
        assert_eq!(m.comment.as_deref(), Some("a message"));
        assert_eq!(m.cycle_time_ms, Some(20));
        let mux = m.signal("Mux").unwrap();
        assert_eq!(mux.multiplex.as_deref(), Some("M"));
        assert_eq!(mux.values, [(0, "zero".into()), (1, "one \"q\"".into())]);
        let big = m.signal("Big").unwrap();
        assert_eq!(big.multiplex.as_deref(), Some("m1"));
        assert_eq!((big.start_bit, big.length), (7, 16));
        assert_eq!(big.byte_order, ByteOrder::BigEndian);
        assert!(big.signed);
        assert_eq!(
            (big.factor, big.offset, big.min, big.max),
            (0.5, -3.0, -10.5, 1e3)
        );
        assert_eq!(big.unit, "deg C");
        assert_eq!(big.receivers, ["B", "C"]);
        assert_eq!(big.comment.as_deref(), Some("big endian"));
    }

    fn error_line(text: &str) -> usize {
        parse(text).expect_err("must fail").line
    }

    #[test]
    fn malformed_input_names_the_line() {
        let ok = "BU_: A\nBO_ 1 M: 8 A\n SG_ S : 0|8@1+ (1,0) [0|1] \"\" A\n";
        assert!(parse(ok).is_ok());
        assert_eq!(
            error_line("BU_: A\n SG_ S : 0|8@1+ (1,0) [0|1] \"\" A\n"),
            2
        );
        assert_eq!(
            error_line("BU_: A\nBO_ 1 M: 8 A\n SG_ S : 0|8@2+ (1,0) [0|1] \"\" A\n"),
            3
        );
        assert_eq!(
            error_line("BU_: A\nBO_ 1 M: 8 A\n SG_ S : 0|8@1+ (1;0) [0|1] \"\" A\n"),
            3
        );
        assert_eq!(error_line("BO_ x M: 8 A\n"), 1);
        assert_eq!(error_line("BO_ 1 M: 8 A\n\nGARBAGE here\n"), 3);
        assert_eq!(error_line(&format!("{ok}VAL_ 1 Nope 0 \"a\" ;\n")), 4);
        assert_eq!(error_line(&format!("{ok}CM_ BO_ 9 \"no such\";\n")), 4);
        assert_eq!(error_line(&format!("{ok}\nCM_ \"open\n")), 5);
        assert_eq!(
            error_line(&format!("{ok} SG_ S : 8|8@1+ (1,0) [0|1] \"\" A\n")),
            4
        );
        assert!(parse("BO_ 1 M: 8 A\nBO_ 1 N: 8 A\n").is_err());
    }

    const FD: &str = r#"BU_: A
BO_ 272 Fd: 48 A
 SG_ S : 0|8@1+ (1,0) [0|1] "" A
BO_ 16 Classic: 8 A
 SG_ S : 0|8@1+ (1,0) [0|1] "" A
BA_DEF_ BO_ "GenMsgCycleTime" INT 0 10000;
BA_DEF_ BO_ "VFrameFormat" ENUM "StandardCAN","ExtendedCAN","reserved","J1939PG","reserved","reserved","reserved","reserved","reserved","reserved","reserved","reserved","reserved","reserved","StandardCAN_FD","ExtendedCAN_FD";
BA_DEF_DEF_ "VFrameFormat" "StandardCAN";
BA_ "VFrameFormat" BO_ 272 14;
"#;

    #[test]
    fn reads_the_frame_format_and_fd_lengths() {
        let dbc = parse(FD).expect("parses");
        let fd = dbc.message("Fd").unwrap();
        assert_eq!((fd.fd, fd.dlc, fd.line), (true, 48, 2));
        assert!(!dbc.message("Classic").unwrap().fd);
        // The default applies to messages without a value; an INT
        // definition indexes the standard choices.
        let all_fd = FD.replace(
            r#"BA_DEF_DEF_ "VFrameFormat" "StandardCAN";"#,
            r#"BA_DEF_DEF_ "VFrameFormat" "StandardCAN_FD";"#,
        );
        let classic_dlc_12 = all_fd.replace("BO_ 16 Classic: 8", "BO_ 16 Classic: 12");
        assert!(
            parse(&classic_dlc_12)
                .unwrap()
                .message("Classic")
                .unwrap()
                .fd
        );
        let int = FD
            .lines()
            .map(|l| {
                if l.starts_with(r#"BA_DEF_ BO_ "VFrameFormat""#) {
                    r#"BA_DEF_ BO_ "VFrameFormat" INT 0 15;"#
                } else if l.starts_with("BA_DEF_DEF_") {
                    r#"BA_DEF_DEF_ "VFrameFormat" 0;"#
                } else {
                    l
                }
            })
            .collect::<Vec<_>>()
            .join("\n");
        let dbc = parse(&int).expect("INT definition");
        assert!(dbc.message("Fd").unwrap().fd && !dbc.message("Classic").unwrap().fd);
    }

    #[test]
    fn frame_format_errors_name_the_line() {
        // An FD length on a classic message, a non-FD length on an FD one.
        assert_eq!(
            error_line(&FD.replace("BO_ 16 Classic: 8", "BO_ 16 Classic: 12")),
            4
        );
        assert_eq!(
            error_line(&FD.replace("BO_ 272 Fd: 48", "BO_ 272 Fd: 47")),
            2
        );
        assert_eq!(
            error_line(&FD.replace("BO_ 272 Fd: 48", "BO_ 272 Fd: 65")),
            2
        );
        // A value without a choice, on an unknown message, without BA_DEF_.
        assert_eq!(error_line(&FD.replace("BO_ 272 14;", "BO_ 272 16;")), 9);
        assert_eq!(error_line(&FD.replace("BO_ 272 14;", "BO_ 999 14;")), 9);
        let no_def: String = FD
            .lines()
            .filter(|l| !l.starts_with(r#"BA_DEF_ BO_ "VFrameFormat""#))
            .map(|l| format!("{l}\n"))
            .collect();
        assert_eq!(error_line(&no_def), 8);
    }

    #[test]
    fn never_panics_on_truncated_input() {
        // Every prefix of a valid file either parses or errors.
        for end in 0..SMALL.len() {
            if SMALL.is_char_boundary(end) {
                let _ = parse(&SMALL[..end]);
            }
        }
    }
}
