"""The stereonav-fsw packet link on the Python side (format: docs/packets.md).

Telecommands are built with the ``spacepackets`` library (``SpacePacketHeader`` / ``SpacePacket``)
and its CRC (CRC-16/CCITT-FALSE, ``fastcrc.crc16.ibm_3740``, the function spacepackets' PUS
packets use); telemetry headers are read back with ``SpacePacketHeader.unpack``. Only the
payloads, plain big-endian ``struct`` layouts, are written here. On the byte stream every packet
follows the 4-byte attached sync marker :data:`ASM`.
"""
from __future__ import annotations

import dataclasses
import struct
from typing import Iterable

import numpy as np
from fastcrc import crc16  # spacepackets' own CRC dependency (CRC-16/IBM-3740 = CCITT-FALSE)
from spacepackets.ccsds.spacepacket import PacketType, SequenceFlags, SpacePacket, SpacePacketHeader

ASM = bytes([0x1A, 0xCF, 0xFC, 0x1D])
HEADER_BYTES = 6
CRC_BYTES = 2
MAX_PACKET_BYTES = 16408
SEQ_MODULO = 16384

TC_APID = {"CONFIGURE": 0x010, "RESET": 0x011, "SET_MODE": 0x012, "REQUEST_HK": 0x013, "FRAME": 0x020,
           "MONO_CONFIGURE": 0x014, "MONO_FRAME": 0x021, "FILTER_CONFIGURE": 0x015, "FILTER_FRAME": 0x022}
TM_APID = {"ESTIMATE": 0x100, "EVENT": 0x101, "CYCLES": 0x102, "HOUSEKEEPING": 0x103, "MONO_ESTIMATE": 0x104,
           "FILTER_ESTIMATE": 0x105}
TM_NAME = {v: k for k, v in TM_APID.items()}
MODES = {"STEREO_MOTION": 1, "FILTER": 2, "MONO_POSE": 3}
EVENTS = {"BOOT": 1, "CONFIGURED": 2, "CONFIG_REJECTED": 3, "RESET_DONE": 4, "MODE_CHANGED": 5,
          "MODE_UNAVAILABLE": 6, "NOT_CONFIGURED": 7, "FRAME_REJECTED": 8, "BAD_PARAMETER": 9, "GARBAGE": 10,
          "BAD_CRC": 11, "BAD_LENGTH": 12, "UNKNOWN_APID": 13, "TRUNCATED": 14, "BAD_HEADER": 15,
          "MODE_MISMATCH": 16}
EVENT_NAME = {v: k for k, v in EVENTS.items()}
STAGES = ("decode", "estimate", "track", "encode", "frame")

_CONFIGURE = struct.Struct(">ddddBBBBIIIIIdddddQddHHd")  # 132 bytes
_FRAME_HEADER = struct.Struct(">IdHH")                  # 16 bytes, then 64 per landmark
_EVENT = struct.Struct(">HBBHHI")                       # 12
_HK = struct.Struct(">BBBBIIIIIIIHH")                   # 36
_CYCLES_HEAD = struct.Struct(">BBH")
_CYCLES_STAGE = struct.Struct(">QQQQ")
_EST_HEAD = struct.Struct(">IdBBBBIIId")                # 36, then 67 f64
_MONO_CONFIGURE = struct.Struct(">dddIIddBBBBdddQ3dd3d3ddI3dB3x3dHH")  # 232, then 24 per marker
_MONO_FRAME_HEADER = struct.Struct(">IdHH")                             # 16, then 17 per marker
_MONO_ROW = np.dtype([("u", ">f8"), ("v", ">f8"), ("visible", "u1")])  # 17
_MONO_EST_HEAD = struct.Struct(">IdBBBBIIII")                           # 32, then 27 f64
assert _MONO_CONFIGURE.size == 232 and _MONO_ROW.itemsize == 17 and _MONO_EST_HEAD.size == 32
_FILTER_CONFIGURE = struct.Struct(">13d3dIBBH6d21d3d3d9d")  # 472
_FILTER_FRAME = struct.Struct(">IdBBH4d")                      # 48
_FILTER_EST_HEAD = struct.Struct(">IdBBBBBBBBIIIIIdd")         # 56, then 33 f64
assert _FILTER_CONFIGURE.size == 472 and _FILTER_FRAME.size == 48 and _FILTER_EST_HEAD.size == 56
assert _CONFIGURE.size == 132 and _EVENT.size == 12 and _HK.size == 36 and _EST_HEAD.size == 36


