//! The steady-state cycle allocates nothing: a counting global allocator
//! (counting only on the thread that asks, so the test harness's own threads
//! do not disturb it) around `Core::on_frame` + `Core::tick` for 10 000
//! cycles (each strategy, the LQG with the shipped gains file), the full car's CAN FD frames through `encode` and `decode`,
//! `Histogram::record` (and `reset`; also the `hdrhistogram` crate's own
//! `record` after creation, the evidence for `src/rt/stats.rs`) and
//! `Ticker::wait`, and the sensor-triggered cycle's wait (`clock::wait_readable_until_ns`
//! on a descriptor, here a pipe, with `SensorPace::serve`).
//!
//! Its own integration-test binary, because the allocator is global.
use hps::control::lqg::{LqgGains, Schedule, MAX_SCHEDULE};
use hps::control::strategy::{SkyhookParams, Strategy};
use hps::control::{Core, CoreConfig};
use hps::protocol::{
    self, AliveCounter, ControllerState, Corner, CornerFaults, CornerSample, CornerSensors, Faults,
    FullCarStatus, Message, SensorGroup, StrutPressures, ValveCommand, ValveMode, VehicleDynamics,
};
use hps::rt::clock;
use hps::rt::cycle::{SensorPace, Served, Ticker};
use hps::rt::stats::Histogram;

#[path = "support/counting_alloc.rs"]
mod counting_alloc;
use counting_alloc::allocations;

fn sensors(stroke_m: f64, body_accel_m_s2: f64, wheel_accel_m_s2: f64) -> Message {
    Message::CornerSensors(
        Corner::FrontLeft,
        CornerSensors {
            body_accel_m_s2,
            wheel_accel_m_s2,
            stroke_m,
            body_accel_valid: true,
            wheel_accel_valid: true,
            stroke_valid: true,
        },
    )
}

fn pressures() -> Message {
    Message::StrutPressures(
        Corner::FrontLeft,
        StrutPressures {
            p_b_pa: 60e5,
            p_a_pa: 40e5,
            p_b_valid: true,
            p_a_valid: true,
        },
    )
}

/// `n` cycles at 1 kHz from `k0`: sensor frames (with a 50 ms gap, so the
/// supervisor goes fail-safe and back, 20 ms of free fall, so the LQG's
/// lift-off reflex takes the valve, and 20 ms of the tyre compressed hard,
/// so its overload floor's branch runs), pressures at 100 Hz, a tick each.
/// Returns whether Active, FailSafe and the LQG's reflex were seen.
fn cycles(core: &mut Core, tx: &mut [AliveCounter; 2], k0: usize, n: usize) -> [bool; 3] {
    let (mut active, mut failsafe) = (false, false);
    let (mut airborne_seen, mut overload_seen) = (false, false);
    for k in k0..k0 + n {
        let t = k as f64 * 1e-3;
        let gap = (k % 2_000) >= 1_000 && (k % 2_000) < 1_050;
        if !gap {
            let stroke = 0.01 * (t * 3.0).sin();
            let airborne = (k % 2_000) >= 1_500 && (k % 2_000) < 1_520;
            let overloaded = (k % 2_000) >= 1_700 && (k % 2_000) < 1_720;
            let (a_s, a_u) = if airborne {
                (-9.81, -9.81)
            } else if overloaded {
                (2.0, 60.0)
            } else {
                ((t * 7.0).cos(), -3.0 * (t * 7.0).cos())
            };
            let f = protocol::encode(&sensors(stroke, a_s, a_u), tx[0].next());
            core.on_frame(t, &f);
        }
        if k % 10 == 0 {
            let f = protocol::encode(&pressures(), tx[1].next());
            core.on_frame(t, &f);
        }
        let tick = core.tick(t + 2e-4);
        std::hint::black_box(&tick);
        active |= tick.state == ControllerState::Active;
        failsafe |= tick.state == ControllerState::FailSafe;
        airborne_seen |= core.lqg_state().airborne();
        overload_seen |= core.lqg_state().overloaded();
    }
    [active, failsafe, airborne_seen && overload_seen]
}

#[test]
fn the_counter_sees_an_allocation() {
    let (n, v) = allocations(|| vec![1u8; 64]);
    assert_eq!(v.len(), 64);
    assert!(n >= 1, "the counting allocator is not in use");
}

fn shipped_lqg() -> LqgGains {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/config/lqg-quarter.toml");
    LqgGains::load(std::path::Path::new(path)).unwrap()
}

