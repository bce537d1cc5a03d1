//! Ensembles of random roads: one quarter-car ISO 8608 scenario driven over
//! many road realisations (seeds), each variant judged against the passive
//! car over the ensemble (`hps-sim roads`).
//!
//! One seed of a random road is one sample of it: a peak, or a lift-off time,
//! on one seed is noise. [`SeedSet`] is the seeds (`"2-25"`, `"2,5,9"`,
//! `"2-5,14-25"`), [`with_seed`] the scenario on one of them, [`run`] every
//! (seed, variant) pair with [`crate::sim::run`] in parallel (rayon, on the
//! current pool), and [`summarise`] the ensemble against
//! [`Variant::Passive`]: per variant and metric the mean over the seeds, the
//! mean of the per-seed ratios to passive, the worst per-seed ratio and its
//! seed, and how many seeds are above [`WORSE_RATIO`]; lift-off, a rare
//! event (passive is often 0 on a seed), as totals over the seeds and the
//! ratio of the totals.
//!
//! Pure: reads no file and writes none.
use crate::metrics::RideMetrics;
use crate::model::params::PlantParams;
use crate::road::{RoadError, RoadSpec};
use crate::scenario::{Car, Scenario, Variant};
use crate::sim::{self, SimError};
use hps::config::Config;
use rayon::prelude::*;
use serde::Serialize;
use std::collections::BTreeSet;
use std::str::FromStr;

/// The most seeds a [`SeedSet`] may hold.
pub const MAX_SEEDS: usize = 100_000;

/// A per-seed ratio to passive above this counts as a seed where the
/// variant is worse ([`MetricSummary::seeds_above`]).
pub const WORSE_RATIO: f64 = 1.1;

/// Why seeds could not be parsed or an ensemble could not run.
#[derive(Debug, thiserror::Error)]
pub enum RoadsError {
    /// The spec has no seed at all.
    #[error("no seeds given: write seeds N or ranges A-B, comma-separated (e.g. 2-25 or 2,5,9)")]
    Empty,
    /// An item is neither a seed nor a range of seeds.
    #[error("seed item `{item}` is not a seed N or a range A-B of seeds (integers ≥ 0)")]
    NotANumber {
        /// The item as written.
        item: String,
    },
    /// A range `A-B` with A > B.
    #[error("seed range `{item}` is reversed: {from} > {to} (write it {to}-{from})")]
    Reversed {
        /// The item as written.
        item: String,
        /// Its start.
        from: u64,
        /// Its end.
        to: u64,
    },
    /// A seed given twice (two items, or two ranges that overlap).
    #[error("seed {seed} is given twice (again in `{item}`)")]
    Duplicate {
        /// The seed.
        seed: u64,
        /// The item that gives it the second time.
        item: String,
    },
    /// More than [`MAX_SEEDS`] seeds.
    #[error("{count} seeds (up to item `{item}`), at most {MAX_SEEDS} allowed")]
    TooMany {
        /// How many the spec gives, as far as it was read.
        count: u128,
        /// The item that went past the limit.
        item: String,
    },
    /// A full-car scenario.
    #[error(
        "scenario `{name}` drives the full car (car = \"full\"): only quarter-car scenarios are supported (the full car's metrics are another type)"
    )]
    FullCar {
        /// The scenario's name.
        name: String,
    },
    /// A road that is not a quarter car's ISO 8608 road.
    #[error(
        "the road of scenario `{name}` is `{kind}`, not `iso8608`: seeds are realisations of an ISO 8608 random road"
    )]
    NotIso8608 {
        /// The scenario's name.
        name: String,
        /// The road's kind.
        kind: &'static str,
    },
    /// The variants lack passive, the reference of the ratios.
    #[error("variant passive must be among the variants: the ratios are against it")]
    NoPassive,
    /// A variant the quarter car cannot run.
    #[error("variant `{}` does not run on the quarter car", .0.name())]
    Unfit(Variant),
    /// A variant given twice.
    #[error("variant `{}` is given twice", .0.name())]
    RepeatedVariant(Variant),
    /// The road of a seed could not be built.
    #[error("the road of seed {seed}")]
    Road {
        /// The seed.
        seed: u64,
        /// Why.
        #[source]
        source: RoadError,
    },
    /// A run could not start.
    #[error("seed {seed}, variant {}", .variant.name())]
    Sim {
        /// The seed.
        seed: u64,
        /// The variant.
        variant: Variant,
        /// Why.
        #[source]
        source: SimError,
    },
}

