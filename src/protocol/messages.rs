//! Typed protocol messages in SI units, and their CAN identifiers.
//!
//! These are the values the rest of the daemon works with. Scaling to and from
//! raw CAN values happens only in the codec ([`super::encode`],
//! [`super::decode`]); nothing here knows about bits or bytes.
//!
//! # Identifiers
//! Identifiers are given by constants. Per-corner messages use
//! `BASE + corner index` (see [`Corner`]); [`Message::id`] computes the
//! identifier of a message value and [`identify`] maps an identifier back to
//! its [`MessageKind`] and corner.
//!
//! # Classic and FD
//! The one-corner setup uses the classic 8-byte messages (`CornerSensors`,
//! `StrutPressures`, `ValveCommand`, `ControllerStatus`, `RideRequest`). The
//! full car uses the CAN FD messages: [`SensorGroup`] (`FdSensors`, all
//! corners with their pressures at the control rate), the four
//! [`ValveCommand`]s in one `ValveCommands` frame, [`VehicleDynamics`] from
//! the vehicle and [`FullCarStatus`]. `RideRequest` serves both. Which frame
//! carries which corner is the protocol's business: the controller sees
//! per-corner arrays.

/// Base identifier of `CornerSensors0..3` (sensor ECU → daemon, 1 kHz).
pub const ID_CORNER_SENSORS_BASE: u32 = 0x100;
/// Base identifier of `StrutPressures0..3` (sensor ECU → daemon, 100 Hz).
pub const ID_STRUT_PRESSURES_BASE: u32 = 0x120;
/// Base identifier of `ValveCommand0..3` (daemon → valve driver, 1 kHz).
pub const ID_VALVE_COMMAND_BASE: u32 = 0x0A0;
/// Identifier of `ControllerStatus` (daemon → bus, 10 Hz).
pub const ID_CONTROLLER_STATUS: u32 = 0x300;
/// Identifier of `RideRequest` (vehicle → daemon, 10 Hz, optional).
pub const ID_RIDE_REQUEST: u32 = 0x200;
/// Identifier of `FdSensors` (CAN FD; sensor ECU → daemon, 1 kHz): the
/// sensors and pressures of all four corners.
pub const ID_FD_SENSORS: u32 = 0x110;
/// Identifier of `ValveCommands` (CAN FD; daemon → valve drivers, 1 kHz):
/// the commands of all four corners.
pub const ID_VALVE_COMMANDS: u32 = 0x0B0;
/// Identifier of `VehicleDynamics` (CAN FD; vehicle → daemon, 100 Hz).
pub const ID_VEHICLE_DYNAMICS: u32 = 0x210;
/// Identifier of `FullCarStatus` (CAN FD; daemon → bus, 10 Hz and on
/// change).
pub const ID_FULL_CAR_STATUS: u32 = 0x310;

/// A wheel corner. The discriminant is the offset added to a per-corner base
/// identifier. A quarter car uses [`Corner::FrontLeft`].
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Corner {
    /// Corner 0.
    #[default]
    FrontLeft = 0,
    /// Corner 1.
    FrontRight = 1,
    /// Corner 2.
    RearLeft = 2,
    /// Corner 3.
    RearRight = 3,
}

impl Corner {
    /// All corners in index order.
    pub const ALL: [Corner; 4] = [
        Corner::FrontLeft,
        Corner::FrontRight,
        Corner::RearLeft,
        Corner::RearRight,
    ];

    /// Index 0..=3 (also the identifier offset).
    pub const fn index(self) -> usize {
        self as usize
    }

    /// The corner with index `i`, or `None` if `i > 3`.
    pub const fn from_index(i: usize) -> Option<Corner> {
        match i {
            0 => Some(Corner::FrontLeft),
            1 => Some(Corner::FrontRight),
            2 => Some(Corner::RearLeft),
            3 => Some(Corner::RearRight),
            _ => None,
        }
    }
}

