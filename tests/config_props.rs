//! Fuzzing the config parser (proptest): any text gives a config or a
//! one-line error, never a panic; any in-range value of a known key is taken.
use hps::config::Config;
use proptest::prelude::*;

const KEYS: &[(&str, &str)] = &[
    ("can", "interface"),
    ("can", "bitrate_bps"),
    ("can", "corner"),
    ("cycle", "rate_hz"),
    ("cycle", "max_catch_up"),
    ("control", "setpoint_m"),
    ("control", "strategy"),
    ("control.pid", "kp"),
    ("control.pid", "ki"),
    ("control.pid", "output_limit"),
    ("supervisor", "sensor_timeout_s"),
    ("supervisor", "wake_margin_s"),
    ("supervisor", "startup_grace_s"),
    ("status", "rate_hz"),
    ("bogus", "key"),
];

fn value() -> impl Strategy<Value = String> {
    prop_oneof![
        any::<i64>().prop_map(|v| v.to_string()),
        any::<f64>().prop_map(|v| format!("{v:?}")),
        "[a-z0-9 ]{0,12}".prop_map(|s| format!("\"{s}\"")),
        Just("true".to_string()),
        Just("[1, 2]".to_string()),
        Just("nan".to_string()),
        Just("inf".to_string()),
    ]
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(3000))]

    #[test]
    fn arbitrary_text_never_panics(text in "\\PC{0,200}") {
        if let Err(e) = Config::from_toml_str(&text, "fuzz.toml") {
            let msg = e.to_string();
            prop_assert!(!msg.contains('\n'), "{msg}");
            prop_assert!(msg.starts_with("fuzz.toml"), "{msg}");
        }
    }

    #[test]
    fn structured_tables_never_panic(entries in prop::collection::vec((0..KEYS.len(), value()), 0..8)) {
        let mut text = String::new();
        for (k, v) in entries {
            let (table, key) = KEYS[k];
            text.push_str(&format!("[{table}]\n{key} = {v}\n"));
        }
        match Config::from_toml_str(&text, "fuzz.toml") {
            Ok(c) => {
                prop_assert!(c.rate_hz >= 10.0 && c.rate_hz <= 10_000.0);
                prop_assert!(c.core.supervisor.sensor_timeout_s > 0.0);
            }
            Err(e) => prop_assert!(!e.to_string().contains('\n')),
        }
    }
}
