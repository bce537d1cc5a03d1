//! Checks that the code's signal tables are exactly `config/hps.dbc`.
//!
//! For every message kind and corner, classic and CAN FD: identifier, frame
//! format (`VFrameFormat`), DLC (the length in bytes), sender and cycle time;
//! for every signal: start bit, length, byte order, signedness, factor
//! (relative tolerance 1e-9) and offset. A signal present on one side only is
//! a failure, in either direction, and so is a DBC message the code lacks.

use hps::protocol::dbc::{self, ByteOrder, Dbc};
use hps::protocol::{identify, message_spec, Corner, FrameFormat, MessageKind, HPS_DBC};

fn load() -> Dbc {
    dbc::parse(HPS_DBC).expect("config/hps.dbc parses")
}

fn close(a: f64, b: f64) -> bool {
    a == b || (a - b).abs() <= 1e-9 * a.abs().max(b.abs())
}

/// Every (kind, corner, DBC name, id) the code defines.
fn code_messages() -> Vec<(MessageKind, u32, String)> {
    let mut v = Vec::new();
    for kind in MessageKind::ALL {
        let spec = message_spec(kind);
        if kind.per_corner() {
            for c in Corner::ALL {
                let id = kind.base_id() + c.index() as u32;
                v.push((kind, id, format!("{}{}", spec.name, c.index())));
            }
        } else {
            v.push((kind, kind.base_id(), spec.name.to_owned()));
        }
    }
    v
}

#[test]
fn nodes_are_declared() {
    let dbc = load();
    assert_eq!(dbc.nodes, ["HPSD", "SENSOR_ECU", "VALVE_DRIVER", "VEHICLE"]);
}

#[test]
fn every_code_message_matches_the_dbc() {
    let dbc = load();
    let mut problems = Vec::new();
    for (kind, id, name) in code_messages() {
        let spec = message_spec(kind);
        let Some(m) = dbc.message_by_id(id) else {
            problems.push(format!("{name} ({id:#x}) missing from DBC"));
            continue;
        };
        if m.name != name {
            problems.push(format!("{id:#x}: DBC name {} != code {name}", m.name));
        }
        if m.extended {
            problems.push(format!("{name}: extended id in DBC"));
        }
        let dbc_format = if m.fd {
            FrameFormat::Fd
        } else {
            FrameFormat::Classic
        };
        if dbc_format != spec.format {
            problems.push(format!("{name}: DBC {dbc_format} != code {}", spec.format));
        }
        if m.dlc != spec.dlc {
            problems.push(format!("{name}: DLC {} != code {}", m.dlc, spec.dlc));
        }
        if m.sender != spec.sender {
            problems.push(format!(
                "{name}: sender {} != code {}",
                m.sender, spec.sender
            ));
        }
        if m.cycle_time_ms != Some(spec.cycle_time_ms) {
            problems.push(format!(
                "{name}: cycle time {:?} != code {}",
                m.cycle_time_ms, spec.cycle_time_ms
            ));
        }
        for s in spec.signals {
            let Some(d) = m.signal(s.name) else {
                problems.push(format!("{name}.{}: in code, not in DBC", s.name));
                continue;
            };
            let mut diff = |what: &str, dbc: String, code: String| {
                if dbc != code {
                    problems.push(format!(
                        "{name}.{}: {what} DBC {dbc} != code {code}",
                        s.name
                    ));
                }
            };
            diff(
                "start bit",
                d.start_bit.to_string(),
                s.start_bit.to_string(),
            );
            diff("length", d.length.to_string(), s.length.to_string());
            diff(
                "byte order",
                format!("{:?}", d.byte_order),
                format!("{:?}", ByteOrder::LittleEndian),
            );
            diff("signed", d.signed.to_string(), s.signed.to_string());
            if !close(d.factor, s.factor) {
                problems.push(format!(
                    "{name}.{}: factor DBC {} != code {}",
                    s.name, d.factor, s.factor
                ));
            }
            if !close(d.offset, s.offset) {
                problems.push(format!(
                    "{name}.{}: offset DBC {} != code {}",
                    s.name, d.offset, s.offset
                ));
            }
        }
        for d in &m.signals {
            if !spec.signals.iter().any(|s| s.name == d.name) {
                problems.push(format!("{name}.{}: in DBC, not in code", d.name));
            }
        }
    }
    assert!(
        problems.is_empty(),
        "DBC and code differ:\n{}",
        problems.join("\n")
    );
}

