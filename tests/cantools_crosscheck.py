#!/usr/bin/env python3
"""Cross-check the Rust codec (examples/frames.rs) against python cantools.

Run from the repository root (tests/cantools_crosscheck.sh does that):
1. every frame printed by `frames encode`, classic and CAN FD, is decoded with
   cantools from config/hps.dbc and compared signal by signal with the values
   Rust encoded (tolerance: half an LSB); its format and length are the
   DBC's, its CRC (last byte) is recomputed here from the spec and its counter
   is the high nibble of the byte before;
2. frames built here with cantools (all messages, all corners, range ends and
   seeded random values; counter and CRC filled in here) are fed to
   `frames decode` (FD ones as `ID##1…`) and Rust's values compared with ours;
3. frames with a flipped bit, a wrong length, the wrong format (an FD
   message as a classic frame, a classic one as FD) or an unknown id must be
   rejected by Rust.
Prints `cantools cross-check: N passed, M failed`; exits 1 on any failure.
"""

import json
import os
import random
import subprocess
import sys

import cantools

DBC = "config/hps.dbc"
FRAMES = os.environ.get("FRAMES_BIN", "target/release/examples/frames")
E2E = ("Counter", "Crc")


def crc8_j1850(data: bytes) -> int:
    """CRC-8 SAE J1850: poly 0x1D, init 0xFF, final XOR 0xFF, MSB first."""
    crc = 0xFF
    for byte in data:
        crc ^= byte
        for _ in range(8):
            crc = ((crc << 1) ^ 0x1D) & 0xFF if crc & 0x80 else (crc << 1) & 0xFF
    return crc ^ 0xFF


def frame_crc(frame_id: int, data: bytes) -> int:
    """Spec: over the data ID (CAN ID, low byte first) and every byte but the
    last (bytes 0..6 of a classic frame)."""
    return crc8_j1850(bytes([frame_id & 0xFF, (frame_id >> 8) & 0xFF]) + bytes(data[:-1]))


def cansend(msg, data: bytes) -> str:
    """The `cansend` text of a frame: `ID#HEX`, or `ID##1HEX` for CAN FD with
    bit-rate switch."""
    sep = "##1" if msg.is_fd else "#"
    return f"{msg.frame_id:03X}{sep}{data.hex().upper()}"


assert crc8_j1850(b"123456789") == 0x4B, "python CRC reference is wrong"


class Tally:
    def __init__(self):
        self.passed = 0
        self.failed = 0

    def check(self, ok, what):
        if ok:
            self.passed += 1
        else:
            self.failed += 1
            print("FAIL:", what, file=sys.stderr)


def close(sig, a, b, lsbs=0.5):
    tol = abs(sig.scale) * lsbs * (1 + 1e-9) + 1e-12
    return abs(float(a) - float(b)) <= tol


def run_frames(mode, stdin_text=None):
    out = subprocess.run(
        [FRAMES, mode], input=stdin_text, capture_output=True, text=True, check=True
    )
    return [json.loads(line) for line in out.stdout.splitlines() if line.strip()]


def check_rust_encode(db, t):
    lines = run_frames("encode")
    t.check(len(lines) > 50, f"encode printed only {len(lines)} frames")
    seen = set()
    for rec in lines:
        fid, data = rec["id"], bytes.fromhex(rec["data"])
        msg = db.get_message_by_frame_id(fid)
        seen.add(msg.name)
        where = f"rust encode {msg.name} {rec['data']}"
        t.check(rec["name"] == msg.name, f"{where}: name {rec['name']}")
        t.check(len(data) == msg.length, f"{where}: length {len(data)} != DBC {msg.length}")
        t.check(rec["fd"] == msg.is_fd, f"{where}: fd {rec['fd']} != DBC {msg.is_fd}")
        dec = db.decode_message(fid, data, decode_choices=False, scaling=True)
        t.check(set(dec) == set(rec["signals"]), f"{where}: signal sets {sorted(dec)} vs {sorted(rec['signals'])}")
        for sig in msg.signals:
            if sig.name in rec["signals"]:
                t.check(
                    close(sig, dec[sig.name], rec["signals"][sig.name]),
                    f"{where}: {sig.name} cantools {dec[sig.name]} rust input {rec['signals'][sig.name]}",
                )
        t.check(frame_crc(fid, data) == data[-1], f"{where}: CRC {data[-1]:#x} != python {frame_crc(fid, data):#x}")
        t.check(dec["Crc"] == data[-1], f"{where}: Crc signal is not the last byte")
        t.check(dec["Counter"] == data[-2] >> 4, f"{where}: Counter is not the high nibble of byte {len(data) - 2}")
        t.check(0 <= dec["Counter"] <= 14, f"{where}: counter {dec['Counter']}")
    t.check(seen == {m.name for m in db.messages}, f"encode misses {sorted({m.name for m in db.messages} - seen)}")
    t.check(any(db.get_message_by_name(n).is_fd for n in seen), "encode printed no CAN FD frame")


