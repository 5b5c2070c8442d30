#!/usr/bin/env python3
"""Write the seed corpora of the packet, pipeline and filter fuzz harnesses (tests/fuzz/corpus/).

Seeds are well formed, so that the fuzzer starts deep:
  packets/   a split prefix (byte m, then m 16-bit offsets) and a stream of real telecommand
             packets (ASM, CCSDS header, payload, CRC-16/CCITT-FALSE), some with garbage,
             a corrupted CRC or a truncated tail between them;
  pipeline/  byte strings that fuzz_pipeline.cpp decodes into CONFIGURE + a run of good FRAMEs
             (and RESET / SET_MODE / REQUEST_HK), written against its decoder;
  filter/    byte strings that fuzz_filter.cpp decodes into a started filter and runs of
             predict / bearing / stereo calls near the prediction (and bad times, zero disparity).
Deterministic: run `python3 tests/fuzz/make_seeds.py` and commit the files it writes.
"""
import binascii
import random
import struct
from pathlib import Path

HERE = Path(__file__).resolve().parent
ASM = bytes([0x1A, 0xCF, 0xFC, 0x1D])


def crc16(data: bytes) -> int:
    """CRC-16/CCITT-FALSE (poly 0x1021, init 0xFFFF): binascii.crc_hqx with 0xFFFF."""
    return binascii.crc_hqx(data, 0xFFFF)


def tc(apid: int, seq: int, payload: bytes) -> bytes:
    """One telecommand, ASM first (docs/packets.md): version 0, type 1, unsegmented."""
    data_length = len(payload) + 2 - 1
    hdr = struct.pack(">HHH", (1 << 12) | apid, (3 << 14) | seq, data_length)
    body = hdr + payload
    return ASM + body + struct.pack(">H", crc16(body))


def configure(seed: int = 5) -> bytes:
    p = struct.pack(">dddd", 6909.0, 1024.0, 1024.0, 0.3)
    p += bytes([0, 1, 1, 1]) + struct.pack(">IIIII", 3, 500, 6, 20, 40)
    p += struct.pack(">ddddd", 0.999, 0.4, 0.1, 0.7, 0.9) + struct.pack(">Q", seed)
    p += struct.pack(">dd", 0.1, 3.0) + struct.pack(">HH", 0, 80) + struct.pack(">d", 0.75)
    assert len(p) == 132
    return tc(0x010, 0, p)


def frame(rng: random.Random, seq: int, t_s: float, rows: int) -> bytes:
    p = struct.pack(">IdHH", seq, t_s, rows, 0)
    for _ in range(rows):  # plausible pixel rows (the framer does not look inside)
        u, v, d = rng.uniform(900, 1100), rng.uniform(900, 1100), rng.uniform(50, 250)
        p += struct.pack(">8d", u, v, u - d, v, u + 1, v, u + 1 - d, v)
    return tc(0x020, seq, p)


def packets_seeds():
    rng = random.Random(10)
    streams = {
        "configure-frames": configure() + frame(rng, 0, 0.1, 3) + frame(rng, 1, 0.2, 5),
        "all-commands": configure() + tc(0x011, 0, b"") + tc(0x012, 0, b"\x01") + tc(0x013, 0, b"")
        + frame(rng, 0, 0.1, 2),
        "garbage-between": b"junk\x1a\xcf" + tc(0x011, 0, b"") + b"\x1a\xcf\xfc\x00more" + tc(0x012, 1, b"\x02"),
        "bad-crc": (lambda s: s[:-1] + bytes([s[-1] ^ 0xFF]))(frame(rng, 0, 0.1, 2)) + tc(0x011, 1, b""),
        "truncated": frame(rng, 0, 0.1, 4)[:70] + tc(0x013, 0, b"") + frame(rng, 1, 0.2, 1)[:30],
        "unknown-apid": tc(0x055, 0, b"\x01\x02\x03") + tc(0x7FF, 0, b""),
    }
    out = {}
    for k, (name, s) in enumerate(streams.items()):
        m = k % 4
        cuts = b"".join(struct.pack(">H", rng.randrange(0, len(s) + 1)) for _ in range(m))
        out[name] = bytes([m]) + cuts + s
    return out


# ---- pipeline seeds: the decoder of fuzz_pipeline.cpp, byte by byte ----
# FuzzInput: u8 one byte; u32 four bytes big-endian; in(lo, hi) = lo + u32 % (hi - lo + 1);
# coin(k) = (u8 % k == 0); uniform(lo, hi) = two bytes a, lo + (hi - lo) * a / 65535.
NO = b"\x01"   # a coin(k) that comes up false (1 % k != 0 for k >= 2)
YES = b"\x00"  # a coin that comes up true