/// Seeds of a random road, distinct, in ascending order; at least one, at
/// most [`MAX_SEEDS`]. Parsed from comma-separated items, each a seed `N`
/// or an inclusive range `A-B` (A ≤ B): `"2-5,14-25"`. Displayed in the same
/// form, consecutive seeds as ranges.
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
#[serde(transparent)]
pub struct SeedSet(Vec<u64>);

impl SeedSet {
    /// The seeds, ascending.
    pub fn seeds(&self) -> &[u64] {
        &self.0
    }

    /// How many seeds.
    pub fn len(&self) -> usize {
        self.0.len()
    }

    /// Never true (a set holds at least one seed); for clippy's sake.
    pub fn is_empty(&self) -> bool {
        self.0.is_empty()
    }
}

impl FromStr for SeedSet {
    type Err = RoadsError;

    fn from_str(spec: &str) -> Result<Self, RoadsError> {
        if spec.trim().is_empty() {
            return Err(RoadsError::Empty);
        }
        let number = |s: &str, item: &str| {
            let s = s.trim();
            if s.is_empty() || !s.bytes().all(|b| b.is_ascii_digit()) {
                return Err(RoadsError::NotANumber { item: item.into() });
            }
            s.parse::<u64>()
                .map_err(|_| RoadsError::NotANumber { item: item.into() })
        };
        let mut seeds = BTreeSet::new();
        let mut count: u128 = 0;
        for raw in spec.split(',') {
            let item = raw.trim();
            let (from, to) = match item.split_once('-') {
                Some((a, b)) => (number(a, item)?, number(b, item)?),
                None => {
                    let n = number(item, item)?;
                    (n, n)
                }
            };
            if from > to {
                return Err(RoadsError::Reversed {
                    item: item.into(),
                    from,
                    to,
                });
            }
            count += u128::from(to - from) + 1;
            if count > MAX_SEEDS as u128 {
                return Err(RoadsError::TooMany {
                    count,
                    item: item.into(),
                });
            }
            for seed in from..=to {
                if !seeds.insert(seed) {
                    return Err(RoadsError::Duplicate {
                        seed,
                        item: item.into(),
                    });
                }
            }
        }
        Ok(SeedSet(seeds.into_iter().collect()))
    }
}

impl std::fmt::Display for SeedSet {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let mut rest = self.0.as_slice();
        let mut first = true;
        while let Some(&from) = rest.first() {
            let run = rest
                .iter()
                .enumerate()
                .take_while(|&(i, &s)| s - from == i as u64)
                .count();
            let to = rest[run - 1];
            if !first {
                f.write_str(",")?;
            }
            first = false;
            if to == from {
                write!(f, "{from}")?;
            } else {
                write!(f, "{from}-{to}")?;
            }
            rest = &rest[run..];
        }
        Ok(())
    }
}

/// Whether `scenario` can be run on other seeds: a quarter-car scenario on
/// an ISO 8608 road.
pub fn check(scenario: &Scenario) -> Result<(), RoadsError> {
    if scenario.car == Car::Full {
        return Err(RoadsError::FullCar {
            name: scenario.name.clone(),
        });
    }
    match scenario.road {
        RoadSpec::Iso8608 { .. } => Ok(()),
        _ => Err(RoadsError::NotIso8608 {
            name: scenario.name.clone(),
            kind: scenario.road.kind(),
        }),
    }
}

