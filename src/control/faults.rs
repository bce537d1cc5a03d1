//! Fault memory: every fault latched with its reason, cleared by one rule.
//!
//! Each control instant the core reports which fault *conditions* are present
//! ([`FaultMemory::update`]). A condition that appears latches its fault: the
//! record keeps the reason of its first occurrence, when it was first and last
//! seen, and how many times it appeared. A latched fault stays latched (and in
//! the status frame) while its condition lasts and **clears once the condition
//! has been absent for `clear_after_s`** (a healing time, AUTOSAR DEM style),
//! so even a one-frame event such as a bad CRC is on the bus for that long,
//! in every status frame meanwhile. Latching and clearing are reported as
//! [`FaultEvent`]s for the shell to log. The latch is diagnostic: the
//! supervisor gates the valve on the live conditions, so a plant that comes
//! back is driven again at once while its earlier timeout is still on record.
//!
//! Fixed-size and allocation-free: one slot per fault bit, a bounded event
//! queue (a full queue drops the oldest events and counts them).
use crate::protocol::Faults;

/// Which check rejected a frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Rejection {
    /// CRC mismatch.
    Crc,
    /// Wrong payload length for the ID.
    Length,
    /// Alive counter repeated (stale data).
    CounterRepeat,
    /// Alive counter jumped (frames lost) or carried the never-sent 15.
    CounterJump,
    /// A valid bit cleared or an undecodable enum.
    InvalidSignal,
    /// Stroke out of range or changing faster than the strut can.
    Implausible,
}

/// Why a fault latched: what was seen at its first occurrence.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Reason {
    /// Sensor data too old to drive the valve: the age of the last valid
    /// frame, s (`None`: no valid frame yet).
    SensorAge(Option<f64>),
    /// The last sensor frame was rejected, and why.
    SensorRejected(Rejection),
    /// Strut pressures missing: the age of the last valid frame, s.
    PressureAge(Option<f64>),
    /// Cycle overruns: the total count when it latched.
    Overruns(u32),
    /// A valve command for our corner from another sender, on this ID.
    ForeignCommand(u32),
    /// The CAN interface was down, gone or bus-off.
    Bus,
    /// A frame of ours failed an E2E check: its ID and the check.
    E2e(u32, Rejection),
}

/// One latched fault.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FaultRecord {
    /// The fault bit.
    pub fault: Faults,
    /// Reason at the first occurrence.
    pub reason: Reason,
    /// When the condition first appeared, s.
    pub first_s: f64,
    /// When the condition was last present, s.
    pub last_s: f64,
    /// Times the condition appeared (rising edges) while latched.
    pub occurrences: u32,
    /// Whether the condition is present now.
    pub present: bool,
}

/// A change of the fault memory, for the log.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum FaultEvent {
    /// A fault latched.
    Latched(FaultRecord),
    /// A fault cleared at `cleared_s` after `clear_after_s` without its
    /// condition; the record as it was.
    Cleared {
        /// The record before clearing.
        record: FaultRecord,
        /// When it cleared, s.
        cleared_s: f64,
    },
}

/// The bits in slot order.
const SLOTS: [Faults; 7] = Faults::EACH;
const EVENT_QUEUE: usize = 16;

/// The fault memory. See the module doc.
#[derive(Debug, Clone)]
pub struct FaultMemory {
    clear_after_s: f64,
    records: [Option<FaultRecord>; SLOTS.len()],
    events: [Option<FaultEvent>; EVENT_QUEUE],
    head: usize,
    len: usize,
    dropped_events: u64,
}

impl FaultMemory {
    /// Empty memory; a fault clears `clear_after_s` after its condition went.
    pub fn new(clear_after_s: f64) -> Self {
        Self {
            clear_after_s,
            records: [None; SLOTS.len()],
            events: [None; EVENT_QUEUE],
            head: 0,
            len: 0,
            dropped_events: 0,
        }
    }

    /// A new healing time, from the next update on.
    pub fn set_clear_after_s(&mut self, clear_after_s: f64) {
        self.clear_after_s = clear_after_s;
    }