def crc16_ccitt(data: bytes) -> int:
    """CRC-16/CCITT-FALSE (poly 0x1021, init 0xFFFF) of ``data``."""
    return crc16.ibm_3740(bytes(data))


@dataclasses.dataclass
class FswConfig:
    """Contents of the CONFIGURE telecommand (docs/packets.md); defaults as the flight code's."""
    focal_px: float
    cx_px: float
    cy_px: float
    baseline_m: float
    method: str = "fast"
    refinement: str = "profile"
    tracker_prior: bool = True
    key_frame_spacing: int = 1
    sample_size: int = 3
    max_iterations: int = 500
    min_inliers: int = 6
    de_population: int = 20
    de_generations: int = 40
    confidence: float = 0.999
    inlier_threshold_px: float = 0.4
    pixel_sigma_px: float = 0.1
    de_F: float = 0.7
    de_CR: float = 0.9
    seed: int = 1
    dt_s: float = 0.1
    min_increment_snr: float = 3.0
    hk_period_frames: int = 0
    max_points: int = 0  # per-frame point budget; 0: none (kMaxLandmarks)
    min_inlier_ratio: float = 0.0  # RANSAC iteration cap sized for this inlier share; 0: max_iterations

    def payload(self) -> bytes:
        method = {"fast": 0, "paper": 1}[self.method]
        refinement = {"weighted": 0, "bundle": 1, "profile": 2}[self.refinement]
        return _CONFIGURE.pack(self.focal_px, self.cx_px, self.cy_px, self.baseline_m, method, refinement,
                               int(bool(self.tracker_prior)), self.key_frame_spacing, self.sample_size,
                               self.max_iterations, self.min_inliers, self.de_population, self.de_generations,
                               self.confidence, self.inlier_threshold_px, self.pixel_sigma_px, self.de_F, self.de_CR,
                               self.seed, self.dt_s, self.min_increment_snr, self.hk_period_frames,
                               self.max_points, self.min_inlier_ratio)


def space_packet(apid: int, seq: int, payload: bytes, *, packet_type: PacketType = PacketType.TC,
                 crc: bool = True) -> bytes:
    """One space packet built by spacepackets: header + payload + CRC-16 over both (no ASM)."""
    user = bytes(payload)
    header = SpacePacketHeader(packet_type=packet_type, apid=apid, seq_count=seq % SEQ_MODULO,
                               data_len=len(user) + CRC_BYTES - 1, seq_flags=SequenceFlags.UNSEGMENTED)
    body = SpacePacket(header, None, user).pack()
    if crc:
        body += struct.pack(">H", crc16_ccitt(body))
    return bytes(body)


@dataclasses.dataclass
class MonoConfig:
    """Contents of the MONO_CONFIGURE telecommand (docs/packets.md): camera, marker points in the
    body frame, DE settings and the rigid-body parameters of the dynamics prior."""
    focal_px: float
    cx_px: float
    cy_px: float
    markers_B: np.ndarray  # (N, 3) [m], 3 <= N <= 64
    inertia_kgm2: tuple = (1.0, 1.0, 1.0)
    dt_s: float = 0.1
    gg_rate2_s2: float = 0.0
    r_hat_C: tuple = (0.0, 1.0, 0.0)
    omega_CN_C: tuple = (0.0, 0.0, 0.0)
    omega0_TN_T: tuple = (0.0, 0.0, 0.0)
    prior0_rad: tuple | None = None
    use_prior: bool = True
    rk4_steps: int = 4
    de_population: int = 30
    de_generations: int = 100
    de_F: float = 0.7
    de_CR: float = 0.9
    strategy: str = "rand1bin"
    position: str = "ls"
    refine: bool = True
    prior_half_width_rad: float = 0.0872664626
    target_rms_px: float = 0.0
    min_depth_m: float = 0.01
    seed: int = 1

    def payload(self) -> bytes:
        m = np.ascontiguousarray(self.markers_B, dtype=np.float64).reshape(-1, 3)
        head = _MONO_CONFIGURE.pack(
            self.focal_px, self.cx_px, self.cy_px, self.de_population, self.de_generations, self.de_F, self.de_CR,
            {"rand1bin": 0, "best1bin": 1}[self.strategy], {"ls": 0, "eq6": 1}[self.position], int(bool(self.refine)),
            int(bool(self.use_prior)), self.prior_half_width_rad, self.target_rms_px, self.min_depth_m,
            int(self.seed), *map(float, self.inertia_kgm2), float(self.gg_rate2_s2), *map(float, self.r_hat_C),
            *map(float, self.omega_CN_C), float(self.dt_s), int(self.rk4_steps), *map(float, self.omega0_TN_T),
            int(self.prior0_rad is not None), *map(float, self.prior0_rad if self.prior0_rad is not None else (0, 0, 0)),
            m.shape[0], 0)
        return head + m.astype(">f8").tobytes()