/// A copy of `scenario` with its road's seed replaced by `seed`; an error if
/// the scenario is not a quarter-car one on an ISO 8608 road ([`check`]).
pub fn with_seed(scenario: &Scenario, seed: u64) -> Result<Scenario, RoadsError> {
    check(scenario)?;
    let mut s = scenario.clone();
    if let RoadSpec::Iso8608 { seed: own, .. } = &mut s.road {
        *own = seed;
    }
    Ok(s)
}

/// The runs on one seed: each variant's metrics, in the order given to [`run`].
#[derive(Debug, Clone, PartialEq)]
pub struct SeedRun {
    /// The road's seed.
    pub seed: u64,
    /// Each variant with its run's metrics.
    pub runs: Vec<(Variant, RideMetrics)>,
}

impl SeedRun {
    /// The metrics of `variant` on this seed.
    pub fn metrics(&self, variant: Variant) -> Option<&RideMetrics> {
        self.runs
            .iter()
            .find(|(v, _)| *v == variant)
            .map(|(_, m)| m)
    }
}

/// Run every variant of `scenario` on every seed, with the plant `params`
/// and the controller `cfg`: in parallel over the seeds and, on each, over
/// the variants (rayon, on the current pool); the result in seed order.
/// `variants` must hold passive, once, and only variants of the quarter car.
pub fn run(
    scenario: &Scenario,
    seeds: &SeedSet,
    params: &PlantParams,
    cfg: &Config,
    variants: &[Variant],
) -> Result<Vec<SeedRun>, RoadsError> {
    check(scenario)?;
    if !variants.contains(&Variant::Passive) {
        return Err(RoadsError::NoPassive);
    }
    if let Some(&v) = variants.iter().find(|v| !v.fits(Car::Quarter)) {
        return Err(RoadsError::Unfit(v));
    }
    if let Some((_, &v)) = variants
        .iter()
        .enumerate()
        .find(|&(i, v)| variants[..i].contains(v))
    {
        return Err(RoadsError::RepeatedVariant(v));
    }
    seeds
        .seeds()
        .par_iter()
        .map(|&seed| {
            let s = with_seed(scenario, seed)?;
            let road = s
                .road(params.tyre.radius_m)
                .map_err(|source| RoadsError::Road { seed, source })?;
            let runs = variants
                .par_iter()
                .map(|&variant| {
                    sim::run(&s, &road, params, cfg, variant)
                        .map(|r| (variant, r.metrics))
                        .map_err(|source| RoadsError::Sim {
                            seed,
                            variant,
                            source,
                        })
                })
                .collect::<Result<Vec<_>, RoadsError>>()?;
            Ok(SeedRun { seed, runs })
        })
        .collect()
}

/// A metric the ensemble compares with passive seed by seed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Metric {
    /// [`RideMetrics::wk_rms_m_s2`].
    WkRmsMS2,
    /// [`RideMetrics::peak_body_accel_m_s2`].
    PeakBodyAccelMS2,
    /// [`RideMetrics::vdv_m_s175`].
    VdvMS175,
    /// [`RideMetrics::dtl_rms`].
    DtlRms,
    /// [`RideMetrics::stroke_peak_m`].
    StrokePeakM,
    /// [`RideMetrics::peak_body_disp_m`].
    PeakBodyDispM,
}

/// The metrics compared seed by seed, in the order of reports.
pub const METRICS: [Metric; 6] = [
    Metric::WkRmsMS2,
    Metric::PeakBodyAccelMS2,
    Metric::VdvMS175,
    Metric::DtlRms,
    Metric::StrokePeakM,
    Metric::PeakBodyDispM,
];

