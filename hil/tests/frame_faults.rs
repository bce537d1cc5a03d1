//! The full car's bench puts the HIL fault session's faults into its own
//! frames, in their windows and nowhere else: a corner's valid bits cleared
//! (that corner only), the vehicle-dynamics frame left out or sent with an
//! implausible a_y, each counted.
use hps::protocol::{self, Corner, Message};
use hps_hil::fullsim::{FrameFaults, FullBench, Window, IMPLAUSIBLE_A_Y_M_S2};
use hps_hil::model::params::PlantParams;
use hps_hil::plants;
use hps_hil::scenario::{Scenario, Variant};
use std::path::Path;

fn bench(faults: FrameFaults) -> FullBench {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    let scenario = Scenario::load(&root.join("config/scenarios/step-steer.toml")).unwrap();
    let p = PlantParams::load(&root.join("config/plant.toml")).unwrap();
    let f = &p.fullcar;
    let road = scenario
        .two_track_road(p.tyre.radius_m, f.track_front_m, f.a_m + f.b_m)
        .unwrap();
    let plant = plants::build_full(Variant::HydroNeutral, &p).unwrap();
    FullBench::new(plant, road, scenario, p.vehicle.g_m_s2, p.bench, p.sensors).with_faults(faults)
}

/// (time, corner-3 valid, others valid) of each sensor frame and (time,
/// a_y) of each vehicle-dynamics frame of the first 1.5 s.
type Run = (Vec<(f64, bool, bool)>, Vec<(f64, f64)>);

fn run(b: &mut FullBench) -> Run {
    let (mut sensors, mut vehicle) = (Vec::new(), Vec::new());
    while b.time_s() < 1.5 - 1e-9 {
        let out = b.advance();
        let t = b.time_s();
        let Message::FdSensors(g) = protocol::decode(&out.sensors).unwrap().msg else {
            panic!("not FdSensors")
        };
        let valid = |c: Corner| {
            let s = g.get(c).unwrap();
            s.stroke_valid && s.body_accel_valid && s.wheel_accel_valid && s.pressures_valid
        };
        let others = Corner::ALL.iter().take(3).all(|&c| valid(c));
        sensors.push((t, valid(Corner::RearRight), others));
        if let Some(v) = out.vehicle {
            let Message::VehicleDynamics(v) = protocol::decode(&v).unwrap().msg else {
                panic!("not VehicleDynamics")
            };
            vehicle.push((t, v.a_y_m_s2));
        }
    }
    (sensors, vehicle)
}

#[test]
fn no_faults_by_default() {
    let mut b = bench(FrameFaults::default());
    let (s, v) = run(&mut b);
    assert!(s.iter().all(|&(_, rr, o)| rr && o));
    assert_eq!(v.len(), 150);
    assert!(v.iter().all(|&(_, a)| a.abs() < 5.0));
    assert_eq!(b.fault_counts(), Default::default());
}

#[test]
fn each_fault_in_its_window_only() {
    let w = |from_s, for_s| Window { from_s, for_s };
    let mut b = bench(FrameFaults {
        corner_invalid: Some((3, w(0.2, 0.1))),
        vehicle_lost: Some(w(0.5, 0.2)),
        vehicle_implausible: Some(w(1.0, 0.2)),
    });
    let (s, v) = run(&mut b);
    let invalid: Vec<f64> = s.iter().filter(|x| !x.1).map(|x| x.0).collect();
    assert_eq!(invalid.len(), 100);
    assert!(invalid.iter().all(|&t| (0.2 - 1e-9..0.3).contains(&t)));
    assert!(s.iter().all(|x| x.2), "the other corners stay valid");
    // 20 of the 150 vehicle frames left out, all in the window.
    assert_eq!(v.len(), 130);
    assert!(!v
        .iter()
        .any(|&(t, _)| (0.5 - 1e-9..0.7 - 1e-9).contains(&t)));
    let implausible: Vec<f64> = v
        .iter()
        .filter(|&&(_, a)| (a - IMPLAUSIBLE_A_Y_M_S2).abs() < 1e-3)
        .map(|x| x.0)
        .collect();
    assert_eq!(implausible.len(), 20);
    assert!(implausible
        .iter()
        .all(|&t| (1.0 - 1e-9..1.2 - 1e-9).contains(&t)));
    let c = b.fault_counts();
    assert_eq!(
        (
            c.corner_invalid_frames,
            c.vehicle_frames_dropped,
            c.vehicle_frames_implausible
        ),
        (100, 20, 20)
    );
}
