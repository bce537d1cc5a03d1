//! The bookkeeping the one-corner [`super::Core`] and the four-corner
//! [`super::car::CarCore`] share around their controllers: the shell's cycle
//! statistics and bus state, the event faults (present when their counter
//! moved since the previous update), latching every fault with its reason,
//! and the status frame's schedule; and [`slow_frame_due`], when a sample
//! of the sensor-triggered cycle waits for a slower frame. Pure: no clock,
//! no allocation.
use super::faults::{FaultMemory, Reason, Rejection};
use super::rx::RxBook;
use crate::protocol::Faults;

/// Whether a sensor sample received at `sample_rx_s` should wait for a
/// slower periodic frame (cycle `slow_cycle_s`, last received at
/// `last_slow_rx_s`) before it is complete: when that frame is due in the
/// same control period (`period_s`), i.e. at least `slow_cycle_s - period_s/2`
/// has passed since the last one, while its sender is alive (less than 1.5
/// of its cycles since). A sender that puts the slow frame right after the
/// sensor frame of a period (the plant's pressures, the car's vehicle
/// dynamics) then has it used in that period, as the fixed-rate cycle does;
/// one that is lost or never sent is not waited for.
pub(crate) fn slow_frame_due(
    sample_rx_s: f64,
    last_slow_rx_s: Option<f64>,
    slow_cycle_s: f64,
    period_s: f64,
) -> bool {
    last_slow_rx_s.is_some_and(|last| {
        let since_s = sample_rx_s - last;
        since_s >= slow_cycle_s - 0.5 * period_s && since_s < 1.5 * slow_cycle_s
    })
}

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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_slow_frame_is_waited_for_in_its_period_while_its_sender_lives() {
        let due = |rx, last| slow_frame_due(rx, last, 0.010, 0.001);
        // Never received: not waited for.
        assert!(!due(1.0, None));
        // Just received (before the sensor frame, or a period ago): no.
        assert!(!due(1.0, Some(1.0)));
        assert!(!due(1.0, Some(0.999)));
        // Ten periods after the last one: due, with half a period of jitter.
        assert!(due(1.010, Some(1.0)));
        assert!(due(1.0096, Some(1.0)));
        assert!(!due(1.0094, Some(1.0)));
        assert!(due(1.0149, Some(1.0)));
        // Its sender gone for 1.5 cycles: no longer waited for.
        assert!(!due(1.0151, Some(1.0)));
        assert!(!due(2.0, Some(1.0)));
    }
}