impl Metric {
    /// The field's name in [`RideMetrics`] (and in reports).
    pub fn name(self) -> &'static str {
        match self {
            Metric::WkRmsMS2 => "wk_rms_m_s2",
            Metric::PeakBodyAccelMS2 => "peak_body_accel_m_s2",
            Metric::VdvMS175 => "vdv_m_s175",
            Metric::DtlRms => "dtl_rms",
            Metric::StrokePeakM => "stroke_peak_m",
            Metric::PeakBodyDispM => "peak_body_disp_m",
        }
    }

    /// Its value in `m`.
    pub fn of(self, m: &RideMetrics) -> f64 {
        match self {
            Metric::WkRmsMS2 => m.wk_rms_m_s2,
            Metric::PeakBodyAccelMS2 => m.peak_body_accel_m_s2,
            Metric::VdvMS175 => m.vdv_m_s175,
            Metric::DtlRms => m.dtl_rms,
            Metric::StrokePeakM => m.stroke_peak_m,
            Metric::PeakBodyDispM => m.peak_body_disp_m,
        }
    }
}

/// `v` against passive's `base`: `v / base`; where passive is 0, 1 if `v`
/// is 0 too and infinite otherwise.
pub fn ratio(v: f64, base: f64) -> f64 {
    if base != 0.0 {
        v / base
    } else if v == 0.0 {
        1.0
    } else {
        f64::INFINITY
    }
}

/// One metric of one variant over the seeds.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct MetricSummary {
    /// The metric.
    pub metric: Metric,
    /// Mean of the metric over the seeds.
    pub mean: f64,
    /// Mean over the seeds of the per-seed ratio to passive ([`ratio`]).
    pub mean_ratio: f64,
    /// Largest per-seed ratio to passive.
    pub worst_ratio: f64,
    /// The seed of the largest ratio (the first, on a tie).
    pub worst_seed: u64,
    /// Seeds where the ratio is above [`WORSE_RATIO`].
    pub seeds_above: usize,
}

/// Lift-off of one variant over the seeds: a rare event, summed.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct LiftoffSummary {
    /// Lift-off time summed over the seeds, s.
    pub total_s: f64,
    /// `total_s` over passive's total; None where passive's total is 0.
    pub ratio_of_totals: Option<f64>,
    /// Seeds with any lift-off.
    pub seeds_with_liftoff: usize,
}

/// One variant over the seeds.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct VariantSummary {
    /// The variant.
    pub variant: Variant,
    /// Each of [`METRICS`], in that order.
    pub metrics: Vec<MetricSummary>,
    /// Lift-off.
    pub liftoff: LiftoffSummary,
}

impl VariantSummary {
    /// The summary of `metric`.
    pub fn metric(&self, metric: Metric) -> &MetricSummary {
        self.metrics
            .iter()
            .find(|m| m.metric == metric)
            .expect("a summary holds every metric")
    }
}

/// The ensemble against passive.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Summary {
    /// How many seeds.
    pub seeds: usize,
    /// Each variant (passive too), in the order of the runs.
    pub variants: Vec<VariantSummary>,
}

