//! Speed of the plants at the HIL step: simulated seconds per wall-clock
//! second over 60 s of the paper-like road (flat 1 s, then model.md's
//! 0.05 m × 1 m sine bump at 10 m/s every 2 s), 1 ms per `step` call followed
//! by a `truth()` read (as the HIL plant does every period), with a slow spool
//! sine so the valve works too. Single-threaded, pinned to one core when the
//! OS allows; each plant is run `REPS` times and the median, fastest and
//! slowest repetition are printed. The full car runs the same road on its
//! left track, the right track the same 0.5 m later, the rear wheels the
//! front's delayed by the wheelbase, a slow a_y sine and a spool sine per
//! corner; its truth (all four corners and the body) is read every step too.
//! `cargo bench -p hps-hil --bench plant`; `HPS_BENCH=FullCar` (any part
//! of a name) runs only the plants whose names contain it, `HPS_BENCH='FullCar$'`
//! only the one of that exact name.
use hps_hil::model::{
    FullCar, FullInputs, FullPlant, HydroCar, Inputs, PassiveCar, PassiveFullCar, Plant,
    PlantParams,
};
use std::hint::black_box;
use std::time::Instant;

/// Repetitions per plant (the median is reported).
const REPS: usize = 7;
/// Simulated time per repetition, s.
const SIM_S: f64 = 60.0;
/// The HIL step, s.
const DT: f64 = 1e-3;

fn road(t_s: f64) -> (f64, f64) {
    let (h, l, v) = (0.05, 1.0, 10.0);
    if t_s < 1.0 {
        return (0.0, 0.0);
    }
    let x = v * ((t_s - 1.0) % 2.0);
    if x < l {
        let w = 2.0 * std::f64::consts::PI / l;
        (
            h / 2.0 * (1.0 - (w * x).cos()),
            h / 2.0 * w * v * (w * x).sin(),
        )
    } else {
        (0.0, 0.0)
    }
}

/// The inputs of the whole run, built before timing so only the plant is timed.
fn inputs(n: usize) -> Vec<Inputs> {
    (0..n)
        .map(|k| {
            let t = k as f64 * DT;
            let (z, zd) = road(t);
            Inputs {
                spool_cmd: 0.1 * (2.0 * t).sin(),
                road_m: z,
                road_rate_m_s: zd,
                load_n: 0.0,
            }
        })
        .collect()
}

/// The full car's inputs of the whole run.
fn full_inputs(n: usize) -> Vec<FullInputs> {
    let delay = [0.0, 0.05, 0.27, 0.32];
    (0..n)
        .map(|k| {
            let t = k as f64 * DT;
            let mut i = FullInputs {
                a_y_m_s2: 3.0 * (0.5 * t).sin(),
                ..Default::default()
            };
            for (c, d) in delay.iter().enumerate() {
                (i.road_m[c], i.road_rate_m_s[c]) = road((t - d).max(0.0));
                i.spool_cmd[c] = 0.1 * (2.0 * t + c as f64).sin();
            }
            i
        })
        .collect()
}

/// CPU time of this thread, s (not advanced while the thread is descheduled,
/// so a loaded host shows in the wall figure but not in this one).
fn thread_cpu_s() -> f64 {
    #[cfg(target_os = "linux")]
    {
        let mut ts = libc::timespec {
            tv_sec: 0,
            tv_nsec: 0,
        };
        // SAFETY: `ts` is a valid, writable timespec.
        if unsafe { libc::clock_gettime(libc::CLOCK_THREAD_CPUTIME_ID, &mut ts) } == 0 {
            return ts.tv_sec as f64 + ts.tv_nsec as f64 * 1e-9;
        }
    }
    f64::NAN
}

/// Wall-clock and thread-CPU seconds of one run of `make()` over `inp`
/// (step + truth each call).
fn run_once<P: ?Sized, I>(
    make: &dyn Fn() -> Box<P>,
    inp: &[I],
    step: fn(&mut P, &I) -> f64,
) -> (f64, f64) {
    let mut plant = make();
    let mut acc = 0.0;
    let cpu0 = thread_cpu_s();
    let start = Instant::now();
    for i in inp {
        acc += step(&mut plant, black_box(i));
    }
    let wall = start.elapsed().as_secs_f64();
    let cpu = thread_cpu_s() - cpu0;
    black_box(acc);
    (wall, cpu)
}