def u32(v: int) -> bytes:
    return struct.pack(">I", v)


def in_range(lo: int, hi: int, v: int) -> bytes:
    return u32(v - lo)


def uniform(lo: float, hi: float, v: float) -> bytes:
    return struct.pack(">H", round((v - lo) / (hi - lo) * 65535))


def p_configure(seed: int, paper: bool = False) -> bytes:
    b = bytes([0]) + struct.pack(">Q", seed) + b"\x00"  # op 0, seed, hk period 0
    b += in_range(1, 100, 100)  # RANSAC iterations k
    if paper:
        b += YES + in_range(1, 30, 8) + in_range(4, 12, 8) + in_range(1, 15, 6)
    else:
        b += NO
    return b + NO + NO + NO + NO  # bundle, prior on, K 1, sample size 3


def p_frame(prng_seed: int, landmarks: int, w: float, range_m: float) -> bytes:
    b = bytes([2]) + u32(prng_seed) + in_range(0, 40, landmarks) + uniform(0.3, 1.0, w) + uniform(8.0, 40.0, range_m)
    return b + bytes([4]) + YES + NO  # time advances by 0.1 s, no row edits (coin(2) true), count field right


def pipeline_seeds():
    def stream(cmds):
        return in_range(1, 24, len(cmds)) + b"".join(cmds)

    frames = [p_frame(100 + k, 30, 0.75, 30.0 - k) for k in range(6)]
    return {
        "configure-6-frames": stream([p_configure(5)] + frames),
        "paper-method": stream([p_configure(7, paper=True)] + frames[:3]),
        "reset-mode-hk": stream([p_configure(5), frames[0], bytes([7]), frames[1], bytes([8]) + NO + b"\x02",
                                 bytes([9]), frames[2]]),
        "bad-configure-kept": stream([p_configure(5), frames[0], bytes([1]) + in_range(1, 4, 1) + b"\x03" + b"\xff" * 8,
                                      frames[1], frames[2]]),
    }


def filter_seeds():
    """Byte strings that fuzz_filter.cpp decodes into the formation camera, a 100 m start and runs
    of predict / bearing / stereo calls with pixels a few px off the prediction (written against
    its decoder: byte 0 = default, rare(n) true for u8 % n == n - 1)."""
    head = b"\x00"  # config: default
    head += b"".join(uniform(lo, hi, v) for lo, hi, v in
                     [(-10, 10, 0.0), (-5, 5, 2.0), (-5, 5, -1.0), (-0.1, 0.1, 0.01), (-0.1, 0.1, 0.02), (-0.1, 0.1, -0.01)])
    head += b"\x00\x00"  # x0 not edited, P0 default

    def off(v):  # pixel_offset: not rare, uniform(-3, 3)
        return b"\x00" + uniform(-3.0, 3.0, v)

    rng = random.Random(3)

    def cycle(stereo_op=10):
        b = bytes([0]) + b"\x00"  # predict 1 s
        b += bytes([5]) + off(rng.uniform(-1, 1)) + off(rng.uniform(-1, 1))  # bearing
        if stereo_op == 13:
            b += bytes([13]) + off(rng.uniform(-1, 1)) + off(rng.uniform(-1, 1))
        else:
            b += bytes([stereo_op])
        return b + off(rng.uniform(-0.5, 0.5)) + b"\x00"  # right pixel, no disparity edit

    def run(cycles, **kw):
        body = b"".join(cycle(**kw) for _ in range(cycles))
        return head + bytes([3 * cycles - 1]) + body

    bad_time = bytes([0]) + b"\x03\x01\x02"  # predict, rare, edge, NaN
    back = bytes([0]) + b"\x03\x00\xff" + uniform(-10.0, 2000.0, -1.0)  # rare, value(): plausible, -1 s
    zero_disp = bytes([0]) + b"\x00" + bytes([10]) + off(0.0) + b"\x07" + uniform(-2, 2, 0.0) + uniform(0, 1, 0.0)
    return {
        "decorrelated-12": run(12),
        "independent-12": run(12, stereo_op=13),
        "bad-times": head + bytes([7]) + cycle() + bad_time + back + cycle(),
        "zero-disparity": head + bytes([7]) + cycle() + zero_disp + cycle(),
    }


def main():
    for harness, seeds in (("packets", packets_seeds()), ("pipeline", pipeline_seeds()), ("filter", filter_seeds())):
        d = HERE / "corpus" / harness
        d.mkdir(parents=True, exist_ok=True)
        for name, data in seeds.items():
            (d / f"seed-{name}").write_bytes(data)
        print(f"{harness}: {len(seeds)} seeds in {d.relative_to(HERE.parent.parent)}")


if __name__ == "__main__":
    main()
