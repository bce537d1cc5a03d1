//! The project's DBC, `config/hps.dbc`, read with the `can-dbc` crate (a
//! maintained DBC parser, its grammar in pest) and put in the shape the code
//! and its tests use: messages by identifier with their signals, value
//! tables (`VAL_`), comments (`CM_`), cycle time (`BA_ "GenMsgCycleTime"`)
//! and CAN FD frame format.
//!
//! What can-dbc parses but does not interpret, and this module does (a small,
//! focused part, kept here because it is this protocol's rule, not DBC
//! syntax):
//! - **The frame format.** can-dbc gives the `VFrameFormat` attribute as a
//!   raw value (an index, or a string default); which values mean CAN FD is
//!   Vector's convention, as cantools reads it: an ENUM whose choices 14 and
//!   15 are `StandardCAN_FD` and `ExtendedCAN_FD`, or an INT indexing those
//!   standard choices; its `BA_DEF_DEF_` default, or classic without one.
//!   Messages have no `fd` flag in can-dbc.
//! - **Checks can-dbc does not make:** a message's DLC is its length in
//!   bytes and must be one its format allows (at most 8 for a classic
//!   message, an FD length 0..=8, 12, 16, 20, 24, 32, 48, 64 for an FD one);
//!   no two messages share an identifier; no message has two signals of one
//!   name or a signal of length 0; a comment, value table or attribute
//!   names a message (and signal) that exists. can-dbc accepts all of these.
//! - **Lines.** can-dbc's syntax errors (pest's) name the line and column;
//!   its syntax tree has no positions, so the errors of the checks above
//!   name the line of the statement at fault by finding it in the text.
//! - **Strings.** can-dbc keeps `\"` escaped in quoted strings; it is
//!   unescaped here.
//!
//! Multiplexer indicators (`M`, `m3`) are kept as text; hps.dbc has none.
//! Other sections (`NS_`, `BS_`, other attributes, …) are read by can-dbc
//! and not kept.
//!
//! Offline tooling: this allocates freely and is not for the control cycle.

use can_dbc::{
    AttributeDefinition, AttributeValue, AttributeValueType, Comment, MessageId,
    MultiplexIndicator, ValueDescription, ValueType,
};
use thiserror::Error;

use super::frame::FrameFormat;

