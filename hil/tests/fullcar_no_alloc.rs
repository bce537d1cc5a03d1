//! The full car's step and truth allocate nothing: a counting global
//! allocator (counting only on the thread that asks) around 2000 steps of the
//! hydropneumatic and the passive full car and of the quarter car, on bumps,
//! with the valves working, a manoeuvre and a payload.
//!
//! Its own integration-test binary, because the allocator is global.
use hps_hil::model::{
    FullCar, FullInputs, FullPlant, HydroCar, Inputs, PassiveFullCar, Plant, PlantParams,
};

#[path = "../../tests/support/counting_alloc.rs"]
mod counting_alloc;
use counting_alloc::allocations;

fn inputs(k: usize) -> FullInputs {
    let t = k as f64 * 1e-3;
    let bump = |t0: f64| {
        let x = 10.0 * (t - t0);
        if (0.0..1.0).contains(&x) {
            let w = 2.0 * std::f64::consts::PI;
            (0.025 * (1.0 - (w * x).cos()), 0.25 * w * (w * x).sin())
        } else {
            (0.0, 0.0)
        }
    };
    let mut i = FullInputs {
        a_y_m_s2: if t > 1.0 { 3.0 } else { 0.0 },
        payload_n: if t > 1.5 { 981.0 } else { 0.0 },
        payload_x_m: 0.5,
        payload_y_m: -0.3,
        ..Default::default()
    };
    for c in 0..4 {
        (i.road_m[c], i.road_rate_m_s[c]) = bump(0.2 + 0.1 * c as f64);
        i.spool_cmd[c] = 0.5 * (3.0 * t + c as f64).sin();
    }
    i
}

#[test]
fn full_car_step_and_truth_do_not_allocate() {
    let p = PlantParams::default();
    let mut cars: [Box<dyn FullPlant>; 2] = [
        Box::new(FullCar::new(&p).unwrap()),
        Box::new(PassiveFullCar::new(&p).unwrap()),
    ];
    let ins: Vec<FullInputs> = (0..2000).map(inputs).collect();
    for car in &mut cars {
        let (n, acc) = allocations(|| {
            let mut acc = 0.0;
            for i in &ins {
                car.step(1e-3, i);
                acc += car.truth().roll_rad;
            }
            acc
        });
        assert!(
            acc.is_finite() && acc != 0.0,
            "the car must have rolled: {acc}"
        );
        assert_eq!(n, 0, "{n} allocations in 2000 steps");
    }
    let mut quarter = HydroCar::new(&p, 0.0).unwrap();
    let (n, _) = allocations(|| {
        for i in &ins {
            quarter.step(
                1e-3,
                &Inputs {
                    spool_cmd: i.spool_cmd[0],
                    road_m: i.road_m[0],
                    road_rate_m_s: i.road_rate_m_s[0],
                    load_n: i.payload_n,
                },
            );
            std::hint::black_box(quarter.truth());
        }
    });
    assert_eq!(n, 0, "quarter car: {n} allocations");
}
