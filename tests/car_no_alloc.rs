//! The four-corner core's steady-state cycle allocates nothing: the
//! counting allocator around `CarCore::on_frame` + `CarCore::tick` for
//! 10 000 cycles of FD sensor frames, vehicle-dynamics frames at 100 Hz, a
//! gap of one corner (fail-safe and back) and a lost vehicle frame
//! (feed-forward off and back), with both strategies.
//!
//! Its own integration-test binary, because the allocator is global.
use hps::control::car::CarCore;
use hps::control::carctl::{CarControlConfig, CarStrategy, ModalSkyhook};
use hps::control::CoreConfig;
use hps::protocol::{
    self, AliveCounter, ControllerState, CornerSample, Message, SensorGroup, VehicleDynamics,
};

#[path = "support/counting_alloc.rs"]
mod counting_alloc;
use counting_alloc::allocations;

/// `n` cycles at 1 kHz from `k0`; every 2 s rear-left's valid bits are
/// cleared for 50 ms and the vehicle frame stops for 100 ms. Returns
/// whether Active, FailSafe and a feed-forward-off status were seen.
fn cycles(core: &mut CarCore, tx: &mut [AliveCounter; 2], k0: usize, n: usize) -> [bool; 3] {
    let mut seen = [false; 3];
    for k in k0..k0 + n {
        let t = k as f64 * 1e-3;
        let phase = k % 2_000;
        let rl_bad = (1_000..1_050).contains(&phase);
        let samples = std::array::from_fn(|i| {
            let valid = !(rl_bad && i == 2);
            CornerSample {
                stroke_m: 0.01 * (t * 3.0 + i as f64).sin(),
                body_accel_m_s2: (t * 7.0).cos(),
                wheel_accel_m_s2: -3.0 * (t * 7.0).cos(),
                p_b_pa: 68e5,
                p_a_pa: 15e5,
                stroke_valid: valid,
                body_accel_valid: valid,
                wheel_accel_valid: valid,
                pressures_valid: true,
            }
        });
        let f = protocol::encode(&Message::FdSensors(SensorGroup::all(samples)), tx[0].next());
        core.on_frame(t, &f);
        if k % 10 == 0 && !(1_500..1_600).contains(&phase) {
            let a_y = 3.0 * (t * 0.5).sin();
            let v = VehicleDynamics {
                a_y_m_s2: a_y,
                yaw_rate_rad_s: a_y / 20.0,
                speed_m_s: 20.0,
                a_x_valid: true,
                a_y_valid: true,
                yaw_rate_valid: true,
                speed_valid: true,
                ..Default::default()
            };
            core.on_frame(
                t,
                &protocol::encode(&Message::VehicleDynamics(v), tx[1].next()),
            );
        }
        let tick = core.tick(t + 2e-4);
        std::hint::black_box(&tick);
        seen[0] |= tick.state == ControllerState::Active;
        seen[1] |= tick.state == ControllerState::FailSafe;
        seen[2] |= tick.feed_forward_off;
    }
    seen
}

fn car_core_does_not_allocate(strategy: CarStrategy) {
    let car = CarControlConfig {
        strategy,
        ..CarControlConfig::default()
    };
    let mut core = CarCore::new(CoreConfig::default(), car).unwrap();
    let mut tx = [AliveCounter::default(), AliveCounter::default()];
    cycles(&mut core, &mut tx, 0, 2_100);
    let (n, seen) = allocations(|| cycles(&mut core, &mut tx, 2_100, 10_000));
    assert_eq!(
        seen,
        [true, true, true],
        "Active, FailSafe and ff-off were exercised"
    );
    assert_eq!(n, 0, "{n} allocations in 10 000 steady-state cycles");
}

#[test]
fn car_core_on_frame_and_tick_do_not_allocate_levelling() {
    car_core_does_not_allocate(CarStrategy::Levelling);
}

#[test]
fn car_core_on_frame_and_tick_do_not_allocate_skyhook() {
    car_core_does_not_allocate(CarStrategy::Skyhook(ModalSkyhook::default()));
}
