"""An independent E2E receiver for candump -L logs, written again from the
protocol's documentation (not from the Rust code), for the HIL checks.

    parse_frames(path)     (time, id, data, fd) of every data frame with a
                           standard ID: `ID#DATA` (classic) and
                           `ID##<flags>DATA` (CAN FD)
    crc8_j1850(id, data)   CRC-8 SAE J1850 (poly 0x1D, init 0xFF, final XOR
                           0xFF) over the 2-byte ID, low byte first, and data
    crc_ok(id, frame)      the CRC in the frame's last byte is right for the
                           rest (every frame of n bytes: CRC in byte n-1)
    counter_of(frame)      the alive counter, the high nibble of byte n-2
    E2eRx(max_jump)        the receiver rule of the counter (hpsd's)
    FD_LENGTHS             the full car's FD messages and their lengths
"""
import re

# The full car's CAN FD messages: ID -> (name, length in bytes).
FD_LENGTHS = {
    0x110: ("FdSensors", 48),
    0x0B0: ("ValveCommands", 12),
    0x210: ("VehicleDynamics", 12),
    0x310: ("FullCarStatus", 12),
}

_LINE = re.compile(r"\((\d+\.\d+)\)\s+\S+\s+([0-9A-Fa-f]{3})#(#[0-9A-Fa-f])?([0-9A-Fa-f]*)\s*$")


def parse_frames(path):
    """(time, id, data, fd) of each standard-ID data frame of the log; the
    lines that are none (remote, error, extended) are skipped."""
    frames = []
    with open(path) as fh:
        for line in fh:
            m = _LINE.match(line.strip())
            if m:
                frames.append((float(m.group(1)), int(m.group(2), 16), bytes.fromhex(m.group(4)),
                               m.group(3) is not None))
    return frames


def crc8_j1850(data_id, payload):
    crc = 0xFF
    for b in data_id.to_bytes(2, "little") + bytes(payload):
        crc ^= b
        for _ in range(8):
            crc = ((crc << 1) ^ 0x1D) & 0xFF if crc & 0x80 else (crc << 1) & 0xFF
    return crc ^ 0xFF


def crc_ok(data_id, data):
    return len(data) >= 2 and crc8_j1850(data_id, data[:-1]) == data[-1]


def counter_of(data):
    return data[-2] >> 4


class E2eRx:
    """The receiver rule of the counter, written again from its documentation."""

    def __init__(self, max_jump):
        self.max_jump, self.last, self.candidate = max(1, min(14, max_jump)), None, None

    def follows(self, counter, ref):
        d = (counter - ref) % 15
        return 0 < d <= self.max_jump

    def check(self, counter):
        if counter > 14:
            return "invalid"
        if self.last is None:
            self.last = counter
            return None
        if counter == self.last:
            return "counter_repeats"
        if self.follows(counter, self.last) or (self.candidate is not None and self.follows(counter, self.candidate)):
            self.last, self.candidate = counter, None
            return None
        self.candidate = counter
        return "counter_jumps"