@dataclasses.dataclass
class FilterConfig:
    """Contents of the FILTER_CONFIGURE telecommand (docs/packets.md): the RelativeNavFilter's
    configuration (defaults as the flight code's RelativeNavConfig), its initial state x0 =
    [rho_N, rho_dot_N] [m, m/s] and covariance P0 (6, 6), the chief's ECI state at the first frame
    and the camera attitude dcm_CN."""
    focal_px: float
    cx_px: float
    cy_px: float
    baseline_m: float
    x0: np.ndarray
    P0: np.ndarray
    r_chief_N: np.ndarray
    v_chief_N: np.ndarray
    dcm_CN: np.ndarray
    pixel_sigma_px: float = 0.5
    match_sigma_px: float = 0.5
    accel_psd: float = 1e-10
    mu: float = 3.986004418e14
    max_substep_s: float = 10.0
    gate_bearing_chi2: float = 13.82
    gate_depth_chi2: float = 10.83
    gate_stereo_chi2: float = 16.27
    max_depth_rel_sigma: float = 0.1
    r_camera_C: tuple = (0.0, 0.0, 0.0)
    bearing_iterations: int = 5
    stereo_model: str = "decorrelated"
    dynamics: str = "eq4"

    def payload(self) -> bytes:
        P = np.asarray(self.P0, dtype=np.float64).reshape(6, 6)
        return _FILTER_CONFIGURE.pack(
            self.focal_px, self.cx_px, self.cy_px, self.baseline_m, self.pixel_sigma_px, self.match_sigma_px,
            self.accel_psd, self.mu, self.max_substep_s, self.gate_bearing_chi2, self.gate_depth_chi2,
            self.gate_stereo_chi2, self.max_depth_rel_sigma, *map(float, self.r_camera_C), int(self.bearing_iterations),
            {"decorrelated": 0, "independent": 1, "disparity": 2}[self.stereo_model],
            {"eq4": 0, "two_body": 1, "two_body_j2": 2}[self.dynamics], 0,
            *map(float, np.asarray(self.x0, float).reshape(6)), *map(float, P[np.triu_indices(6)]),
            *map(float, np.asarray(self.r_chief_N, float).reshape(3)),
            *map(float, np.asarray(self.v_chief_N, float).reshape(3)),
            *map(float, np.asarray(self.dcm_CN, float).reshape(9)))


def filter_frame_payload(frame_id: int, t_s: float, uv_left, uv_right, updates: int = 3) -> bytes:
    """FILTER_FRAME payload: id, time [s], update mask (bit 0 bearing, bit 1 stereo), then the
    target's left pixel (u_L, v_L) and right pixel (u_R, v_R) [px] as f64."""
    l = np.asarray(uv_left, float).reshape(2)
    r = np.asarray(uv_right, float).reshape(2)
    return _FILTER_FRAME.pack(int(frame_id), float(t_s), int(updates), 0, 0, *map(float, l), *map(float, r))


def mono_frame_payload(frame_id: int, t_s: float, uv: np.ndarray, visible: np.ndarray | None = None) -> bytes:
    """MONO_FRAME payload: id, time [s], marker count, then per marker u, v [px] (f64) and a
    visibility byte (1 seen, 0 not), in MONO_CONFIGURE's marker order."""
    uv = np.asarray(uv, dtype=np.float64).reshape(-1, 2)
    rows = np.zeros(uv.shape[0], _MONO_ROW)
    rows["u"], rows["v"] = uv[:, 0], uv[:, 1]
    rows["visible"] = 1 if visible is None else np.asarray(visible, bool).astype(np.uint8)
    return _MONO_FRAME_HEADER.pack(int(frame_id), float(t_s), uv.shape[0], 0) + rows.tobytes()