    /// At `now_s` the conditions `present` hold; `reason` gives the reason
    /// of each (asked only for a fault that latches now).
    pub fn update(&mut self, now_s: f64, present: Faults, reason: impl Fn(Faults) -> Reason) {
        for (slot, &bit) in SLOTS.iter().enumerate() {
            let here = present.contains(bit);
            match (&mut self.records[slot], here) {
                (None, true) => {
                    let r = FaultRecord {
                        fault: bit,
                        reason: reason(bit),
                        first_s: now_s,
                        last_s: now_s,
                        occurrences: 1,
                        present: true,
                    };
                    self.records[slot] = Some(r);
                    self.push(FaultEvent::Latched(r));
                }
                (Some(r), true) => {
                    if !r.present {
                        r.occurrences = r.occurrences.saturating_add(1);
                    }
                    r.present = true;
                    r.last_s = now_s;
                }
                (Some(r), false) => {
                    r.present = false;
                    if now_s - r.last_s >= self.clear_after_s {
                        let record = *r;
                        self.records[slot] = None;
                        self.push(FaultEvent::Cleared {
                            record,
                            cleared_s: now_s,
                        });
                    }
                }
                (None, false) => {}
            }
        }
    }

    /// The latched faults (what the status frame carries).
    pub fn latched(&self) -> Faults {
        let mut f = Faults::empty();
        for r in self.records.iter().flatten() {
            f.insert(r.fault);
        }
        f
    }

    /// The record of a latched fault.
    pub fn record(&self, fault: Faults) -> Option<&FaultRecord> {
        self.records.iter().flatten().find(|r| r.fault == fault)
    }

    /// The next event not yet taken, oldest first.
    pub fn pop_event(&mut self) -> Option<FaultEvent> {
        if self.len == 0 {
            return None;
        }
        let e = self.events[self.head].take();
        self.head = (self.head + 1) % EVENT_QUEUE;
        self.len -= 1;
        e
    }

    /// Events dropped because nobody took them in time.
    pub fn dropped_events(&self) -> u64 {
        self.dropped_events
    }

