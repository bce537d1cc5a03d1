//! The bookkeeping the one-corner [`super::Core`] and the four-corner
//! [`super::car::CarCore`] share around their controllers: the shell's cycle
//! statistics and bus state, the event faults (present when their counter
//! moved since the previous update), latching every fault with its reason,
//! and the status frame's schedule. Pure: no clock, no allocation.
use super::faults::{FaultMemory, Reason, Rejection};
use super::rx::RxBook;
use crate::protocol::Faults;

/// What the live faults latch with (the event faults' reasons come from the
/// receive book and the cycle statistics).
#[derive(Debug, Clone, Copy)]
pub(crate) struct LiveReasons {
    /// Age of the (oldest) last valid sensor frame, s.
    pub sensor_age_s: Option<f64>,
    /// Why the latest sensor frame was rejected.
    pub sensor_rejection: Rejection,
    /// Age of the (oldest) valid pressures, s.
    pub pressure_age_s: Option<f64>,
}

/// See the module doc.
#[derive(Debug, Clone)]
pub(crate) struct CycleBook {
    pub overruns: u32,
    pub worst_period_error_s: f64,
    pub bus_fault: bool,
    /// When the next status frame is due, s.
    pub next_status_s: f64,
    pub memory: FaultMemory,
    e2e_at_update: u64,
    foreign_at_update: u64,
    overruns_at_update: u32,
}

impl CycleBook {
    pub fn new(fault_clear_s: f64) -> Self {
        Self {
            overruns: 0,
            worst_period_error_s: 0.0,
            bus_fault: false,
            next_status_s: 0.0,
            memory: FaultMemory::new(fault_clear_s),
            e2e_at_update: 0,
            foreign_at_update: 0,
            overruns_at_update: 0,
        }
    }

    /// The shell's bus state; when it clears, a status frame is due at once.
    pub fn set_bus_fault(&mut self, in_error: bool) {
        if self.bus_fault && !in_error {
            self.next_status_s = f64::NEG_INFINITY;
        }
        self.bus_fault = in_error;
    }

    /// A status frame is due at `now_s` (a change to report at once).
    pub fn status_now(&mut self, now_s: f64) {
        self.next_status_s = self.next_status_s.min(now_s);
    }

    /// Whether a status frame goes out at `now_s`; schedules the next one
    /// `period_s` on (from now, if the schedule fell behind).
    pub fn status_due(&mut self, now_s: f64, period_s: f64) -> bool {
        if now_s < self.next_status_s {
            return false;
        }
        self.next_status_s += period_s;
        if self.next_status_s <= now_s {
            self.next_status_s = now_s + period_s;
        }
        true
    }

    /// The overrun count as the status frame carries it.
    pub fn overruns_u16(&self) -> u16 {
        self.overruns.min(u16::MAX as u32) as u16
    }

    /// Add the event faults and the bus error to the live ones `f`, latch
    /// them all with their reasons at `now_s`; the latched set.
    pub fn latch(&mut self, now_s: f64, mut f: Faults, book: &RxBook, live: LiveReasons) -> Faults {
        let e2e = book.e2e_error_total();
        if e2e > self.e2e_at_update {
            f.insert(Faults::E2E);
        }
        if book.counters.foreign_commands > self.foreign_at_update {
            f.insert(Faults::FOREIGN_SENDER);
        }
        if self.overruns > self.overruns_at_update {
            f.insert(Faults::OVERRUN);
        }
        if self.bus_fault {
            f.insert(Faults::BUS_ERROR);
        }
        self.e2e_at_update = e2e;
        self.foreign_at_update = book.counters.foreign_commands;
        self.overruns_at_update = self.overruns;
        let (e2e_rejection, overruns, foreign_id) =
            (book.e2e_rejection, self.overruns, book.foreign_id);
        self.memory.update(now_s, f, |bit| match bit {
            Faults::SENSOR_TIMEOUT => Reason::SensorAge(live.sensor_age_s),
            Faults::SENSOR_INVALID => Reason::SensorRejected(live.sensor_rejection),
            Faults::PRESSURE_TIMEOUT => Reason::PressureAge(live.pressure_age_s),
            Faults::OVERRUN => Reason::Overruns(overruns),
            Faults::FOREIGN_SENDER => Reason::ForeignCommand(foreign_id),
            Faults::E2E => Reason::E2e(e2e_rejection.0, e2e_rejection.1),
            _ => Reason::Bus,
        });
        self.memory.latched()
    }
}
