//! Speed of the plants at the HIL step: simulated seconds per wall-clock
//! second over 60 s of the paper-like road (flat 1 s, then model.md's
//! 0.05 m × 1 m sine bump at 10 m/s every 2 s), 1 ms per `step` call, with a
//! slow spool sine so the valve works too. `cargo bench -p hps-hil --bench plant`.
use hps_hil::model::{HydroCar, Inputs, PassiveCar, Plant, PlantParams};
use std::hint::black_box;
use std::time::Instant;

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

fn bench(name: &str, plant: &mut dyn Plant, sim_s: f64) {
    let dt = 1e-3;
    let n = (sim_s / dt).round() as usize;
    let start = Instant::now();
    let mut acc = 0.0;
    for k in 0..n {
        let t = k as f64 * dt;
        let (z, zd) = road(t);
        let inputs = Inputs {
            spool_cmd: 0.1 * (2.0 * t).sin(),
            road_m: z,
            road_rate_m_s: zd,
            load_n: 0.0,
        };
        plant.step(dt, black_box(&inputs));
        acc += plant.truth().stroke_m;
    }
    let wall = start.elapsed().as_secs_f64();
    black_box(acc);
    println!(
        "{name:>10}: {sim_s:.0} s simulated in {wall:.3} s wall: {:.0}× real time ({:.2} µs per 1 ms step)",
        sim_s / wall,
        wall / n as f64 * 1e6
    );
}

fn main() {
    let p = PlantParams::default();
    bench("HydroCar", &mut HydroCar::new(&p, 0.0).unwrap(), 60.0);
    let paper = PlantParams {
        rod_accumulator: false,
        ..p
    };
    bench("HydroPaper", &mut HydroCar::new(&paper, 0.0).unwrap(), 60.0);
    bench("PassiveCar", &mut PassiveCar::new(&p, 0.0).unwrap(), 60.0);
}