class TcEncoder:
    """Telecommands with one 14-bit sequence count per APID, each returned as ASM + packet."""

    def __init__(self) -> None:
        self.seq = {a: 0 for a in TC_APID.values()}

    def packet(self, apid: int, payload: bytes = b"") -> bytes:
        s = self.seq.get(apid, 0)
        self.seq[apid] = (s + 1) % SEQ_MODULO
        return space_packet(apid, s, payload)

    def framed(self, apid: int, payload: bytes = b"") -> bytes:
        return ASM + self.packet(apid, payload)

    def configure(self, cfg: FswConfig) -> bytes:
        return self.framed(TC_APID["CONFIGURE"], cfg.payload())

    def reset(self) -> bytes:
        return self.framed(TC_APID["RESET"])

    def set_mode(self, mode: int | str) -> bytes:
        m = MODES[mode] if isinstance(mode, str) else int(mode)
        return self.framed(TC_APID["SET_MODE"], bytes([m & 0xFF]))

    def request_hk(self) -> bytes:
        return self.framed(TC_APID["REQUEST_HK"])

    def mode_run(self, mode: str, configure: bytes, frames) -> tuple[bytes, int]:
        """SET_MODE ``mode``, the mode's configure telecommand, its frames and the barrier."""
        return self.with_barrier([self.set_mode(mode), configure, *frames])

    def with_barrier(self, parts: list[bytes]) -> tuple[bytes, int]:
        """``parts`` joined and closed by the REQUEST_HK barrier (its HOUSEKEEPING answer comes
        after the telemetry of everything before it); returns (stream, barrier sequence count)."""
        barrier = self.seq[TC_APID["REQUEST_HK"]]
        return b"".join([*parts, self.request_hk()]), barrier

    def frame(self, frame_id: int, t_s: float, rows: np.ndarray) -> bytes:
        return self.framed(TC_APID["FRAME"], frame_payload(frame_id, t_s, rows))

    def mono_configure(self, cfg: MonoConfig) -> bytes:
        return self.framed(TC_APID["MONO_CONFIGURE"], cfg.payload())

    def mono_frame(self, frame_id: int, t_s: float, uv: np.ndarray, visible: np.ndarray | None = None) -> bytes:
        return self.framed(TC_APID["MONO_FRAME"], mono_frame_payload(frame_id, t_s, uv, visible))

    def filter_configure(self, cfg: FilterConfig) -> bytes:
        return self.framed(TC_APID["FILTER_CONFIGURE"], cfg.payload())

    def filter_frame(self, frame_id: int, t_s: float, uv_left, uv_right, updates: int = 3) -> bytes:
        return self.framed(TC_APID["FILTER_FRAME"], filter_frame_payload(frame_id, t_s, uv_left, uv_right, updates))


def frame_payload(frame_id: int, t_s: float, rows: np.ndarray) -> bytes:
    """FRAME payload: id, time of the later frame [s], count, then per landmark the 8 pixel
    coordinates uL_t vL_t uR_t vR_t uL_t1 vL_t1 uR_t1 vR_t1 [px] as big-endian f64."""
    r = np.ascontiguousarray(rows, dtype=np.float64).reshape(-1, 8)
    return _FRAME_HEADER.pack(int(frame_id), float(t_s), r.shape[0], 0) + r.astype(">f8").tobytes()


@dataclasses.dataclass
class Tm:
    """One decoded telemetry packet."""
    apid: int
    seq: int
    name: str
    fields: dict
    raw: bytes  # the packet, header to CRC (no ASM)


def _vec(a, n):
    return [float(x) for x in a[:n]], a[n:]


def _sym(vals, n):
    m = np.zeros((n, n))
    m[np.triu_indices(n)] = vals
    return (m + m.T - np.diag(np.diag(m))).tolist()