/// The shipped gains with a gain schedule: the nominal regulator at
/// 20 m/s² and a softer one (0.8 of it) at 40 m/s².
fn scheduled_lqg() -> LqgGains {
    let mut g = shipped_lqg();
    let mut k = [g.k; MAX_SCHEDULE];
    k[1] = g.k * 0.8;
    g.schedule = Some(Schedule {
        attack_s: 0.01,
        release_s: 1.0,
        len: 2,
        wheel_accel_rms_m_s2: [20.0, 40.0, 0.0, 0.0],
        k,
        k_integral: [g.k_integral, 0.8 * g.k_integral, 0.0, 0.0],
        // The second regulator feeds the previous command back.
        k_previous: [0.0, -0.2, 0.0, 0.0],
        nominal: 0,
    });
    g
}

fn core_does_not_allocate(strategy: Strategy) {
    core_does_not_allocate_with(strategy, shipped_lqg())
}

fn core_does_not_allocate_with(strategy: Strategy, lqg: LqgGains) {
    let cfg = CoreConfig {
        strategy,
        ..CoreConfig::default()
    };
    let mut core = match strategy {
        Strategy::Lqg => Core::with_lqg(cfg, &lqg),
        _ => Core::new(cfg),
    };
    let mut tx = [AliveCounter::default(), AliveCounter::default()];
    // Warm-up: one pass through every state once.
    cycles(&mut core, &mut tx, 0, 2_100);
    let (n, seen) = allocations(|| cycles(&mut core, &mut tx, 2_100, 10_000));
    assert_eq!(
        seen,
        [true, true, strategy == Strategy::Lqg],
        "Active, FailSafe and (for the LQG) its lift-off reflex and overload floor were exercised"
    );
    assert_eq!(n, 0, "{n} allocations in 10 000 steady-state cycles");
}

#[test]
fn core_on_frame_and_tick_do_not_allocate_levelling() {
    core_does_not_allocate(Strategy::Levelling);
}

#[test]
fn core_on_frame_and_tick_do_not_allocate_skyhook() {
    core_does_not_allocate(Strategy::Skyhook(SkyhookParams::default()));
}

#[test]
fn core_on_frame_and_tick_do_not_allocate_lqg() {
    core_does_not_allocate(Strategy::Lqg);
}

#[test]
fn core_on_frame_and_tick_do_not_allocate_scheduled_lqg() {
    core_does_not_allocate_with(Strategy::Lqg, scheduled_lqg());
}

#[test]
fn new_lqg_gains_at_a_cycle_boundary_do_not_allocate() {
    let g = shipped_lqg();
    let cfg = CoreConfig {
        strategy: Strategy::Lqg,
        ..CoreConfig::default()
    };
    let mut core = Core::with_lqg(cfg, &g);
    let mut tx = [AliveCounter::default(), AliveCounter::default()];
    cycles(&mut core, &mut tx, 0, 500);
    let mut g2 = g.clone();
    g2.k_integral *= 1.5;
    let (n, ()) = allocations(|| core.set_lqg_gains(&g2));
    assert_eq!(n, 0, "{n} allocations in a reload of the gains");
    // To a schedule and back.
    let g3 = scheduled_lqg();
    let (n, ()) = allocations(|| core.set_lqg_gains(&g3));
    assert_eq!(n, 0, "{n} allocations in a reload to a gain schedule");
    let (n, _) = allocations(|| cycles(&mut core, &mut tx, 500, 500));
    assert_eq!(n, 0, "{n} allocations with the schedule");
    let (n, ()) = allocations(|| core.set_lqg_gains(&g2));
    assert_eq!(n, 0, "{n} allocations in a reload from a gain schedule");
    let (n, _) = allocations(|| cycles(&mut core, &mut tx, 500, 500));
    assert_eq!(n, 0, "{n} allocations after the reload");
}

#[test]
fn fd_encode_and_decode_do_not_allocate() {
    let sample = |k: usize| CornerSample {
        stroke_m: 0.01 * k as f64,
        body_accel_m_s2: 1.0,
        wheel_accel_m_s2: -3.0,
        p_a_pa: 40e5,
        p_b_pa: 60e5,
        stroke_valid: true,
        body_accel_valid: true,
        wheel_accel_valid: true,
        pressures_valid: true,
    };
    let msgs = [
        Message::FdSensors(SensorGroup::all([0, 1, 2, 3].map(sample))),
        Message::ValveCommands(
            [ValveCommand {
                spool: 0.25,
                mode: ValveMode::Active,
            }; 4],
        ),
        Message::VehicleDynamics(VehicleDynamics {
            a_x_m_s2: -2.0,
            a_y_m_s2: 3.0,
            yaw_rate_rad_s: 0.1,
            speed_m_s: 20.0,
            a_x_valid: true,
            a_y_valid: true,
            yaw_rate_valid: true,
            speed_valid: true,
        }),
        Message::FullCarStatus(FullCarStatus {
            state: ControllerState::Active,
            faults: Faults::SENSOR_INVALID,
            corner_faults: [CornerFaults::SENSOR_INVALID; 4],
            feed_forward_off: true,
            overruns: 3,
            worst_period_error_s: 1e-5,
        }),
    ];
    let mut tx = AliveCounter::default();
    let (n, decoded) = allocations(|| {
        let mut ok = 0;
        for k in 0..10_000 {
            let f = protocol::encode(&msgs[k % msgs.len()], tx.next());
            ok += usize::from(protocol::decode(std::hint::black_box(&f)).is_ok());
        }
        ok
    });
    assert_eq!(decoded, 10_000);
    assert_eq!(n, 0, "{n} allocations in 10 000 FD encode/decode pairs");
}