/// A parse error, with the 1-based line where the statement starts (or,
/// for a syntax error, where can-dbc's parser stopped).
#[derive(Clone, Debug, PartialEq, Eq, Error)]
#[error("DBC line {line}: {message}")]
pub struct DbcError {
    /// 1-based line number (0 if the file gives none).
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

const EXTENDED_FLAG: u32 = 0x8000_0000;

/// The frame-format attribute.
const VFRAMEFORMAT: &str = "VFrameFormat";

/// The cycle-time attribute, ms.
const GENMSGCYCLETIME: &str = "GenMsgCycleTime";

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

/// Parses DBC text.
pub fn parse(text: &str) -> Result<Dbc, DbcError> {
    let raw = can_dbc::Dbc::try_from(text).map_err(syntax_error)?;
    let lines = Lines(text);
    let mut dbc = Dbc {
        version: Some(unescape(&raw.version.0)).filter(|v| !v.is_empty()),
        nodes: raw.nodes.iter().map(|n| n.0.clone()).collect(),
        ..Dbc::default()
    };
    for m in &raw.messages {
        let raw_id = m.id.raw();
        let line = lines.find(&["BO_", &raw_id.to_string()]);
        let err = |message: String| DbcError { line, message };
        let dlc = u8::try_from(m.size)
            .map_err(|_| err(format!("{}: DLC {} too large", m.name, m.size)))?;
        let mut msg = DbcMessage {
            id: raw_id & !EXTENDED_FLAG,
            extended: matches!(m.id, MessageId::Extended(_)),
            name: m.name.clone(),
            dlc,
            fd: false,
            line,
            sender: m.transmitter.clone().unwrap_or_default(),
            signals: Vec::new(),
            comment: None,
            cycle_time_ms: None,
        };
        for (k, s) in m.signals.iter().enumerate() {
            let sig_line = || lines.find_after(line, &["SG_", &s.name], k);
            if msg.signal(&s.name).is_some() {
                return Err(DbcError {
                    line: sig_line(),
                    message: format!("duplicate signal {} in {}", s.name, m.name),
                });
            }
            let bits = |v: u64, what: &str| {
                u16::try_from(v).map_err(|_| DbcError {
                    line: sig_line(),
                    message: format!("{}: {what} {v} too large", s.name),
                })
            };
            let length = bits(s.size, "length")?;
            if length == 0 {
                return Err(DbcError {
                    line: sig_line(),
                    message: format!("signal {} has length 0", s.name),
                });
            }
            msg.signals.push(DbcSignal {
                name: s.name.clone(),
                multiplex: match &s.multiplexer_indicator {
                    MultiplexIndicator::Plain => None,
                    MultiplexIndicator::Multiplexor => Some("M".into()),
                    MultiplexIndicator::MultiplexedSignal(v) => Some(format!("m{v}")),
                    MultiplexIndicator::MultiplexorAndMultiplexedSignal(v) => {
                        Some(format!("m{v}M"))
                    }
                },
                start_bit: bits(s.start_bit, "start bit")?,
                length,
                byte_order: match s.byte_order {
                    can_dbc::ByteOrder::LittleEndian => ByteOrder::LittleEndian,
                    can_dbc::ByteOrder::BigEndian => ByteOrder::BigEndian,
                },
                signed: s.value_type == ValueType::Signed,
                factor: s.factor,
                offset: s.offset,
                min: number(s.min),
                max: number(s.max),
                unit: unescape(&s.unit),
                receivers: s.receivers.clone(),
                values: Vec::new(),
                comment: None,
            });
        }
        dbc.messages.push(msg);
    }
    let mut ids: Vec<(u32, bool)> = dbc.messages.iter().map(|m| (m.id, m.extended)).collect();
    ids.sort_unstable();
    if let Some(w) = ids.windows(2).find(|w| w[0] == w[1]) {
        return Err(DbcError {
            line: 0,
            message: format!("duplicate message id {:#x}", w[0].0),
        });
    }
    for c in &raw.comments {
        match c {
            Comment::Plain { comment } => dbc.comment = Some(unescape(comment)),
            Comment::Node { name, comment } => {
                dbc.node_comments.push((name.clone(), unescape(comment)));
            }
            Comment::Message { id, comment } => {
                let line = || lines.find(&["CM_", "BO_", &id.raw().to_string()]);
                find_message(&mut dbc, *id, line)?.comment = Some(unescape(comment));
            }
            Comment::Signal {
                message_id,
                name,
                comment,
            } => {
                let line = || lines.find(&["CM_", "SG_", &message_id.raw().to_string(), name]);
                find_signal(&mut dbc, *message_id, name, line)?.comment = Some(unescape(comment));
            }
            // Environment-variable comments carry nothing we use.
            Comment::EnvVar { .. } => {}
        }
    }
    for v in &raw.value_descriptions {
        let ValueDescription::Signal {
            message_id,
            name,
            value_descriptions,
        } = v
        else {
            continue;
        };
        let line = || lines.find(&["VAL_", &message_id.raw().to_string(), name]);
        find_signal(&mut dbc, *message_id, name, line)?.values = value_descriptions
            .iter()
            .map(|d| (d.id, unescape(&d.description)))
            .collect();
    }
    let mut formats = FrameFormats::default();
    for d in &raw.attribute_definitions {
        if let AttributeDefinition::Message(name, kind) | AttributeDefinition::Plain(name, kind) = d
        {
            if name == VFRAMEFORMAT {
                let line = lines.find(&["BA_DEF_", "BO_", &quoted(VFRAMEFORMAT)]);
                formats.choices = Some((
                    match kind {
                        AttributeValueType::Enum(choices) => choices.clone(),
                        AttributeValueType::Int(..) => {
                            VFRAMEFORMAT_CHOICES.map(str::to_owned).to_vec()
                        }
                        other => {
                            return Err(DbcError {
                                line,
                                message: format!(
                                    "VFrameFormat must be ENUM or INT, found {other:?}"
                                ),
                            })
                        }
                    },
                    line,
                ));
            }
        }
    }
    formats.default = raw.attribute_default(VFRAMEFORMAT).cloned();
    for a in &raw.attribute_values_message {
        let raw_id = a.message_id.raw().to_string();
        let line = lines.find(&["BA_", &quoted(&a.name), "BO_", &raw_id]);
        let err = |message: String| DbcError { line, message };
        if a.name == GENMSGCYCLETIME {
            let ms = match a.value {
                AttributeValue::Uint(v) => u32::try_from(v).ok(),
                _ => None,
            }
            .ok_or_else(|| err(format!("cycle time {:?} is no u32 of ms", a.value)))?;
            find_message(&mut dbc, a.message_id, || line)?.cycle_time_ms = Some(ms);
        } else if a.name == VFRAMEFORMAT {
            find_message(&mut dbc, a.message_id, || line)?;
            formats.values.push((a.message_id, a.value.clone(), line));
        }
    }
    formats.apply(&mut dbc)?;
    Ok(dbc)
}

/// A can-dbc error as ours: pest's syntax errors with their line.
fn syntax_error(e: can_dbc::DbcError) -> DbcError {
    let line = match &e {
        can_dbc::DbcError::Pest(p) => match p.line_col {
            pest::error::LineColLocation::Pos((l, _))
            | pest::error::LineColLocation::Span((l, _), _) => l,
        },
        _ => 0,
    };
    let message = match &e {
        // pest's own text draws the line with a caret over several lines;
        // its variant's message alone fits on one.
        can_dbc::DbcError::Pest(p) => format!("syntax error: {}", p.variant.message()),
        other => other.to_string(),
    };
    DbcError { line, message }
}

/// The numeric value as f64.
fn number(v: can_dbc::NumericValue) -> f64 {
    match v {
        can_dbc::NumericValue::Uint(u) => u as f64,
        can_dbc::NumericValue::Int(i) => i as f64,
        can_dbc::NumericValue::Double(d) => d,
    }
}

/// `"name"` as written in the file.
fn quoted(name: &str) -> String {
    format!("\"{name}\"")
}

/// A quoted string's text with `\"` and `\\` unescaped.
fn unescape(s: &str) -> String {
    let mut out = String::with_capacity(s.len());
    let mut chars = s.chars();
    while let Some(ch) = chars.next() {
        match ch {
            '\\' => out.extend(chars.next()),
            ch => out.push(ch),
        }
    }
    out
}

/// The text's lines, to name the line of a statement can-dbc parsed.
struct Lines<'a>(&'a str);

