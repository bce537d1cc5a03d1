//! `hps-tune design`: the LQG gains file hpsd's `strategy = "lqg"` loads,
//! designed from the plant file (see `hps_hil::lqg`).
//!
//! ```text
//! hps-tune design --out config/lqg-quarter.toml [--plant config/plant.toml]
//!     [--config config/hpsd.toml] [--options FILE] [--set NAME=VALUE]...
//!     [--from-result RESULT.json [--candidate I]] [--pressure-every N]
//!     [--schedule FILE] [--reflex-spool S [--reflex-liftoff-share F]
//!     [--reflex-max-rms R] [--reflex-overload-share X --reflex-overload-spool U
//!     [--reflex-overload-max-rms R]] [--reflex-rebound-stop M --reflex-rebound-spool U]
//!     [--reflex-peak-accel A --reflex-peak-spool U]]
//! ```
//! The control period is the config's (`cycle.rate_hz`), the pressure
//! schedule the plant's (`[bench] pressure_every`, or `--pressure-every`:
//! 1 for the full car, whose CAN FD sensor frame carries the pressures
//! every period); the design options come from `--options` (a TOML table
//! of `hps_hil::lqg::DesignOptions`, unknown keys refused), then the
//! weights of a tuner result's chosen (or `--candidate`) design of the
//! `lqg` family, then each `--set`. The file's `[design]` table records
//! every option and the linear model's predicted figures, so a file says how
//! it was made. `--schedule` adds the regulators of a gain schedule on the
//! road's roughness (`hps_hil::lqg::ScheduleOptions`: a TOML file with
//! `attack_s`, `release_s`, `nominal_wheel_accel_rms_m_s2` and one
//! `[[point]]` per further regulator, its `wheel_accel_rms_m_s2` and the
//! regulator weights it changes), written to the file's `[schedule]`.
//! `--reflex-spool S` adds the lift-off reflex (`[reflex]`, the plant's
//! masses; `--reflex-liftoff-share`, `--reflex-max-rms`; the overload floor
//! `--reflex-overload-share`, `--reflex-overload-spool` and its own gate
//! `--reflex-overload-max-rms`, `inf` for every road; the rebound-stop
//! guard `--reflex-rebound-stop`, `--reflex-rebound-spool`; the peak guard
//! `--reflex-peak-accel`, `--reflex-peak-spool`).
use anyhow::{bail, Context, Result};
use clap::Args;
use hps::config::Config;
use hps_hil::lqg::{self, DesignOptions};
use hps_hil::model::params::PlantParams;
use std::path::PathBuf;