/// Measurements of one corner, sent by the sensor ECU at the control rate.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CornerSensors {
    /// Body vertical acceleration above the strut, m/s², positive up.
    /// Wire range ±32.767 at 0.001.
    pub body_accel_m_s2: f64,
    /// Wheel (unsprung mass) vertical acceleration, m/s², positive up.
    /// Wire range ±327.67 at 0.01.
    pub wheel_accel_m_s2: f64,
    /// Strut stroke (displacement from the nominal position), m, positive
    /// extension. Wire range ±0.32767 at 1e-5.
    pub stroke_m: f64,
    /// `body_accel_m_s2` is a valid measurement.
    pub body_accel_valid: bool,
    /// `wheel_accel_m_s2` is a valid measurement.
    pub wheel_accel_valid: bool,
    /// `stroke_m` is a valid measurement.
    pub stroke_valid: bool,
}

/// Chamber pressures of one strut, sent by the sensor ECU at 100 Hz.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StrutPressures {
    /// Chamber B pressure, Pa (absolute). Wire range 0..=655.35 bar at
    /// 0.01 bar (1 bar = 1e5 Pa).
    pub p_b_pa: f64,
    /// Chamber A pressure, Pa (absolute). Same range as `p_b_pa`.
    pub p_a_pa: f64,
    /// `p_b_pa` is a valid measurement.
    pub p_b_valid: bool,
    /// `p_a_pa` is a valid measurement.
    pub p_a_valid: bool,
}

/// Operating mode of a servo valve.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum ValveMode {
    /// Spool held at neutral (fail-safe); the spool command is ignored.
    Neutral = 0,
    /// The valve follows the spool command.
    Active = 1,
}

impl ValveMode {
    /// The mode with wire value `raw`, if any.
    pub const fn from_raw(raw: u64) -> Option<Self> {
        match raw {
            0 => Some(Self::Neutral),
            1 => Some(Self::Active),
            _ => None,
        }
    }
}

/// Command to the valve driver of one corner, sent at the control rate.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ValveCommand {
    /// Normalised spool position command, −1..=1 (sign: positive fills
    /// chamber A). Wire resolution 1/32767.
    pub spool: f64,
    /// Valve mode.
    pub mode: ValveMode,
}

/// State of the controller's supervisor.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum ControllerState {
    /// Starting up; no actuator command yet.
    Init = 0,
    /// Closed-loop control.
    Active = 1,
    /// A fault forced the valves to neutral.
    FailSafe = 2,
    /// Orderly shutdown in progress.
    Stopping = 3,
}

impl ControllerState {
    /// The state with wire value `raw`, if any.
    pub const fn from_raw(raw: u64) -> Option<Self> {
        match raw {
            0 => Some(Self::Init),
            1 => Some(Self::Active),
            2 => Some(Self::FailSafe),
            3 => Some(Self::Stopping),
            _ => None,
        }
    }
}

/// Set of fault bits reported in [`ControllerStatus`].
///
/// Bit `k` of the newtype travels in DBC start bit `8 + k`. Only the seven
/// defined bits ([`Faults::ALL`]) are on the wire; other bits are dropped by
/// the encoder.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub struct Faults(pub u16);

impl Faults {
    /// A corner sensor frame was missing for longer than the timeout.
    pub const SENSOR_TIMEOUT: Faults = Faults(1 << 0);
    /// A sensor reported an invalid measurement.
    pub const SENSOR_INVALID: Faults = Faults(1 << 1);
    /// A pressure frame was missing for longer than the timeout.
    pub const PRESSURE_TIMEOUT: Faults = Faults(1 << 2);
    /// The control cycle missed its deadline.
    pub const OVERRUN: Faults = Faults(1 << 3);
    /// A frame with one of our own identifiers came from another sender.
    pub const FOREIGN_SENDER: Faults = Faults(1 << 4);
    /// The CAN controller reported an error (bus-off, error passive, …).
    pub const BUS_ERROR: Faults = Faults(1 << 5);
    /// E2E protection failed (CRC, counter or length).
    pub const E2E: Faults = Faults(1 << 6);
    /// Every defined fault bit.
    pub const ALL: Faults = Faults(0x7F);
    /// Each defined fault bit on its own, in bit order.
    pub const EACH: [Faults; 7] = [
        Faults::SENSOR_TIMEOUT,
        Faults::SENSOR_INVALID,
        Faults::PRESSURE_TIMEOUT,
        Faults::OVERRUN,
        Faults::FOREIGN_SENDER,
        Faults::BUS_ERROR,
        Faults::E2E,
    ];

    /// No fault.
    pub const fn empty() -> Self {
        Faults(0)
    }