/// Summarise `runs` against [`Variant::Passive`]; every variant of the
/// first seed, in its order.
///
/// # Panics
/// If a seed has no passive run or lacks a variant of the first seed
/// ([`run`]'s results always have them).
pub fn summarise(runs: &[SeedRun]) -> Summary {
    let n = runs.len();
    let passive: Vec<&RideMetrics> = runs
        .iter()
        .map(|r| {
            r.metrics(Variant::Passive)
                .unwrap_or_else(|| panic!("seed {} has no passive run", r.seed))
        })
        .collect();
    let passive_liftoff: f64 = passive.iter().map(|m| m.liftoff_s).sum();
    let variants = runs.first().map_or(&[][..], |r| &r.runs[..]);
    let variants = variants
        .iter()
        .map(|&(variant, _)| {
            let of: Vec<&RideMetrics> = runs
                .iter()
                .map(|r| {
                    r.metrics(variant)
                        .unwrap_or_else(|| panic!("seed {} has no {} run", r.seed, variant.name()))
                })
                .collect();
            let metrics = METRICS
                .iter()
                .map(|&metric| {
                    let mut s = MetricSummary {
                        metric,
                        mean: 0.0,
                        mean_ratio: 0.0,
                        worst_ratio: f64::NEG_INFINITY,
                        worst_seed: runs[0].seed,
                        seeds_above: 0,
                    };
                    for ((r, m), p) in runs.iter().zip(&of).zip(&passive) {
                        let q = ratio(metric.of(m), metric.of(p));
                        s.mean += metric.of(m) / n as f64;
                        s.mean_ratio += q / n as f64;
                        if q > s.worst_ratio {
                            s.worst_ratio = q;
                            s.worst_seed = r.seed;
                        }
                        s.seeds_above += usize::from(q > WORSE_RATIO);
                    }
                    s
                })
                .collect();
            let total_s: f64 = of.iter().map(|m| m.liftoff_s).sum();
            VariantSummary {
                variant,
                metrics,
                liftoff: LiftoffSummary {
                    total_s,
                    ratio_of_totals: (passive_liftoff > 0.0).then(|| total_s / passive_liftoff),
                    seeds_with_liftoff: of.iter().filter(|m| m.liftoff_s > 0.0).count(),
                },
            }
        })
        .collect();
    Summary { seeds: n, variants }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::path::Path;

    fn seeds(spec: &str) -> Result<Vec<u64>, RoadsError> {
        spec.parse::<SeedSet>().map(|s| s.seeds().to_vec())
    }

    #[test]
    fn seed_sets_parse_items_and_ranges_and_print_back_compact() {
        assert_eq!(seeds("2-25").unwrap(), (2..=25).collect::<Vec<_>>());
        assert_eq!(seeds("2,5,9").unwrap(), [2, 5, 9]);
        assert_eq!(
            seeds("2-5,14-25").unwrap(),
            (2..=5).chain(14..=25).collect::<Vec<_>>()
        );
        assert_eq!(seeds(" 9 , 2-3,0 ").unwrap(), [0, 2, 3, 9]);
        assert_eq!(seeds("7-7").unwrap(), [7]);
        let last = u64::MAX;
        assert_eq!(seeds(&format!("{last}")).unwrap(), [last]);
        let s: SeedSet = "14-25,2-5,7".parse().unwrap();
        assert_eq!(s.to_string(), "2-5,7,14-25");
        assert_eq!(s.len(), 17);
        assert_eq!(
            serde_json::to_string(&"3,1".parse::<SeedSet>().unwrap()).unwrap(),
            "[1,3]"
        );
    }

    #[test]
    fn bad_seed_specs_are_typed_errors_naming_the_item() {
        for spec in ["", "  "] {
            assert!(matches!(seeds(spec), Err(RoadsError::Empty)), "{spec:?}");
        }
        for (spec, item) in [
            ("x", "x"),
            ("2,x-5", "x-5"),
            ("2,,5", ""),
            ("2,", ""),
            ("-3", "-3"),
            ("2-", "2-"),
            ("1-2-3", "1-2-3"),
            ("+4", "+4"),
            ("2.5", "2.5"),
            ("18446744073709551616", "18446744073709551616"),
        ] {
            match seeds(spec) {
                Err(e @ RoadsError::NotANumber { .. }) => {
                    assert!(e.to_string().contains(&format!("`{item}`")), "{e}")
                }
                other => panic!("{spec:?}: {other:?}"),
            }
        }
        let e = seeds("1,5-3").unwrap_err();
        assert!(
            matches!(&e, RoadsError::Reversed { item, from: 5, to: 3 } if item == "5-3"),
            "{e:?}"
        );
        assert!(e.to_string().contains("`5-3`"), "{e}");
        let e = seeds("2-5,5").unwrap_err();
        assert!(
            matches!(&e, RoadsError::Duplicate { seed: 5, item } if item == "5"),
            "{e:?}"
        );
        let e = seeds("10-20,1-10").unwrap_err();
        assert!(matches!(e, RoadsError::Duplicate { seed: 10, .. }), "{e:?}");
        assert!(e.to_string().contains("`1-10`"), "{e}");
        assert_eq!(seeds("0-99999").unwrap().len(), MAX_SEEDS);
        let e = seeds("0-99999,100000").unwrap_err();
        assert!(
            matches!(&e, RoadsError::TooMany { count: 100_001, item } if item == "100000"),
            "{e:?}"
        );
        let e = seeds(&format!("0-{}", u64::MAX)).unwrap_err();
        assert!(matches!(e, RoadsError::TooMany { .. }), "{e:?}");
    }

    fn scenario(file: &str) -> Scenario {
        let path = Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("../config/scenarios")
            .join(file);
        Scenario::load(&path).unwrap()
    }

    #[test]
    fn with_seed_replaces_only_the_seed_of_an_iso8608_road() {
        let s = scenario("iso8608-d-10ms.toml");
        assert!(matches!(s.road, RoadSpec::Iso8608 { seed: 2, .. }));
        let t = with_seed(&s, 17).unwrap();
        let RoadSpec::Iso8608 { seed, class, .. } = &t.road else {
            panic!("{:?}", t.road);
        };
        assert_eq!((*seed, class.as_str()), (17, "D"));
        let mut back = t.clone();
        if let RoadSpec::Iso8608 { seed, .. } = &mut back.road {
            *seed = 2;
        }
        assert_eq!(back, s);
        assert_eq!(with_seed(&s, 2).unwrap(), s);
    }

    #[test]
    fn with_seed_refuses_other_roads_and_the_full_car() {
        let paper = scenario("paper.toml");
        let e = with_seed(&paper, 3).unwrap_err();
        assert!(
            matches!(e, RoadsError::NotIso8608 { kind: "paper", .. }),
            "{e:?}"
        );
        assert!(e.to_string().contains("`paper`"), "{e}");
        let mut flat = scenario("iso8608-d-10ms.toml");
        flat.road = RoadSpec::Flat;
        assert!(matches!(
            with_seed(&flat, 3),
            Err(RoadsError::NotIso8608 { kind: "flat", .. })
        ));
        let mut quarter_as_full = scenario("iso8608-d-10ms.toml");
        quarter_as_full.car = Car::Full;
        for full in [scenario("iso8608-c-20ms-two-track.toml"), quarter_as_full] {
            let e = with_seed(&full, 3).unwrap_err();
            assert!(matches!(e, RoadsError::FullCar { .. }), "{e:?}");
            assert!(e.to_string().contains("only quarter-car scenarios"), "{e}");
        }
    }

    /// Metrics with these values, the rest 0.
    fn m(
        wk: f64,
        peak_a: f64,
        vdv: f64,
        dtl: f64,
        liftoff: f64,
        stroke: f64,
        disp: f64,
    ) -> RideMetrics {
        RideMetrics {
            wk_rms_m_s2: wk,
            rms_body_accel_m_s2: 0.0,
            peak_body_accel_m_s2: peak_a,
            crest_factor: 0.0,
            vdv_m_s175: vdv,
            mtvv_m_s2: 0.0,
            peak_body_disp_m: disp,
            rms_body_disp_m: 0.0,
            dtl_rms: dtl,
            liftoff_s: liftoff,
            stroke_peak_m: stroke,
            stroke_rms_m: 0.0,
            stroke_margin_m: 0.0,
            levelling_error_m: 0.0,
            settling_time_s: None,
        }
    }

    fn close(a: f64, b: f64) -> bool {
        (a - b).abs() <= 1e-12 * b.abs().max(1.0)
    }

    #[test]
    fn summary_has_means_ratios_the_worst_seed_and_lift_off_totals() {
        let p = Variant::Passive;
        let h = Variant::HydroLqg;
        let runs = vec![
            SeedRun {
                seed: 4,
                runs: vec![
                    (p, m(1.0, 4.0, 2.0, 0.2, 0.0, 0.04, 0.02)),
                    (h, m(0.5, 4.8, 1.0, 0.2, 0.01, 0.02, 0.01)),
                ],
            },
            SeedRun {
                seed: 7,
                runs: vec![
                    (p, m(2.0, 8.0, 4.0, 0.4, 0.02, 0.04, 0.02)),
                    (h, m(2.4, 8.0, 2.0, 0.3, 0.01, 0.02, 0.01)),
                ],
            },
            SeedRun {
                seed: 9,
                runs: vec![
                    (p, m(4.0, 2.0, 2.0, 0.5, 0.0, 0.04, 0.02)),
                    (h, m(2.0, 2.0, 3.0, 0.25, 0.0, 0.02, 0.01)),
                ],
            },
        ];
        let s = summarise(&runs);
        assert_eq!(s.seeds, 3);
        let names: Vec<Variant> = s.variants.iter().map(|v| v.variant).collect();
        assert_eq!(names, [p, h]);
        let hs = &s.variants[1];
        assert_eq!(
            hs.metrics.iter().map(|m| m.metric).collect::<Vec<_>>(),
            METRICS
        );
        // Wk: ratios 0.5, 1.2, 0.5.
        let wk = hs.metric(Metric::WkRmsMS2);
        assert!(close(wk.mean, 4.9 / 3.0), "{wk:?}");
        assert!(close(wk.mean_ratio, 2.2 / 3.0), "{wk:?}");
        assert!(close(wk.worst_ratio, 1.2), "{wk:?}");
        assert_eq!((wk.worst_seed, wk.seeds_above), (7, 1));
        // Peak a_s: ratios 1.2, 1, 1: above 1.1 on seed 4 only.
        let pa = hs.metric(Metric::PeakBodyAccelMS2);
        assert!(close(pa.worst_ratio, 1.2) && pa.worst_seed == 4, "{pa:?}");
        assert_eq!(pa.seeds_above, 1);
        // VDV: ratios 0.5, 0.5, 1.5.
        let vdv = hs.metric(Metric::VdvMS175);
        assert!(close(vdv.mean_ratio, 2.5 / 3.0), "{vdv:?}");
        assert_eq!((vdv.worst_seed, vdv.seeds_above), (9, 1));
        assert!(close(vdv.mean, 2.0), "{vdv:?}");
        // DTL: ratios 1, 0.75, 0.5; the worst is 1.0 (not above 1.1).
        let dtl = hs.metric(Metric::DtlRms);
        assert!(
            close(dtl.mean_ratio, 0.75) && close(dtl.worst_ratio, 1.0),
            "{dtl:?}"
        );
        assert_eq!((dtl.worst_seed, dtl.seeds_above), (4, 0));
        for metric in [Metric::StrokePeakM, Metric::PeakBodyDispM] {
            let x = hs.metric(metric);
            assert!(
                close(x.mean_ratio, 0.5) && close(x.worst_ratio, 0.5),
                "{x:?}"
            );
            assert_eq!((x.worst_seed, x.seeds_above), (4, 0), "{x:?}");
        }
        // Passive against itself: every ratio 1.
        for x in &s.variants[0].metrics {
            assert!(
                close(x.mean_ratio, 1.0) && close(x.worst_ratio, 1.0),
                "{x:?}"
            );
            assert_eq!(x.seeds_above, 0);
        }
        assert!(close(
            s.variants[0].metric(Metric::WkRmsMS2).mean,
            7.0 / 3.0
        ));
        // Lift-off: passive 0.02 s on one seed, hydro-lqg 0.02 s on two.
        let pl = &s.variants[0].liftoff;
        assert!(
            close(pl.total_s, 0.02) && pl.seeds_with_liftoff == 1,
            "{pl:?}"
        );
        assert_eq!(pl.ratio_of_totals, Some(1.0));
        let hl = &hs.liftoff;
        assert!(
            close(hl.total_s, 0.02) && hl.seeds_with_liftoff == 2,
            "{hl:?}"
        );
        assert!(close(hl.ratio_of_totals.unwrap(), 1.0), "{hl:?}");
        let json = serde_json::to_value(&s).unwrap();
        assert_eq!(json["variants"][1]["variant"], "hydro-lqg");
        assert_eq!(json["variants"][1]["metrics"][0]["metric"], "wk_rms_m_s2");
        assert_eq!(json["variants"][1]["metrics"][0]["worst_seed"], 7);
    }

    #[test]
    fn lift_off_ratio_is_none_where_passive_never_lifts_off() {
        let p = Variant::Passive;
        let h = Variant::HydroNeutral;
        let runs: Vec<SeedRun> = [(1, 0.0), (2, 0.003)]
            .into_iter()
            .map(|(seed, l)| SeedRun {
                seed,
                runs: vec![
                    (p, m(1.0, 1.0, 1.0, 0.1, 0.0, 0.01, 0.01)),
                    (h, m(1.0, 1.0, 1.0, 0.1, l, 0.01, 0.01)),
                ],
            })
            .collect();
        let s = summarise(&runs);
        assert_eq!(
            s.variants[0].liftoff,
            LiftoffSummary {
                total_s: 0.0,
                ratio_of_totals: None,
                seeds_with_liftoff: 0
            }
        );
        let hl = &s.variants[1].liftoff;
        assert_eq!((hl.total_s, hl.ratio_of_totals), (0.003, None));
        assert_eq!(hl.seeds_with_liftoff, 1);
        assert_eq!(
            serde_json::to_value(&s).unwrap()["variants"][1]["liftoff"]["ratio_of_totals"],
            serde_json::Value::Null
        );
    }

    #[test]
    fn ratios_against_a_zero_passive_value() {
        assert_eq!(ratio(0.0, 0.0), 1.0);
        assert_eq!(ratio(0.1, 0.0), f64::INFINITY);
        assert_eq!(ratio(0.3, 0.6), 0.5);
    }

    #[test]
    fn run_needs_passive_once_and_quarter_car_variants() {
        let s = scenario("iso8608-d-10ms.toml");
        let seeds: SeedSet = "1".parse().unwrap();
        let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
        let params = PlantParams::load(&root.join("config/plant.toml")).unwrap();
        let cfg = Config::load(&root.join("config/hpsd.toml")).unwrap();
        let go = |v: &[Variant]| run(&s, &seeds, &params, &cfg, v).unwrap_err();
        assert!(matches!(
            go(&[Variant::HydroNeutral]),
            RoadsError::NoPassive
        ));
        assert!(matches!(
            go(&[Variant::Passive, Variant::Active]),
            RoadsError::Unfit(Variant::Active)
        ));
        assert!(matches!(
            go(&[Variant::Passive, Variant::Passive]),
            RoadsError::RepeatedVariant(Variant::Passive)
        ));
        let e = run(
            &scenario("paper.toml"),
            &seeds,
            &params,
            &cfg,
            &[Variant::Passive],
        );
        assert!(matches!(e, Err(RoadsError::NotIso8608 { .. })), "{e:?}");
    }

    #[test]
    fn run_gives_each_seed_the_metrics_of_its_own_road_in_seed_order() {
        let mut s = scenario("iso8608-d-10ms.toml");
        s.set_duration(1.0).unwrap();
        let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
        let params = PlantParams::load(&root.join("config/plant.toml")).unwrap();
        let cfg = Config::load(&root.join("config/hpsd.toml")).unwrap();
        let variants = [Variant::Passive, Variant::HydroNeutral];
        let runs = run(&s, &"9,3".parse().unwrap(), &params, &cfg, &variants).unwrap();
        assert_eq!(runs.iter().map(|r| r.seed).collect::<Vec<_>>(), [3, 9]);
        for r in &runs {
            let t = with_seed(&s, r.seed).unwrap();
            let road = t.road(params.tyre.radius_m).unwrap();
            for (i, &v) in variants.iter().enumerate() {
                let alone = sim::run(&t, &road, &params, &cfg, v).unwrap();
                assert_eq!(r.runs[i], (v, alone.metrics), "seed {}", r.seed);
            }
        }
        assert_ne!(runs[0].runs[0].1, runs[1].runs[0].1);
    }
}