def random_values(msg, rng, extreme=None):
    values = {}
    for sig in msg.signals:
        if sig.name in E2E:
            continue
        if sig.choices:
            keys = sorted(int(k) for k in sig.choices)
            v = {None: rng.choice(keys), "min": keys[0], "max": keys[-1]}[extreme]
        elif sig.length == 1:
            v = {None: rng.randint(0, 1), "min": 0, "max": 1}[extreme]
        else:
            v = {None: rng.uniform(sig.minimum, sig.maximum), "min": sig.minimum, "max": sig.maximum}[extreme]
        values[sig.name] = v
    values["Counter"] = rng.randint(0, 14)
    values["Crc"] = 0
    return values


def build_python_frames(db):
    rng = random.Random(20240611)
    frames = []
    for msg in db.messages:
        for extreme in ("min", "max"):
            frames.append((msg, random_values(msg, rng, extreme)))
        for _ in range(25):
            frames.append((msg, random_values(msg, rng)))
    out = []
    for msg, values in frames:
        data = bytearray(db.encode_message(msg.frame_id, values, scaling=True, strict=True))
        data[-1] = frame_crc(msg.frame_id, data)
        out.append((msg, values, bytes(data)))
    return out


def check_rust_decode(db, t):
    frames = build_python_frames(db)
    stdin = "".join(cansend(m, d) + "\n" for m, _, d in frames)
    results = run_frames("decode", stdin)
    t.check(len(results) == len(frames), f"decode returned {len(results)} lines for {len(frames)}")
    for (msg, values, data), rec in zip(frames, results):
        where = f"rust decode {msg.name} {data.hex()}"
        if "error" in rec:
            t.check(False, f"{where}: rejected: {rec['error']}")
            continue
        t.check(rec["name"] == msg.name and rec["id"] == msg.frame_id, f"{where}: got {rec['name']}")
        dec = db.decode_message(msg.frame_id, data, decode_choices=False, scaling=True)
        values = dict(values, Crc=data[-1])
        for sig in msg.signals:
            got = rec["signals"].get(sig.name)
            if got is None:
                t.check(False, f"{where}: {sig.name} missing in rust output")
                continue
            t.check(close(sig, got, dec[sig.name], lsbs=1e-6), f"{where}: {sig.name} rust {got} cantools {dec[sig.name]}")
            t.check(close(sig, got, values[sig.name]), f"{where}: {sig.name} rust {got} sent {values[sig.name]}")
        t.check(set(rec["signals"]) == {s.name for s in msg.signals}, f"{where}: extra signals {sorted(rec['signals'])}")


def check_rust_rejects(db, t):
    rng = random.Random(7)
    frames = build_python_frames(db)[:: 9]
    lines, want = [], []
    fd_lengths = (0, 1, 2, 3, 4, 5, 6, 7, 8, 12, 16, 20, 24, 32, 48, 64)
    for msg, _, data in frames:
        bit = rng.randrange(8 * len(data))
        bad = bytearray(data)
        bad[bit // 8] ^= 1 << (bit % 8)
        lines.append(cansend(msg, bad))
        want.append(("crc", f"{msg.name} bit {bit} flipped"))
        crc_bit = bytearray(data)
        crc_bit[-1] ^= 1 << rng.randrange(8)
        lines.append(cansend(msg, crc_bit))
        want.append(("crc", f"{msg.name} CRC bit flipped"))
        if msg.is_fd:
            # Another FD length, and the first 8 bytes as a classic frame.
            other = rng.choice([n for n in fd_lengths if n != len(data)])
            lines.append(cansend(msg, (data + bytes(64))[:other]))
            want.append(("length", f"{msg.name} {other} bytes"))
            lines.append(f"{msg.frame_id:03X}#{data[:8].hex()}")
            want.append(("classic can frame, expected can fd", f"{msg.name} as a classic frame"))
        else:
            lines.append(cansend(msg, data[:7]))
            want.append(("length", f"{msg.name} 7 bytes"))
            lines.append(f"{msg.frame_id:03X}##1{data.hex()}")
            want.append(("can fd frame, expected classic can", f"{msg.name} as an FD frame"))
    lines.append(f"7FF#{frames[0][2][:8].hex()}")
    want.append(("unknown", "unknown id 0x7FF"))
    results = run_frames("decode", "\n".join(lines) + "\n")
    t.check(len(results) == len(want), f"reject: {len(results)} lines for {len(want)}")
    for rec, (word, what) in zip(results, want):
        err = rec.get("error", "")
        t.check(word in err.lower(), f"rust accepted or misclassified ({what}): {rec}")


def main():
    db = cantools.database.load_file(DBC)
    t = Tally()
    check_rust_encode(db, t)
    check_rust_decode(db, t)
    check_rust_rejects(db, t)
    print(f"cantools cross-check: {t.passed} passed, {t.failed} failed")
    return 1 if t.failed else 0


if __name__ == "__main__":
    sys.exit(main())