    /// The raw bits.
    pub const fn bits(self) -> u16 {
        self.0
    }

    /// True if every bit of `other` is set in `self`.
    pub const fn contains(self, other: Faults) -> bool {
        self.0 & other.0 == other.0
    }

    /// Sets the bits of `other`.
    pub fn insert(&mut self, other: Faults) {
        self.0 |= other.0;
    }

    /// Clears the bits of `other`.
    pub fn remove(&mut self, other: Faults) {
        self.0 &= !other.0;
    }

    /// True if no bit is set.
    pub const fn is_empty(self) -> bool {
        self.0 == 0
    }

    /// The DBC signal name of a single defined bit (`FaultSensorTimeout`…,
    /// from the `ControllerStatus` layout), `"Faults"` for any other value.
    pub fn name(self) -> &'static str {
        if self.0.count_ones() == 1 && self.0 & Self::ALL.0 != 0 {
            super::layout::CONTROLLER_STATUS[1 + self.0.trailing_zeros() as usize].name
        } else {
            "Faults"
        }
    }
}

/// Health report of the daemon, sent at 10 Hz.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ControllerStatus {
    /// Supervisor state.
    pub state: ControllerState,
    /// Active faults.
    pub faults: Faults,
    /// Number of missed cycle deadlines (saturating at 65535 on the wire).
    pub overruns: u16,
    /// Worst lateness of a cycle start in the last window, s, ≥ 0.
    /// Wire range 0..=0.065535 at 1e-6.
    pub worst_period_error_s: f64,
}

/// Ride mode requested by the vehicle.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum RideMode {
    /// The daemon's configured default.
    Default = 0,
    /// Height levelling only.
    Levelling = 1,
    /// Comfort (body isolation).
    Comfort = 2,
}

impl RideMode {
    /// The mode with wire value `raw`, if any.
    pub const fn from_raw(raw: u64) -> Option<Self> {
        match raw {
            0 => Some(Self::Default),
            1 => Some(Self::Levelling),
            2 => Some(Self::Comfort),
            _ => None,
        }
    }
}

/// Request from the vehicle, 10 Hz; optional on the bus.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RideRequest {
    /// Ride-height offset from the nominal height, m, positive up.
    /// Wire range ±0.32767 at 1e-5 (DBC range ±0.1).
    pub ride_height_offset_m: f64,
    /// Requested ride mode.
    pub mode: RideMode,
}

/// One corner's measurements in the full car's sensor frame, SI units.
/// Ranges and resolutions as in [`CornerSensors`] and [`StrutPressures`].
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct CornerSample {
    /// Strut stroke from the nominal position, m, positive extension.
    pub stroke_m: f64,
    /// Body vertical acceleration above the strut, m/s², positive up.
    pub body_accel_m_s2: f64,
    /// Wheel vertical acceleration, m/s², positive up.
    pub wheel_accel_m_s2: f64,
    /// Chamber A pressure, Pa (absolute), 0..=655.35 bar at 0.01 bar.
    pub p_a_pa: f64,
    /// Chamber B pressure, Pa (absolute), same range.
    pub p_b_pa: f64,
    /// `stroke_m` is a valid measurement.
    pub stroke_valid: bool,
    /// `body_accel_m_s2` is a valid measurement.
    pub body_accel_valid: bool,
    /// `wheel_accel_m_s2` is a valid measurement.
    pub wheel_accel_valid: bool,
    /// `p_a_pa` and `p_b_pa` are valid measurements.
    pub pressures_valid: bool,
}

/// The corners one sensor frame carries: `samples[i]` is corner
/// `first + i` for `i < count`; entries from `count` on are unused.
///
/// The full car's layout (`FdSensors`) carries all four corners, so a
/// decoded group is `first = FrontLeft, count = 4`. Encoding a smaller
/// group sends the corners outside it as invalid (all valid bits clear).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct SensorGroup {
    /// The first corner carried.
    pub first: Corner,
    /// How many corners, from `first` on in index order, 0..=4.
    pub count: u8,
    /// The samples, `samples[i]` of corner `first.index() + i`.
    pub samples: [CornerSample; 4],
}

impl SensorGroup {
    /// All four corners, `samples[i]` of corner `i`.
    pub const fn all(samples: [CornerSample; 4]) -> Self {
        Self {
            first: Corner::FrontLeft,
            count: 4,
            samples,
        }
    }

