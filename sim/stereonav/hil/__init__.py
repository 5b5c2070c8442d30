"""HIL-style driver of the flight pipeline over its CCSDS packet link (docs/hil.md, docs/packets.md).

The same scenario runs (a) in process through ``stereonav.flight.Pipeline``, (b) through the host
``stereonav-fsw`` over a pipe or a pty, (c) through the aarch64 ``stereonav-fsw`` under qemu.
Telecommands are built with the ``spacepackets`` library.
"""
from .driver import TARGETS, estimate_digest, run_hil, run_target
from .filter import FilterScenario, filter_telecommands, load_filter_scenario, run_filter_reference
from .mono import MonoScenario, estimate_separation_reference, load_mono_scenario, mono_telecommands
from .packets import (ASM, EVENTS, MODES, TC_APID, TM_APID, FilterConfig, FswConfig, MonoConfig, TcEncoder, Tm, TmDecoder,
                      crc16_ccitt, decode_stream, filter_frame_payload, frame_payload, mono_frame_payload, select,
                      space_packet)
from .scenario import Scenario, load_scenario, telecommands
from .targets import TargetUnavailable, find_fsw, fsw_command, run_inproc, run_pipe, run_pty

__all__ = ["TARGETS", "estimate_digest", "run_hil", "run_target", "ASM", "EVENTS", "MODES", "TC_APID", "TM_APID",
           "FswConfig", "TcEncoder", "Tm", "TmDecoder", "crc16_ccitt", "decode_stream", "frame_payload", "select",
           "space_packet", "Scenario", "load_scenario", "telecommands", "TargetUnavailable", "find_fsw",
           "fsw_command", "run_inproc", "run_pipe", "run_pty", "MonoScenario", "estimate_separation_reference",
           "load_mono_scenario", "mono_telecommands", "MonoConfig", "mono_frame_payload", "FilterScenario",
           "filter_telecommands", "load_filter_scenario", "run_filter_reference", "FilterConfig",
           "filter_frame_payload"]