/// `hps-tune design` arguments.
#[derive(Args, Debug)]
pub struct DesignArgs {
    /// Where to write the gains file.
    #[arg(long)]
    out: PathBuf,
    /// Plant parameters the design is for.
    #[arg(long, default_value = "config/plant.toml")]
    plant: PathBuf,
    /// hpsd configuration (its control period).
    #[arg(long, default_value = "config/hpsd.toml")]
    config: PathBuf,
    /// Design options (TOML: rho_wk, rho_dtl, rho_stroke, rho_integral,
    /// r_spool, road_gd0_m3, speed_m_s, ...).
    #[arg(long)]
    options: Option<PathBuf>,
    /// One design option, NAME=VALUE (applied last; repeatable); with
    /// --schedule also `schedule.attack_s`, `schedule.point0.rho_dtl`, ...
    #[arg(long = "set", value_name = "NAME=VALUE")]
    sets: Vec<String>,
    /// A tuner result (hps-tune run/merge of an `lqg` plan): its chosen
    /// design's weights.
    #[arg(long)]
    from_result: Option<PathBuf>,
    /// With --from-result: this candidate instead of the chosen one.
    #[arg(long, requires = "from_result")]
    candidate: Option<usize>,
    /// Pressure frame every N control periods (default: the plant's
    /// `[bench] pressure_every`).
    #[arg(long)]
    pressure_every: Option<usize>,
    /// A gain schedule on the road's roughness (TOML: attack_s, release_s,
    /// nominal_wheel_accel_rms_m_s2, `[[point]]` wheel_accel_rms_m_s2 and
    /// the regulator weights it changes).
    #[arg(long)]
    schedule: Option<PathBuf>,
    /// Add the lift-off reflex: the spool requested while the tyre is off
    /// the road (−1 to 1), the file's `[reflex]`.
    #[arg(long, allow_negative_numbers = true, value_name = "SPOOL")]
    reflex_spool: Option<f64>,
    /// With --reflex-spool: the share of the static tyre load below which
    /// the tyre is off the road.
    #[arg(long, default_value_t = lqg::DEFAULT_LIFTOFF_LOAD_SHARE, requires = "reflex_spool")]
    reflex_liftoff_share: f64,
    /// With --reflex-spool: the roughness envelope (wheel-acceleration rms,
    /// m/s²) at and above which the reflex is off (default: always on).
    #[arg(long, requires = "reflex_spool", value_name = "M_S2")]
    reflex_max_rms: Option<f64>,
    /// With --reflex-spool: the overload floor's share of the static tyre
    /// load (above 1), above which the command is at least
    /// --reflex-overload-spool (default: no floor).
    #[arg(long, requires_all = ["reflex_spool", "reflex_overload_spool"], value_name = "SHARE")]
    reflex_overload_share: Option<f64>,
    /// With --reflex-overload-share: the overload floor's lowest command
    /// (−1 to 1).
    #[arg(
        long,
        allow_negative_numbers = true,
        requires = "reflex_overload_share",
        value_name = "SPOOL"
    )]
    reflex_overload_spool: Option<f64>,
    /// With --reflex-overload-share: the roughness envelope at and above
    /// which the overload floor is off (`inf`: on every road; default:
    /// --reflex-max-rms).
    #[arg(long, requires = "reflex_overload_share", value_name = "M_S2")]
    reflex_overload_max_rms: Option<f64>,
    /// With --reflex-spool: the rebound-stop guard's stroke above the
    /// setpoint (m), beyond which, while the strut extends, the command is
    /// at most --reflex-rebound-spool (default: no guard).
    #[arg(long, requires_all = ["reflex_spool", "reflex_rebound_spool"], value_name = "M")]
    reflex_rebound_stop: Option<f64>,
    /// With --reflex-rebound-stop: its highest command (−1 to 1).
    #[arg(
        long,
        allow_negative_numbers = true,
        requires = "reflex_rebound_stop",
        value_name = "SPOOL"
    )]
    reflex_rebound_spool: Option<f64>,
    /// With --reflex-spool: the peak guard's body acceleration (m/s²),
    /// beyond which the command is at least --reflex-peak-spool against it
    /// (default: no guard).
    #[arg(long, requires_all = ["reflex_spool", "reflex_peak_spool"], value_name = "M_S2")]
    reflex_peak_accel: Option<f64>,
    /// With --reflex-peak-accel: its least command against the
    /// acceleration (0 to 1).
    #[arg(long, requires = "reflex_peak_accel", value_name = "SPOOL")]
    reflex_peak_spool: Option<f64>,
}