    /// The sample of corner `c`, if the group carries it.
    pub fn get(&self, c: Corner) -> Option<&CornerSample> {
        let i = c.index().checked_sub(self.first.index())?;
        (i < usize::from(self.count.min(4))).then(|| &self.samples[i])
    }
}

/// Vehicle motion from the vehicle's bus, 100 Hz (ISO 8855 axes: x forward,
/// y left, z up).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct VehicleDynamics {
    /// Longitudinal acceleration, m/s², positive forward (braking < 0).
    /// Wire range ±32.767 at 0.001.
    pub a_x_m_s2: f64,
    /// Lateral acceleration, m/s², positive to the left (a left turn > 0).
    /// Wire range ±32.767 at 0.001.
    pub a_y_m_s2: f64,
    /// Yaw rate about z, rad/s, positive turning left. Wire range ±3.2767 at
    /// 1e-4.
    pub yaw_rate_rad_s: f64,
    /// Vehicle speed over ground, m/s, ≥ 0. Wire range 0..=655.35 at 0.01.
    pub speed_m_s: f64,
    /// `a_x_m_s2` is valid.
    pub a_x_valid: bool,
    /// `a_y_m_s2` is valid.
    pub a_y_valid: bool,
    /// `yaw_rate_rad_s` is valid.
    pub yaw_rate_valid: bool,
    /// `speed_m_s` is valid.
    pub speed_valid: bool,
}

/// Set of one corner's fault bits in [`FullCarStatus`]: bit `j` of corner
/// `c` travels in DBC bit `16 + 4c + j`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub struct CornerFaults(pub u8);

impl CornerFaults {
    /// This corner's sensor data was missing for longer than the timeout.
    pub const SENSOR_TIMEOUT: CornerFaults = CornerFaults(1 << 0);
    /// This corner's sensor data was invalid or implausible.
    pub const SENSOR_INVALID: CornerFaults = CornerFaults(1 << 1);
    /// This corner's pressures were missing, invalid or implausible.
    pub const PRESSURE: CornerFaults = CornerFaults(1 << 2);
    /// Each defined bit, in bit order.
    pub const EACH: [CornerFaults; 3] = [
        CornerFaults::SENSOR_TIMEOUT,
        CornerFaults::SENSOR_INVALID,
        CornerFaults::PRESSURE,
    ];

    /// True if every bit of `other` is set in `self`.
    pub const fn contains(self, other: CornerFaults) -> bool {
        self.0 & other.0 == other.0
    }
}

/// Health report of the full car's controller, 10 Hz and on change.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FullCarStatus {
    /// Supervisor state.
    pub state: ControllerState,
    /// Active faults, for the car as a whole (the seven bits of
    /// [`ControllerStatus`]).
    pub faults: Faults,
    /// Which corner a sensor or pressure fault comes from, `[corner index]`.
    pub corner_faults: [CornerFaults; 4],
    /// The feed-forward from [`VehicleDynamics`] is off (that frame lost or
    /// implausible); the car is controlled on the corners' feedback only.
    pub feed_forward_off: bool,
    /// Missed cycle deadlines (saturating at 65535 on the wire).
    pub overruns: u16,
    /// Worst lateness of a cycle start in the last window, s, ≥ 0.
    /// Wire range 0..=0.065535 at 1e-6.
    pub worst_period_error_s: f64,
}

/// The kinds of message in the protocol (one DBC message per kind and
/// corner).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum MessageKind {
    /// [`CornerSensors`], one per corner.
    CornerSensors,
    /// [`StrutPressures`], one per corner.
    StrutPressures,
    /// [`ValveCommand`], one per corner.
    ValveCommand,
    /// [`ControllerStatus`], one for the vehicle.
    ControllerStatus,
    /// [`RideRequest`], one for the vehicle.
    RideRequest,
    /// [`SensorGroup`] of all four corners (CAN FD).
    FdSensors,
    /// Four [`ValveCommand`]s (CAN FD).
    ValveCommands,
    /// [`VehicleDynamics`] (CAN FD).
    VehicleDynamics,
    /// [`FullCarStatus`] (CAN FD).
    FullCarStatus,
}

