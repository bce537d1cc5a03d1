//! The receive checks the one-corner [`super::Core`] and the four-corner
//! [`super::car::CarCore`] share: decoding with every rejection counted
//! ([`RxBook`]), the alive-counter check, and one corner's sensor stream
//! ([`CornerRx`]: valid bits, plausibility of the stroke, the health the
//! supervisor judges). Pure bookkeeping: no clock, no allocation.
use super::faults::Rejection;
use super::supervisor::SensorHealth;
use super::{RxCounters, SensorSample};
use crate::protocol::{
    self, e2e::COUNTER_MODULUS, DecodeError, Decoded, E2eRx, Frame, RideMode, RideRequest,
};

/// Counters of what the receive path saw, and the latest E2E rejection.
#[derive(Debug, Clone, Copy)]
pub(crate) struct RxBook {
    pub counters: RxCounters,
    /// ID and check of the latest frame of ours that failed an E2E check.
    pub e2e_rejection: (u32, Rejection),
    /// ID of the latest valve command someone else sent.
    pub foreign_id: u32,
}

impl Default for RxBook {
    fn default() -> Self {
        Self {
            counters: RxCounters::default(),
            e2e_rejection: (0, Rejection::Crc),
            foreign_id: 0,
        }
    }
}

impl RxBook {
    /// Decode `frame`, counting a failure. `Err(None)`: not one of ours
    /// (counted as unrelated); `Err(Some(why))`: ours, rejected. A frame of
    /// the wrong format (classic on an FD ID, or the reverse) counts as a
    /// length error and as a format error.
    pub fn decode(&mut self, frame: &Frame) -> Result<Decoded, Option<Rejection>> {
        let e = match protocol::decode(frame) {
            Ok(d) => return Ok(d),
            Err(e) => e,
        };
        let c = &mut self.counters;
        let why = match e {
            DecodeError::UnknownId(_) => {
                c.unrelated += 1;
                return Err(None);
            }
            DecodeError::Format { .. } => {
                c.format_errors += 1;
                c.length_errors += 1;
                Rejection::Length
            }
            DecodeError::Length { .. } => {
                c.length_errors += 1;
                Rejection::Length
            }
            DecodeError::Crc { .. } => {
                c.crc_errors += 1;
                Rejection::Crc
            }
            DecodeError::BadEnum { .. } => {
                c.invalid_signals += 1;
                Rejection::InvalidSignal
            }
        };
        if matches!(why, Rejection::Length | Rejection::Crc) {
            self.e2e_rejection = (frame.id, why);
        }
        Err(Some(why))
    }

    /// The alive-counter check of a frame of ours on its receiver; a failure
    /// is counted and remembered as the latest E2E reason.
    pub fn check_counter(
        &mut self,
        e2e: &mut E2eRx,
        id: u32,
        counter: u8,
    ) -> Result<(), Rejection> {
        let why = match e2e.check(counter) {
            Ok(()) => return Ok(()),
            Err(protocol::E2eError::Repeated(_)) => {
                self.counters.counter_repeats += 1;
                Rejection::CounterRepeat
            }
            Err(_) => {
                self.counters.counter_jumps += 1;
                Rejection::CounterJump
            }
        };
        self.e2e_rejection = (id, why);
        Err(why)
    }

    /// CRC, length (format included) and counter errors so far.
    pub fn e2e_error_total(&self) -> u64 {
        let c = &self.counters;
        c.crc_errors + c.length_errors + c.counter_repeats + c.counter_jumps
    }
}

/// Plausibility limits of a stroke sensor.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct StrokeLimits {
    /// Largest stroke magnitude, m.
    pub stroke_limit_m: f64,
    /// Largest stroke rate between two valid frames, m/s (plus one LSB).
    pub max_stroke_rate_m_s: f64,
    /// The sensor frame's cycle time, s.
    pub cycle_s: f64,
}