/// Parse `--options`, a result's weights and `--set`s over the defaults;
/// also returns the result candidate's reflex settings (`reflex.…`), if any.
pub fn options(
    options: Option<&PathBuf>,
    result: Option<(&PathBuf, Option<usize>)>,
    sets: &[String],
    mut schedule: Option<&mut lqg::ScheduleOptions>,
) -> Result<(DesignOptions, std::collections::BTreeMap<String, f64>)> {
    let mut reflex = std::collections::BTreeMap::new();
    let mut o = match options {
        Some(path) => {
            let text = std::fs::read_to_string(path)
                .with_context(|| format!("reading design options {}", path.display()))?;
            toml::from_str::<DesignOptions>(&text)
                .with_context(|| format!("{}: design options", path.display()))?
        }
        None => DesignOptions::default(),
    };
    if let Some((path, candidate)) = result {
        let r = hps_hil::tune::result::read_result(path)?;
        if r.plan.family != "lqg" {
            bail!(
                "{}: a result of the `{}` family, not of `lqg`",
                path.display(),
                r.plan.family
            );
        }
        let i = match candidate.or(r.chosen) {
            Some(i) => i,
            None => bail!(
                "{}: no candidate was chosen ({}); name one with --candidate",
                path.display(),
                r.rule
            ),
        };
        let c = r.candidates.get(i).with_context(|| {
            format!(
                "{}: no candidate {i} (it has {})",
                path.display(),
                r.candidates.len()
            )
        })?;
        for (name, &v) in &c.weights {
            if name.starts_with("reflex.") {
                reflex.insert(name.clone(), v);
                continue;
            }
            match (name.strip_prefix("schedule."), schedule.as_deref_mut()) {
                (Some(rest), Some(s)) => s.set(rest, v),
                (Some(_), None) => bail!(
                    "{}: candidate {i} sets {name}: its plan has a gain schedule, give the plan's schedule file with --schedule",
                    path.display()
                ),
                (None, _) => o.set(name, v),
            }
            .with_context(|| format!("{}: candidate {i}", path.display()))?;
        }
    }
    for s in sets {
        let Some((name, value)) = s.split_once('=') else {
            bail!("--set {s:?}: expected NAME=VALUE");
        };
        let v: f64 = value
            .trim()
            .parse()
            .with_context(|| format!("--set {s:?}: {value:?} is not a number"))?;
        let name = name.trim();
        match (name.strip_prefix("schedule."), schedule.as_deref_mut()) {
            (Some(rest), Some(sc)) => sc.set(rest, v),
            (Some(_), None) => bail!("--set {s:?}: a schedule's number needs --schedule FILE"),
            (None, _) => o.set(name, v),
        }
        .with_context(|| format!("--set {s:?}"))?;
    }
    Ok((o, reflex))
}