def decode_payload(apid: int, p: bytes) -> dict:
    """Fields of a telemetry payload (docs/packets.md); ValueError for a wrong length."""
    name = TM_NAME.get(apid)
    if name == "EVENT":
        if len(p) != _EVENT.size:
            raise ValueError(f"EVENT payload of {len(p)} bytes")
        code, sev, status, a, s, detail = _EVENT.unpack(p)
        return {"code": code, "event": EVENT_NAME.get(code, f"UNKNOWN_{code}"), "severity": sev, "status": status,
                "apid": a, "seq": s, "detail": detail}
    if name == "HOUSEKEEPING":
        if len(p) != _HK.size:
            raise ValueError(f"HOUSEKEEPING payload of {len(p)} bytes")
        v = _HK.unpack(p)
        keys = ("mode", "configured", "last_estimate_status", "last_tracker_status", "frames_received", "frames_ok",
                "packets_accepted", "packets_rejected", "bytes_discarded", "events_emitted", "tc_sequence_gaps",
                "last_tc_seq", "last_tc_apid")
        return dict(zip(keys, v))
    if name == "CYCLES":
        n, source, _ = _CYCLES_HEAD.unpack_from(p)
        if len(p) != _CYCLES_HEAD.size + _CYCLES_STAGE.size * n:
            raise ValueError(f"CYCLES payload of {len(p)} bytes for {n} stages")
        stages = {}
        for i in range(n):
            c, lo, mean, hi = _CYCLES_STAGE.unpack_from(p, _CYCLES_HEAD.size + _CYCLES_STAGE.size * i)
            stages[STAGES[i] if i < len(STAGES) else f"stage{i}"] = {"count": c, "min": lo, "mean": mean, "max": hi}
        return {"clock_source": source, "stages": stages}
    if name == "ESTIMATE":
        if len(p) != 572:
            raise ValueError(f"ESTIMATE payload of {len(p)} bytes")
        fid, t_s, mode, st, tst, flags, nvalid, ninl, iters, rms = _EST_HEAD.unpack_from(p)
        d = list(struct.unpack_from(">67d", p, _EST_HEAD.size))
        sigma, d = _vec(d, 3)
        r_c, d = _vec(d, 3)
        cov, d = d[:21], d[21:]
        omega, d = _vec(d, 3)
        ocov, d = d[:6], d[6:]
        sacc, d = _vec(d, 3)
        rcen, d = _vec(d, 3)
        vcen, d = _vec(d, 3)
        ccov, d = d[:21], d[21:]
        return {"frame_id": fid, "t_s": t_s, "mode": mode, "status": st, "tracker_status": tst,
                "rate_initialised": bool(flags & 1), "centroid_initialised": bool(flags & 2),
                "prior_used": bool(flags & 4), "num_valid": nvalid, "num_inliers": ninl, "iterations": iters,
                "rms_residual_px": rms, "sigma": sigma, "r_c": r_c, "covariance": _sym(cov, 6), "omega_TC_C": omega,
                "omega_cov": _sym(ocov, 3), "sigma_acc": sacc, "r_centroid_C": rcen, "v_centroid_C": vcen,
                "centroid_cov": _sym(ccov, 6), "confidence": d[0]}
    if name == "MONO_ESTIMATE":
        if len(p) != 248:
            raise ValueError(f"MONO_ESTIMATE payload of {len(p)} bytes")
        fid, t_s, mode, st, flags, _, gens, evals, used, riters = _MONO_EST_HEAD.unpack_from(p)
        d = list(struct.unpack_from(">27d", p, _MONO_EST_HEAD.size))
        kry, d = _vec(d, 3)
        dcm, d = d[:9], d[9:]
        r, d = _vec(d, 3)
        r6, d = _vec(d, 3)
        rls, d = _vec(d, 3)
        cost, cost_de, rms = d[:3]
        nxt, _ = _vec(d[3:], 3)
        return {"frame_id": fid, "t_s": t_s, "mode": mode, "status": st, "used_prior": bool(flags & 1),
                "eq6_ok": bool(flags & 2), "predicted": bool(flags & 4), "have_next_prior": bool(flags & 8),
                "generations": gens, "evaluations": evals, "markers_used": used, "refine_iterations": riters,
                "krylov_rad": kry, "dcm_TC": np.reshape(dcm, (3, 3)).tolist(), "r_TC_C": r, "r_TC_C_eq6": r6,
                "r_TC_C_ls": rls, "cost_px": cost, "cost_de_px": cost_de, "rms_px": rms, "next_prior_rad": nxt}
    if name == "FILTER_ESTIMATE":
        if len(p) != 320:
            raise ValueError(f"FILTER_ESTIMATE payload of {len(p)} bytes")
        (fid, t_s, mode, sp, sb, ss, flags, dof, iters, mask, steps, ba, br, sa, sr, nis_b,
         nis_s) = _FILTER_EST_HEAD.unpack_from(p)
        d = list(struct.unpack_from(">33d", p, _FILTER_EST_HEAD.size))
        x, d = _vec(d, 6)
        P, d = d[:21], d[21:]
        rc, d = _vec(d, 3)
        vc, _ = _vec(d, 3)
        return {"frame_id": fid, "t_s": t_s, "mode": mode, "predict_status": sp, "status": sb, "bearing_status": sb,
                "stereo_status": ss, "initialised": bool(flags & 1), "predicted": bool(flags & 2),
                "bearing_applied": bool(flags & 4), "stereo_applied": bool(flags & 8),
                "bearing_gated": bool(flags & 16), "stereo_gated": bool(flags & 32), "stereo_dof": dof,
                "bearing_iterations": iters, "updates": mask, "steps": steps, "bearing_accepted": ba,
                "bearing_rejected": br, "stereo_accepted": sa, "stereo_rejected": sr, "nis_bearing": nis_b,
                "nis_stereo": nis_s, "x": x, "P": _sym(P, 6), "r_chief_N": rc, "v_chief_N": vc}
    raise ValueError(f"unknown telemetry APID 0x{apid:03x}")