impl MessageKind {
    /// Every kind.
    pub const ALL: [MessageKind; 9] = [
        MessageKind::CornerSensors,
        MessageKind::StrutPressures,
        MessageKind::ValveCommand,
        MessageKind::ControllerStatus,
        MessageKind::RideRequest,
        MessageKind::FdSensors,
        MessageKind::ValveCommands,
        MessageKind::VehicleDynamics,
        MessageKind::FullCarStatus,
    ];

    /// Identifier of the kind (of corner 0 for per-corner kinds).
    pub const fn base_id(self) -> u32 {
        match self {
            MessageKind::CornerSensors => ID_CORNER_SENSORS_BASE,
            MessageKind::StrutPressures => ID_STRUT_PRESSURES_BASE,
            MessageKind::ValveCommand => ID_VALVE_COMMAND_BASE,
            MessageKind::ControllerStatus => ID_CONTROLLER_STATUS,
            MessageKind::RideRequest => ID_RIDE_REQUEST,
            MessageKind::FdSensors => ID_FD_SENSORS,
            MessageKind::ValveCommands => ID_VALVE_COMMANDS,
            MessageKind::VehicleDynamics => ID_VEHICLE_DYNAMICS,
            MessageKind::FullCarStatus => ID_FULL_CAR_STATUS,
        }
    }

    /// True if there is one message of this kind per corner.
    pub const fn per_corner(self) -> bool {
        matches!(
            self,
            MessageKind::CornerSensors | MessageKind::StrutPressures | MessageKind::ValveCommand
        )
    }
}

/// Any protocol message, with its corner where it has one.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Message {
    /// Sensor ECU → daemon.
    CornerSensors(Corner, CornerSensors),
    /// Sensor ECU → daemon.
    StrutPressures(Corner, StrutPressures),
    /// Daemon → valve driver.
    ValveCommand(Corner, ValveCommand),
    /// Daemon → bus.
    ControllerStatus(ControllerStatus),
    /// Vehicle → daemon.
    RideRequest(RideRequest),
    /// Sensor ECU → daemon (CAN FD): the corners' sensors and pressures.
    FdSensors(SensorGroup),
    /// Daemon → valve drivers (CAN FD): `[corner index]`.
    ValveCommands([ValveCommand; 4]),
    /// Vehicle → daemon (CAN FD).
    VehicleDynamics(VehicleDynamics),
    /// Daemon → bus (CAN FD).
    FullCarStatus(FullCarStatus),
}

impl Message {
    /// The kind of this message.
    pub const fn kind(&self) -> MessageKind {
        match self {
            Message::CornerSensors(..) => MessageKind::CornerSensors,
            Message::StrutPressures(..) => MessageKind::StrutPressures,
            Message::ValveCommand(..) => MessageKind::ValveCommand,
            Message::ControllerStatus(_) => MessageKind::ControllerStatus,
            Message::RideRequest(_) => MessageKind::RideRequest,
            Message::FdSensors(_) => MessageKind::FdSensors,
            Message::ValveCommands(_) => MessageKind::ValveCommands,
            Message::VehicleDynamics(_) => MessageKind::VehicleDynamics,
            Message::FullCarStatus(_) => MessageKind::FullCarStatus,
        }
    }

    /// The corner, for per-corner messages.
    pub const fn corner(&self) -> Option<Corner> {
        match self {
            Message::CornerSensors(c, _)
            | Message::StrutPressures(c, _)
            | Message::ValveCommand(c, _) => Some(*c),
            Message::ControllerStatus(_)
            | Message::RideRequest(_)
            | Message::FdSensors(_)
            | Message::ValveCommands(_)
            | Message::VehicleDynamics(_)
            | Message::FullCarStatus(_) => None,
        }
    }

    /// The 11-bit CAN identifier of this message.
    pub const fn id(&self) -> u32 {
        let offset = match self.corner() {
            Some(c) => c.index() as u32,
            None => 0,
        };
        self.kind().base_id() + offset
    }
}