/// Run `hps-tune design`.
pub fn run(a: &DesignArgs) -> Result<()> {
    let p = PlantParams::load(&a.plant)?;
    let cfg = Config::load(&a.config)?;
    let mut schedule = match &a.schedule {
        Some(path) => {
            let text = std::fs::read_to_string(path)
                .with_context(|| format!("reading the schedule {}", path.display()))?;
            Some(lqg::ScheduleOptions::from_toml_str(
                &text,
                &path.display().to_string(),
            )?)
        }
        None => None,
    };
    let (o, result_reflex) = options(
        a.options.as_ref(),
        a.from_result.as_ref().map(|r| (r, a.candidate)),
        &a.sets,
        schedule.as_mut(),
    )?;
    let pressure_every = a.pressure_every.unwrap_or(p.bench.pressure_every as usize);
    let mut d = lqg::design_scheduled(&p, &o, schedule.as_ref(), cfg.core.period_s, pressure_every)
        .with_context(|| format!("designing for {}", a.plant.display()))?;
    let mut reflex_args = String::new();
    // --reflex-spool, else a tuner candidate's reflex.
    let reflex = match a.reflex_spool {
        Some(spool) => {
            use hps::control::lqg::Reflex;
            let (overload_load_share, overload_spool_min) =
                Reflex::overload_floor(a.reflex_overload_share, a.reflex_overload_spool)
                    .map_err(anyhow::Error::msg)?;
            let (rebound_stop_stroke_m, rebound_stop_spool_max) =
                Reflex::rebound_stop(a.reflex_rebound_stop, a.reflex_rebound_spool)
                    .map_err(anyhow::Error::msg)?;
            let (peak_body_accel_m_s2, peak_spool) =
                Reflex::peak_guard(a.reflex_peak_accel, a.reflex_peak_spool)
                    .map_err(anyhow::Error::msg)?;
            let max_wheel_accel_rms_m_s2 = a.reflex_max_rms.unwrap_or(f64::INFINITY);
            Some(lqg::ReflexOptions {
                liftoff_load_share: a.reflex_liftoff_share,
                spool,
                max_wheel_accel_rms_m_s2,
                overload_load_share,
                overload_spool_min,
                overload_max_wheel_accel_rms_m_s2: a
                    .reflex_overload_max_rms
                    .unwrap_or(max_wheel_accel_rms_m_s2),
                rebound_stop_stroke_m,
                rebound_stop_spool_max,
                peak_body_accel_m_s2,
                peak_spool,
            })
        }
        None => {
            if let Some(k) = result_reflex
                .keys()
                .find(|k| !lqg::REFLEX_WEIGHTS.contains(&k.as_str()))
            {
                bail!("the candidate has a reflex setting {k} this hps-tune does not know");
            }
            lqg::ReflexOptions::from_weights(&result_reflex)
                .map_err(|e| anyhow::anyhow!("the candidate's reflex: {e}"))?
        }
    };
    if let Some(ro) = reflex {
        d.gains.reflex = Some(lqg::reflex(&p, &ro).context("--reflex-spool")?);
        let max = ro.max_wheel_accel_rms_m_s2;
        // `=`: a negative number in exponent form is no flag's value to
        // the parser otherwise.
        reflex_args = format!(
            " --reflex-spool={:e} --reflex-liftoff-share={:e}",
            ro.spool, ro.liftoff_load_share
        );
        if max.is_finite() {
            reflex_args += &format!(" --reflex-max-rms={max:e}");
        }
        // Each limit with its command, where the limit is on (finite).
        for (limit_flag, limit, spool_flag, spool) in [
            (
                "overload-share",
                ro.overload_load_share,
                "overload-spool",
                ro.overload_spool_min,
            ),
            (
                "rebound-stop",
                ro.rebound_stop_stroke_m,
                "rebound-spool",
                ro.rebound_stop_spool_max,
            ),
            (
                "peak-accel",
                ro.peak_body_accel_m_s2,
                "peak-spool",
                ro.peak_spool,
            ),
        ] {
            if limit.is_finite() {
                reflex_args +=
                    &format!(" --reflex-{limit_flag}={limit:e} --reflex-{spool_flag}={spool:e}");
            }
        }
        // The floor's gate, with the floor, where it is not the reflex's.
        let gate = ro.overload_max_wheel_accel_rms_m_s2;
        if ro.overload_load_share.is_finite() && gate != max {
            reflex_args += &format!(" --reflex-overload-max-rms={gate:e}");
        }
    }
    let header = format!(
        "LQG gains for hpsd (strategy = \"lqg\"), written by hps-tune design.\n\
         Plant: {}; control period {} s; pressure frame every {} periods.\n\
         The [design] table holds the options and the linear model's predictions.\n\
         Regenerate: hps-tune design --plant {} --config {} --pressure-every {} --out {}{}",
        a.plant.display(),
        cfg.core.period_s,
        pressure_every,
        a.plant.display(),
        a.config.display(),
        pressure_every,
        a.out.display(),
        o.entries()
            .iter()
            .map(|(k, v)| format!(" --set {k}={v:e}"))
            .collect::<String>()
            + &a.schedule
                .as_ref()
                .map(|s| format!(" --schedule {}", s.display()))
                .unwrap_or_default()
            + &reflex_args,
    );
    let text = lqg::to_toml(&d.gains, &header);
    // hpsd's checks on what is written (the reflex is added after the
    // design's own round trip).
    hps::control::lqg::LqgGains::from_toml_str(&text, &a.out.display().to_string())
        .context("the gains file hpsd would refuse")?;
    if let Some(dir) = a.out.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    }
    std::fs::write(&a.out, text).with_context(|| format!("writing {}", a.out.display()))?;
    let pr = &d.predicted;
    println!(
        "wrote {} (predicted on the design road: Wk {:.4} m/s², DTL {:.4}, stroke rms {:.1} mm, spool rms {:.3}; k_integral {:.4})",
        a.out.display(),
        pr.wk_rms_m_s2,
        pr.dtl_rms,
        pr.stroke_rms_m * 1e3,
        pr.spool_rms,
        d.gains.k_integral
    );
    Ok(())
}