    fn push(&mut self, e: FaultEvent) {
        if self.len == EVENT_QUEUE {
            self.head = (self.head + 1) % EVENT_QUEUE;
            self.len -= 1;
            self.dropped_events += 1;
        }
        self.events[(self.head + self.len) % EVENT_QUEUE] = Some(e);
        self.len += 1;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn reason(f: Faults) -> Reason {
        if f == Faults::E2E {
            Reason::E2e(0x100, Rejection::Crc)
        } else {
            Reason::Bus
        }
    }

    #[test]
    fn a_one_tick_event_stays_latched_for_the_healing_time() {
        let mut m = FaultMemory::new(1.0);
        m.update(0.0, Faults::empty(), reason);
        assert_eq!(m.pop_event(), None);
        m.update(0.001, Faults::E2E, reason);
        let Some(FaultEvent::Latched(r)) = m.pop_event() else {
            panic!("no latch event")
        };
        assert_eq!(r.reason, Reason::E2e(0x100, Rejection::Crc));
        assert_eq!(r.first_s, 0.001);
        for k in 2..1000 {
            m.update(k as f64 * 1e-3, Faults::empty(), reason);
            assert!(m.latched().contains(Faults::E2E), "cleared early at {k}");
        }
        assert_eq!(m.pop_event(), None);
        m.update(1.002, Faults::empty(), reason);
        assert!(m.latched().is_empty());
        match m.pop_event() {
            Some(FaultEvent::Cleared { record, cleared_s }) => {
                assert_eq!(record.fault, Faults::E2E);
                assert_eq!(cleared_s, 1.002);
            }
            e => panic!("expected a clear, got {e:?}"),
        }
    }

    #[test]
    fn a_recurring_condition_restarts_the_healing_time_and_counts() {
        let mut m = FaultMemory::new(0.5);
        m.update(0.0, Faults::BUS_ERROR, reason);
        m.update(0.1, Faults::empty(), reason);
        m.update(0.4, Faults::BUS_ERROR, reason);
        m.update(0.41, Faults::BUS_ERROR, reason);
        m.update(0.8, Faults::empty(), reason);
        let r = *m.record(Faults::BUS_ERROR).expect("still latched");
        assert_eq!(r.occurrences, 2);
        assert_eq!(r.first_s, 0.0);
        assert_eq!(r.last_s, 0.41);
        assert!(!r.present);
        m.update(0.9, Faults::empty(), reason);
        assert!(m.latched().contains(Faults::BUS_ERROR), "0.49 s after");
        m.update(0.91, Faults::empty(), reason);
        assert!(m.latched().is_empty(), "0.5 s after");
    }

    /// The time an event happened at: its latch or its clear.
    fn stamp_s(e: Option<FaultEvent>) -> Option<f64> {
        match e? {
            FaultEvent::Latched(r) => Some(r.first_s),
            FaultEvent::Cleared { cleared_s, .. } => Some(cleared_s),
        }
    }

    /// One event at each whole second of `from_s..to_s`: with no healing
    /// time, the E2E fault latches at even and clears at odd seconds.
    fn one_event_a_second(m: &mut FaultMemory, from_s: u32, to_s: u32) {
        for k in from_s..to_s {
            let f = if k % 2 == 0 {
                Faults::E2E
            } else {
                Faults::empty()
            };
            m.update(f64::from(k), f, reason);
        }
    }

    #[test]
    fn a_full_event_queue_drops_the_oldest_and_keeps_the_rest_in_order() {
        let mut m = FaultMemory::new(0.0);
        // 20 events into 16 slots: the first 4 are dropped.
        one_event_a_second(&mut m, 0, 20);
        assert_eq!(m.dropped_events(), 4);
        for k in 4..20 {
            assert_eq!(stamp_s(m.pop_event()), Some(f64::from(k)));
        }
        assert_eq!(m.pop_event(), None);
        // Drained, the queue takes events again (and drops none).
        one_event_a_second(&mut m, 20, 22);
        assert_eq!(stamp_s(m.pop_event()), Some(20.0));
        assert_eq!(stamp_s(m.pop_event()), Some(21.0));
        assert_eq!(m.pop_event(), None);
        assert_eq!(m.dropped_events(), 4);
    }

    #[test]
    fn the_event_queue_wraps_around_without_losing_or_reordering() {
        let mut m = FaultMemory::new(0.0);
        one_event_a_second(&mut m, 0, 10);
        for k in 0..6 {
            assert_eq!(stamp_s(m.pop_event()), Some(f64::from(k)));
        }
        // 4 queued from slot 6 on, 10 more: the last ones wrap to slot 0.
        one_event_a_second(&mut m, 10, 20);
        for k in 6..20 {
            assert_eq!(stamp_s(m.pop_event()), Some(f64::from(k)));
        }
        assert_eq!(m.pop_event(), None);
        assert_eq!(m.dropped_events(), 0);
    }

    #[test]
    fn occurrences_count_the_appearances_not_the_ticks_present() {
        let asked = std::cell::Cell::new(0);
        let counting = |f| {
            asked.set(asked.get() + 1);
            reason(f)
        };
        let mut m = FaultMemory::new(1.0);
        for k in 0..4 {
            m.update(f64::from(k) * 0.01, Faults::OVERRUN, counting);
        }
        assert_eq!(m.record(Faults::OVERRUN).map(|r| r.occurrences), Some(1));
        m.update(0.04, Faults::empty(), counting);
        m.update(0.05, Faults::OVERRUN, counting);
        m.update(0.06, Faults::OVERRUN, counting);
        m.update(0.07, Faults::empty(), counting);
        m.update(0.08, Faults::OVERRUN, counting);
        let r = *m.record(Faults::OVERRUN).expect("latched");
        assert_eq!(r.occurrences, 3);
        assert_eq!((r.first_s, r.last_s, r.present), (0.0, 0.08, true));
        // The reason is the first occurrence's: asked once, at the latch.
        assert_eq!(asked.get(), 1);
    }

    #[test]
    fn a_new_healing_time_applies_to_the_faults_already_latched() {
        let mut m = FaultMemory::new(1.0);
        m.update(0.0, Faults::BUS_ERROR, reason);
        m.update(0.1, Faults::empty(), reason);
        m.set_clear_after_s(0.2);
        m.update(0.15, Faults::empty(), reason);
        assert!(m.latched().contains(Faults::BUS_ERROR), "0.15 s after");
        m.update(0.2, Faults::empty(), reason);
        assert!(m.latched().is_empty(), "0.2 s after, not 1 s");
        // And a longer one holds a later fault longer.
        m.set_clear_after_s(2.0);
        m.update(1.0, Faults::BUS_ERROR, reason);
        m.update(2.5, Faults::empty(), reason);
        assert!(m.latched().contains(Faults::BUS_ERROR), "1.5 s after");
        m.update(3.0, Faults::empty(), reason);
        assert!(m.latched().is_empty(), "2 s after");
    }
}