/// The kind and corner of identifier `id`, or `None` if it is not one of
/// ours.
pub const fn identify(id: u32) -> Option<(MessageKind, Option<Corner>)> {
    let mut i = 0;
    while i < MessageKind::ALL.len() {
        let kind = MessageKind::ALL[i];
        let base = kind.base_id();
        if kind.per_corner() {
            if id >= base && id < base + 4 {
                return match Corner::from_index((id - base) as usize) {
                    Some(c) => Some((kind, Some(c))),
                    None => None,
                };
            }
        } else if id == base {
            return Some((kind, None));
        }
        i += 1;
    }
    None
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn corner_index_round_trip() {
        for (i, c) in Corner::ALL.iter().enumerate() {
            assert_eq!(c.index(), i);
            assert_eq!(Corner::from_index(i), Some(*c));
        }
        assert_eq!(Corner::from_index(4), None);
    }

    #[test]
    fn faults_set_operations() {
        let mut f = Faults::empty();
        assert!(f.is_empty());
        f.insert(Faults::OVERRUN);
        f.insert(Faults::E2E);
        assert!(f.contains(Faults::OVERRUN));
        assert!(f.contains(Faults(Faults::OVERRUN.0 | Faults::E2E.0)));
        assert!(!f.contains(Faults::BUS_ERROR));
        f.remove(Faults::OVERRUN);
        assert_eq!(f, Faults::E2E);
        assert_eq!(f.bits(), 1 << 6);
        let all = Faults::EACH;
        let union = all.iter().fold(0, |acc, f| acc | f.0);
        assert_eq!(union, Faults::ALL.0);
        for (k, f) in all.iter().enumerate() {
            assert_eq!(f.0, 1 << k);
            assert!(f.name().starts_with("Fault") && f.name() != "Faults");
        }
        let mut names: Vec<_> = all.iter().map(|f| f.name()).collect();
        names.dedup();
        assert_eq!(names.len(), 7);
        assert_eq!(Faults::ALL.name(), "Faults");
    }

    #[test]
    fn sensor_group_gives_the_corners_it_carries() {
        let mut samples = [CornerSample::default(); 4];
        for (i, s) in samples.iter_mut().enumerate() {
            s.stroke_m = i as f64;
        }
        let all = SensorGroup::all(samples);
        for c in Corner::ALL {
            assert_eq!(all.get(c).map(|s| s.stroke_m), Some(c.index() as f64));
        }
        let rear = SensorGroup {
            first: Corner::RearLeft,
            count: 2,
            samples,
        };
        assert_eq!(rear.get(Corner::FrontRight), None);
        assert_eq!(rear.get(Corner::RearLeft).map(|s| s.stroke_m), Some(0.0));
        assert_eq!(rear.get(Corner::RearRight).map(|s| s.stroke_m), Some(1.0));
        let none = SensorGroup { count: 0, ..all };
        assert_eq!(none.get(Corner::FrontLeft), None);
        assert!(CornerFaults(7).contains(CornerFaults::PRESSURE));
        assert!(!CornerFaults::SENSOR_TIMEOUT.contains(CornerFaults::SENSOR_INVALID));
    }

    #[test]
    fn ids_and_identify_agree() {
        let cs = CornerSensors {
            body_accel_m_s2: 0.0,
            wheel_accel_m_s2: 0.0,
            stroke_m: 0.0,
            body_accel_valid: true,
            wheel_accel_valid: true,
            stroke_valid: true,
        };
        assert_eq!(Message::CornerSensors(Corner::RearRight, cs).id(), 0x103);
        for kind in MessageKind::ALL {
            if kind.per_corner() {
                for c in Corner::ALL {
                    let id = kind.base_id() + c.index() as u32;
                    assert_eq!(identify(id), Some((kind, Some(c))));
                }
                assert_eq!(identify(kind.base_id() + 4), None);
            } else {
                assert_eq!(identify(kind.base_id()), Some((kind, None)));
                assert_eq!(identify(kind.base_id() + 1), None);
            }
        }
        assert_eq!(identify(0x110), Some((MessageKind::FdSensors, None)));
        assert_eq!(identify(0x0B0), Some((MessageKind::ValveCommands, None)));
        let mut ids: Vec<u32> = MessageKind::ALL
            .iter()
            .flat_map(|k| {
                let n = if k.per_corner() { 4 } else { 1 };
                (0..n).map(move |c| k.base_id() + c)
            })
            .collect();
        ids.sort_unstable();
        ids.dedup();
        assert_eq!(ids.len(), 4 * 3 + 6, "no identifier is used twice");
        assert_eq!(identify(0), None);
        assert_eq!(identify(u32::MAX), None);
    }
}