/// One corner's sensor stream: its last valid sample and its health.
#[derive(Debug, Clone, Copy)]
pub(crate) struct CornerRx {
    pub sample: SensorSample,
    /// Alive counter of the frame `sample` came from.
    pub sample_counter: Option<u8>,
    pub health: SensorHealth,
    /// Why the latest rejected frame was rejected.
    pub rejection: Rejection,
}

impl Default for CornerRx {
    fn default() -> Self {
        Self {
            sample: SensorSample::default(),
            sample_counter: None,
            health: SensorHealth::default(),
            rejection: Rejection::Crc,
        }
    }
}

impl CornerRx {
    /// The corner's latest frame was rejected.
    pub fn reject(&mut self, why: Rejection) {
        self.health.consecutive_valid = 0;
        self.health.last_invalid = true;
        self.rejection = why;
    }

    /// A frame that passed the E2E checks carries `s` for this corner with
    /// all its valid bits `valid`, alive counter `counter`, received at
    /// `rx_time_s`: check the valid bits and the stroke's plausibility
    /// (magnitude, and the change since the last valid sample over the
    /// larger of the arrival gap and the counter steps times the cycle), and
    /// take it or reject it, counting either way.
    pub fn accept(
        &mut self,
        book: &mut RxBook,
        lim: &StrokeLimits,
        rx_time_s: f64,
        counter: u8,
        valid: bool,
        s: SensorSample,
    ) -> Result<(), Rejection> {
        if !valid {
            book.counters.invalid_signals += 1;
            self.reject(Rejection::InvalidSignal);
            return Err(Rejection::InvalidSignal);
        }
        let sampled_gap_s = self.sample_counter.map_or(0.0, |c| {
            let steps = (counter + COUNTER_MODULUS - c) % COUNTER_MODULUS;
            f64::from(steps) * lim.cycle_s
        });
        let jump_limit = self
            .health
            .last_valid_s
            .map(|t| lim.max_stroke_rate_m_s * (rx_time_s - t).max(sampled_gap_s) + 1e-5);
        let too_fast = jump_limit.is_some_and(|l| (s.stroke_m - self.sample.stroke_m).abs() > l);
        if s.stroke_m.abs() > lim.stroke_limit_m || too_fast {
            book.counters.implausible += 1;
            self.reject(Rejection::Implausible);
            return Err(Rejection::Implausible);
        }
        self.sample = s;
        self.sample_counter = Some(counter);
        self.health.last_valid_s = Some(rx_time_s);
        self.health.consecutive_valid = self.health.consecutive_valid.saturating_add(1);
        self.health.last_invalid = false;
        Ok(())
    }
}

/// The vehicle's ride request: its own E2E receiver, the offset it asks
/// for (clamped), and when it came.
#[derive(Debug, Clone, Copy)]
pub(crate) struct RideRx {
    rx: E2eRx,
    offset_m: f64,
    last_s: Option<f64>,
}

impl RideRx {
    pub fn new(max_counter_jump: u8) -> Self {
        Self {
            rx: E2eRx::new(max_counter_jump),
            offset_m: 0.0,
            last_s: None,
        }
    }

    /// A decoded ride request: counter check, then the offset (0 for the
    /// default mode), clamped to `limit_m`.
    pub fn on_request(
        &mut self,
        book: &mut RxBook,
        rx_time_s: f64,
        id: u32,
        counter: u8,
        r: &RideRequest,
        limit_m: f64,
    ) {
        if book.check_counter(&mut self.rx, id, counter).is_err() {
            return;
        }
        book.counters.ok += 1;
        self.offset_m = match r.mode {
            RideMode::Default => 0.0,
            _ => r.ride_height_offset_m.clamp(-limit_m, limit_m),
        };
        self.last_s = Some(rx_time_s);
    }

    /// The offset in force at `now_s`: the request's while younger than
    /// `timeout_s`, else 0 (the configured default).
    pub fn offset_m(&self, now_s: f64, timeout_s: f64) -> f64 {
        if self.last_s.is_some_and(|t| now_s - t <= timeout_s) {
            self.offset_m
        } else {
            0.0
        }
    }
}