impl Lines<'_> {
    /// The 1-based line of the first statement whose leading words are
    /// `words` (0 if none).
    fn find(&self, words: &[&str]) -> usize {
        self.find_after(0, words, 0)
    }

    /// The 1-based line of the `nth` (0-based) statement after line
    /// `after` whose leading words are `words` (0 if none).
    fn find_after(&self, after: usize, words: &[&str], nth: usize) -> usize {
        self.0
            .lines()
            .enumerate()
            .skip(after)
            .filter(|(_, l)| {
                let mut w = l
                    .split(|c: char| c.is_whitespace() || c == ':' || c == ';')
                    .filter(|w| !w.is_empty());
                words.iter().all(|want| w.next() == Some(want))
            })
            .nth(nth)
            .map_or(0, |(i, _)| i + 1)
    }
}

fn find_message(
    dbc: &mut Dbc,
    id: MessageId,
    line: impl Fn() -> usize,
) -> Result<&mut DbcMessage, DbcError> {
    let raw = id.raw();
    let (plain, ext) = (raw & !EXTENDED_FLAG, raw & EXTENDED_FLAG != 0);
    dbc.messages
        .iter_mut()
        .find(|m| m.id == plain && m.extended == ext)
        .ok_or_else(|| DbcError {
            line: line(),
            message: format!("unknown message id {raw}"),
        })
}

fn find_signal<'a>(
    dbc: &'a mut Dbc,
    id: MessageId,
    name: &str,
    line: impl Fn() -> usize,
) -> Result<&'a mut DbcSignal, DbcError> {
    let msg = find_message(dbc, id, &line)?;
    let msg_name = msg.name.clone();
    msg.signals
        .iter_mut()
        .find(|s| s.name == name)
        .ok_or_else(|| DbcError {
            line: line(),
            message: format!("unknown signal {name} in {msg_name}"),
        })
}

/// What the file says about `VFrameFormat`, applied once it is all read.
#[derive(Default)]
struct FrameFormats {
    /// The choices of its `BA_DEF_` (the standard ones for an INT), and the
    /// line of that definition.
    choices: Option<(Vec<String>, usize)>,
    /// Its `BA_DEF_DEF_` value (a choice, or an index for INT).
    default: Option<AttributeValue>,
    /// `BA_` values: (message, value, line).
    values: Vec<(MessageId, AttributeValue, usize)>,
}

impl FrameFormats {
    /// Sets every message's `fd` and checks its DLC against its format.
    fn apply(&self, dbc: &mut Dbc) -> Result<(), DbcError> {
        let choices = self.choices.as_ref();
        let name = |value: &AttributeValue, line: usize| -> Result<&str, DbcError> {
            let (choices, _) = choices.ok_or_else(|| DbcError {
                line,
                message: "VFrameFormat used without its BA_DEF_".into(),
            })?;
            let index = match value {
                AttributeValue::Uint(i) => usize::try_from(*i).unwrap_or(usize::MAX),
                other => {
                    return Err(DbcError {
                        line,
                        message: format!("VFrameFormat {other:?} is not a choice's index"),
                    })
                }
            };
            choices
                .get(index)
                .map(String::as_str)
                .ok_or_else(|| DbcError {
                    line,
                    message: format!("VFrameFormat {index} is not one of its choices"),
                })
        };
        let default_fd = match (&self.default, choices) {
            (Some(AttributeValue::String(d)), Some((choices, _))) => {
                d.ends_with("CAN_FD") && choices.contains(d)
            }
            (Some(d), Some((_, line))) => name(d, *line)?.ends_with("CAN_FD"),
            _ => false,
        };
        for m in &mut dbc.messages {
            m.fd = default_fd;
        }
        for (id, value, line) in &self.values {
            let fd = name(value, *line)?.ends_with("CAN_FD");
            find_message(dbc, *id, || *line)?.fd = fd;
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
        // can-dbc's syntax errors on one line; the checks' own errors.
        let e = parse("BO_ x M: 8 A\n").unwrap_err().to_string();
        assert!(e.starts_with("DBC line 1: syntax error: expected "), "{e}");
        assert!(!e.contains('\n'), "{e}");
        let e = parse(&format!("{ok}VAL_ 1 Nope 0 \"a\" ;\n")).unwrap_err();
        assert_eq!(e.to_string(), "DBC line 4: unknown signal Nope in M");
        let e = parse(&format!("{ok} SG_ S : 8|8@1+ (1,0) [0|1] \"\" A\n")).unwrap_err();
        assert_eq!(e.to_string(), "DBC line 4: duplicate signal S in M");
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