class TmDecoder:
    """Telemetry stream parser: ASM hunt, header by spacepackets, CRC, payload fields. Anything
    that does not parse lands in ``errors`` (byte offset, reason) and the hunt goes on."""

    def __init__(self) -> None:
        self.buf = bytearray()
        self.offset = 0  # stream offset of buf[0]
        self.errors: list[tuple[int, str]] = []

    def feed(self, data: bytes, end: bool = False) -> list[Tm]:
        self.buf += data
        out: list[Tm] = []
        while True:
            i = self.buf.find(ASM)
            if i < 0:
                keep = 0 if end else min(len(self.buf), len(ASM) - 1)
                if len(self.buf) - keep > 0:
                    self.errors.append((self.offset, f"{len(self.buf) - keep} bytes outside packets"))
                self._drop(len(self.buf) - keep)
                return out
            if i > 0:
                self.errors.append((self.offset, f"{i} bytes outside packets"))
                self._drop(i)
            if len(self.buf) < len(ASM) + HEADER_BYTES:
                break
            hdr = SpacePacketHeader.unpack(bytes(self.buf[len(ASM):len(ASM) + HEADER_BYTES]))
            total = hdr.packet_len
            if hdr.packet_type != PacketType.TM or total > MAX_PACKET_BYTES or hdr.data_len + 1 < CRC_BYTES:
                self.errors.append((self.offset, f"bad telemetry header {hdr!r}"))
                self._drop(1)
                continue
            if len(self.buf) < len(ASM) + total:
                break
            pkt = bytes(self.buf[len(ASM):len(ASM) + total])
            if crc16_ccitt(pkt[:-CRC_BYTES]) != struct.unpack(">H", pkt[-CRC_BYTES:])[0]:
                self.errors.append((self.offset, "bad CRC"))
                self._drop(1)
                continue
            try:
                fields = decode_payload(hdr.apid, pkt[HEADER_BYTES:-CRC_BYTES])
            except ValueError as exc:
                self.errors.append((self.offset, str(exc)))
                self._drop(1)
                continue
            out.append(Tm(hdr.apid, hdr.seq_count, TM_NAME[hdr.apid], fields, pkt))
            self._drop(len(ASM) + total)
        if end and self.buf:
            self.errors.append((self.offset, f"stream ends inside a packet ({len(self.buf)} bytes)"))
            self._drop(len(self.buf))
        return out

    def _drop(self, n: int) -> None:
        del self.buf[:n]
        self.offset += n


def deterministic_packets(tms: Iterable[Tm]) -> list[bytes]:
    """Every packet but CYCLES (whose counts are timings), as raw bytes: the part of a run's
    telemetry that must match bit for bit between the targets."""
    return [t.raw for t in tms if t.name != "CYCLES"]


def decode_stream(data: bytes) -> tuple[list[Tm], list[tuple[int, str]]]:
    """All telemetry packets of a byte stream (e.g. tm.bin) and the parse errors."""
    d = TmDecoder()
    out = d.feed(data, end=True)
    return out, d.errors


def select(tms: Iterable[Tm], name: str) -> list[Tm]:
    return [t for t in tms if t.name == name]