#[test]
fn histogram_record_does_not_allocate() {
    let mut h = Histogram::default();
    h.record(1);
    let (n, ()) = allocations(|| {
        for v in 0..100_000i64 {
            h.record(v * 37);
        }
    });
    assert_eq!(n, 0);
    assert_eq!(h.count(), 100_001);
    // The window's histograms are reset in the cycle, not made anew.
    let (n, p99) = allocations(|| {
        let p99 = h.quantile_ns(0.99);
        h.reset();
        h.record(5);
        p99
    });
    assert_eq!(n, 0);
    assert!(p99 > 3_600_000, "{p99}");
    assert_eq!(h.count(), 1);
}

#[test]
fn ticker_wait_does_not_allocate() {
    let mut t = Ticker::new(100_000, 1);
    t.wait();
    let (n, last) = allocations(|| {
        let mut last = None;
        for _ in 0..300 {
            last = Some(t.wait());
        }
        last
    });
    assert_eq!(n, 0);
    assert!(last.is_some_and(|w| w.deadline_ns > 0));
}

/// The check behind `src/rt/stats.rs`'s choice: does the `hdrhistogram`
/// crate record without allocating once created (fixed range, no
/// auto-resize)?
#[test]
fn hdrhistogram_record_after_creation() {
    let mut h = hdrhistogram::Histogram::<u64>::new_with_bounds(1, 1 << 40, 2).unwrap();
    h.auto(false);
    h.record(1).unwrap();
    let (n, ()) = allocations(|| {
        for v in 0..100_000u64 {
            h.saturating_record(v * 37);
        }
        std::hint::black_box(h.value_at_quantile(0.99));
        h.reset();
        h.saturating_record(1 << 45);
    });
    println!("hdrhistogram: {n} allocations in 100 000 records, a quantile and a reset");
    assert_eq!(n, 0);
    assert_eq!(h.len(), 1);
}

#[test]
fn sensor_triggered_wait_does_not_allocate() {
    use std::os::fd::{AsRawFd, FromRawFd, OwnedFd};
    let mut fds = [0; 2];
    // SAFETY: `fds` has room for the two descriptors pipe(2) writes.
    assert_eq!(unsafe { libc::pipe(fds.as_mut_ptr()) }, 0);
    // SAFETY: pipe(2) just opened both; each is owned once.
    let (r, w) = unsafe { (OwnedFd::from_raw_fd(fds[0]), OwnedFd::from_raw_fd(fds[1])) };
    let mut pace = SensorPace::new(200_000, 1);
    let (n, (ready, timeouts)) = allocations(|| {
        let (mut ready, mut timeouts) = (0, 0);
        for k in 0..200 {
            if k % 2 == 0 {
                // SAFETY: one byte from a valid buffer to the pipe's write end.
                unsafe { libc::write(w.as_raw_fd(), b"x".as_ptr().cast(), 1) };
            }
            let window = pace.window();
            let served = if clock::wait_readable_until_ns(r.as_raw_fd(), window.timeout_ns).unwrap()
            {
                let mut b = [0u8; 1];
                // SAFETY: reads one byte into a valid buffer.
                unsafe { libc::read(r.as_raw_fd(), b.as_mut_ptr().cast(), 1) };
                ready += 1;
                let now = clock::monotonic_ns();
                Served::Sample {
                    trigger_rx_ns: now,
                    sample_rx_ns: now,
                }
            } else {
                timeouts += 1;
                Served::Timeout
            };
            pace.serve(served, clock::monotonic_ns());
        }
        (ready, timeouts)
    });
    assert_eq!(n, 0, "{n} allocations in 200 waits");
    assert_eq!((ready, timeouts), (100, 100));
    assert_eq!((pace.triggered(), pace.timeouts()), (100, 100));
}