#[test]
fn dbc_has_no_message_the_code_lacks() {
    let dbc = load();
    for m in &dbc.messages {
        assert!(
            identify(m.id).is_some(),
            "DBC message {} ({:#x}) unknown to the code",
            m.name,
            m.id
        );
    }
    assert_eq!(dbc.messages.len(), code_messages().len());
}

/// (message, signal, expected VAL_ entries).
type ValueTable = (&'static str, &'static str, &'static [(i64, &'static str)]);

#[test]
fn enums_have_value_tables() {
    let dbc = load();
    let mode: &[(i64, &str)] = &[(0, "Neutral"), (1, "Active")];
    let want: [ValueTable; 8] = [
        ("ValveCommand0", "Mode", mode),
        ("ValveCommands", "Mode0", mode),
        ("ValveCommands", "Mode1", mode),
        ("ValveCommands", "Mode2", mode),
        ("ValveCommands", "Mode3", mode),
        (
            "FullCarStatus",
            "State",
            &[(0, "Init"), (1, "Active"), (2, "FailSafe"), (3, "Stopping")],
        ),
        (
            "ControllerStatus",
            "State",
            &[(0, "Init"), (1, "Active"), (2, "FailSafe"), (3, "Stopping")],
        ),
        (
            "RideRequest",
            "RideMode",
            &[(0, "Default"), (1, "Levelling"), (2, "Comfort")],
        ),
    ];
    for (msg, sig, values) in want {
        let s = dbc.message(msg).and_then(|m| m.signal(sig)).expect(sig);
        let got: Vec<(i64, &str)> = s.values.iter().map(|(v, t)| (*v, t.as_str())).collect();
        assert_eq!(got, values, "{msg}.{sig}");
    }
}

#[test]
fn the_fd_messages_are_the_full_cars_and_only_they_are_fd() {
    let dbc = load();
    let fd: Vec<&str> = dbc
        .messages
        .iter()
        .filter(|m| m.fd)
        .map(|m| m.name.as_str())
        .collect();
    assert_eq!(
        fd,
        [
            "FdSensors",
            "ValveCommands",
            "VehicleDynamics",
            "FullCarStatus"
        ]
    );
    let lens: Vec<u8> = dbc
        .messages
        .iter()
        .filter(|m| m.fd)
        .map(|m| m.dlc)
        .collect();
    assert_eq!(lens, [48, 12, 12, 12]);
    for m in dbc.messages.iter().filter(|m| !m.fd) {
        assert_eq!(m.dlc, 8, "{}", m.name);
    }
    // The E2E signals sit at the end of every frame, whatever its length.
    for m in &dbc.messages {
        let n = u16::from(m.dlc);
        let counter = m.signal("Counter").expect("Counter");
        let crc = m.signal("Crc").expect("Crc");
        assert_eq!(
            (counter.start_bit, counter.length),
            (8 * (n - 2) + 4, 4),
            "{}",
            m.name
        );
        assert_eq!((crc.start_bit, crc.length), (8 * (n - 1), 8), "{}", m.name);
    }
}

#[test]
fn every_message_and_signal_is_commented() {
    let dbc = load();
    for m in &dbc.messages {
        assert!(m.comment.is_some(), "{} has no CM_", m.name);
        for s in &m.signals {
            assert!(s.comment.is_some(), "{}.{} has no CM_", m.name, s.name);
        }
    }
}