/// Whether `HPS_BENCH` selects the plant `name`: any part of it, or all of
/// it with a trailing `$` (`HPS_BENCH='FullCar$'` is the full car alone).
fn selected(name: &str) -> bool {
    std::env::var("HPS_BENCH").map_or(true, |f| match f.strip_suffix('$') {
        Some(exact) => name == exact,
        None => name.contains(&f),
    })
}

/// A warm-up (caches, branch predictors, CPU clock), then `REPS` timed runs
/// over `inp`; `step` advances the plant one HIL step and reads its truth.
fn bench_with<P: ?Sized, I>(
    name: &str,
    make: &dyn Fn() -> Box<P>,
    inp: &[I],
    step: fn(&mut P, &I) -> f64,
) {
    run_once(make, &inp[..inp.len() / 10], step);
    let (walls, cpus): (Vec<f64>, Vec<f64>) = (0..REPS).map(|_| run_once(make, inp, step)).unzip();
    report(name, inp.len(), walls, cpus);
}

fn bench(name: &str, make: &dyn Fn() -> Box<dyn Plant>) {
    if selected(name) {
        let inp = inputs((SIM_S / DT).round() as usize);
        bench_with(name, make, &inp, |p, i| {
            p.step(DT, i);
            p.truth().stroke_m
        });
    }
}

/// As [`bench`] for a full car.
fn bench_full(name: &str, make: &dyn Fn() -> Box<dyn FullPlant>) {
    if selected(name) {
        let inp = full_inputs((SIM_S / DT).round() as usize);
        bench_with(name, make, &inp, |p, i| {
            p.step(DT, i);
            p.truth().corner[3].stroke_m
        });
    }
}

/// Print the median, fastest and slowest of the repetitions.
fn report(name: &str, n: usize, mut walls: Vec<f64>, mut cpus: Vec<f64>) {
    walls.sort_by(f64::total_cmp);
    cpus.sort_by(f64::total_cmp);
    let (med, cpu) = (walls[REPS / 2], cpus[REPS / 2]);
    let ns = |w: f64| w / n as f64 * 1e9;
    println!(
        "{name:>16}: {:>6.0}× real time, {:>6.0} ns per 1 ms step wall (median of {REPS} × {SIM_S:.0} s; \
         fastest {:.0}, slowest {:.0}); thread CPU {:.0} ns per step ({:.0}×)",
        SIM_S / med,
        ns(med),
        ns(walls[0]),
        ns(walls[REPS - 1]),
        ns(cpu),
        SIM_S / cpu,
    );
}

/// Pin the process to one core so the figures are single-core ones.
fn pin_to_one_core() {
    #[cfg(target_os = "linux")]
    // SAFETY: a zeroed cpu_set_t is a valid empty set; CPU_SET and
    // sched_setaffinity only read and write that local set.
    unsafe {
        let mut set: libc::cpu_set_t = std::mem::zeroed();
        let cpu = libc::sched_getcpu().max(0) as usize;
        libc::CPU_SET(cpu, &mut set);
        if libc::sched_setaffinity(0, std::mem::size_of::<libc::cpu_set_t>(), &set) == 0 {
            println!("pinned to CPU {cpu}");
        }
    }
}

fn main() {
    pin_to_one_core();
    let p = PlantParams::default();
    println!(
        "HydroCar max_substep_s = {:e} s ({} sub-steps per 1 ms step)",
        p.solver.max_substep_s,
        (DT / p.solver.max_substep_s - 1e-9).ceil()
    );
    let def = p;
    bench("HydroCar", &move || {
        Box::new(HydroCar::new(&def, 0.0).unwrap())
    });
    let paper = PlantParams {
        rod_accumulator: false,
        ..p
    };
    bench("HydroPaper", &move || {
        Box::new(HydroCar::new(&paper, 0.0).unwrap())
    });
    bench("PassiveCar", &move || {
        Box::new(PassiveCar::new(&p, 0.0).unwrap())
    });
    bench_full("FullCar", &move || Box::new(FullCar::new(&def).unwrap()));
    // Three sub-steps per 1 ms step: faster, about twice the error against
    // the reference (hil/tests/fullcar.rs).
    bench_full("FullCar h=1/3ms", &move || {
        let mut car = FullCar::new(&def).unwrap();
        car.set_max_substep_s(1e-3 / 3.0);
        Box::new(car)
    });
    bench_full("PassiveFullCar", &move || {
        Box::new(PassiveFullCar::new(&def).unwrap())
    });
}
