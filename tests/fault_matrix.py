"""The fault matrix of the runtimes, as data: one row per fault, with how it is injected, the
reaction the spec and the supervisor define, and the bound on the reaction time, computed from
the spec (an input's `fresh_ms`, `safety.fault_bound_ms`, the tick).

`tests/test_fault_matrix.py` runs every row against the C runtime (gaitspec-rt) and the lab host
runtime, and writes or checks the table of docs/robustness.md (`table`).

Reaction times are counted in ticks from the injection tick (the first tick whose frames carry
the fault, or the first tick a withheld frame was due) to the first tick whose commands are
the safe ones (zero torque) with the fault's status bit; in SYNC mode they are exact. The
sensor-fallback rows (framework `auto`) expect no fault: their time runs to the first status
whose source bit (SourceL, the output source_l) says the leg changed source.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from gaitspec import ir
from gaitspec.semantics import ms_to_ticks

#: status bits a row expects (docs/can.md "Status fault bits")
STEP, OVERRUN, TRANSPORT, BAD_FRAME, PARAM_REFUSED, SHUTDOWN = (
    "STEP_FAULT", "OVERRUN", "TRANSPORT", "BAD_FRAME", "PARAM_REFUSED", "SHUTDOWN")


@dataclass(frozen=True)
class Row:
    name: str  # the test id
    fault: str
    injection: str
    reaction: str  # the expected reaction: safe state, status bit, gait state, recovery
    scenario: str  # how tests/test_fault_matrix.py runs it
    bound: tuple[str, ...] = ("0",)  # terms summed: "fresh_ms:INPUT", "param:NAME" (its default, ms), "fault_bound_ms", "tick", "0"
    bits: tuple[str, ...] = ()  # status bits the reaction raises (none: no fault)
    framework: str = "foot_sensors"
    binding: str = "own"  # the CAN binding: own drive frames, or "ak" (both hips AK80-9 in MIT mode)
    how: dict[str, Any] = field(default_factory=dict)  # the scenario's arguments
    deterministic: bool = True  # SYNC-mode ticks, the same in every run
    only: tuple[str, ...] = ("c", "host")  # runtimes the row runs on; others say why not
    not_run: str = ""  # the reason shown for a runtime the row does not run on


def bound_ms(row: Row, spec: ir.Spec) -> float:
    return terms_ms(row.bound, spec)


def terms_ms(terms: tuple[str, ...], spec: ir.Spec) -> float:
    """The sum of bound terms (Row.bound) in ms."""
    period_ms = 1000.0 / spec.rate_hz
    total = 0.0
    for term in terms:
        if term.startswith("fresh_ms:"):
            name = term.split(":", 1)[1]
            total += next(i.fresh_ms for i in spec.inputs if i.name == name)
        elif term.startswith("param:"):
            name = term.split(":", 1)[1]
            total += float(next(p.default for p in spec.params if p.name == name))
        elif term == "fault_bound_ms":
            assert spec.fault_bound_ms is not None, "the spec declares no safety.fault_bound_ms"
            total += spec.fault_bound_ms
        elif term == "tick":
            total += period_ms
        else:
            total += float(term)
    return total


def bound_ticks(row: Row, spec: ir.Spec) -> int:
    return terms_ticks(row.bound, spec)


def terms_ticks(terms: tuple[str, ...], spec: ir.Spec) -> int:
    return ms_to_ticks(terms_ms(terms, spec), spec.rate_hz)


def bound_text(row: Row, spec: ir.Spec) -> str:
    words = {"fault_bound_ms": "fault_bound_ms", "tick": "1 tick", "0": "0"}
    terms = [f"fresh_ms({t.split(':', 1)[1]})" if t.startswith("fresh_ms:") else t.split(":", 1)[1] if t.startswith("param:")
             else words.get(t, t) for t in row.bound]
    ms = bound_ms(row, spec)
    return f"{' + '.join(terms)} = {ms:g} ms ({bound_ticks(row, spec)} ticks)" if ms else "same tick (0 ticks)"


def _stop(inp: str, framework: str = "foot_sensors", page: int | None = None, needed: bool = True) -> Row:
    where = f"page {page} of {inp}" if page is not None else inp
    fw = f" ({framework})"
    if not needed:
        return Row(f"stream_stops_{inp}_{framework}", f"{inp} stream stops, not needed by {framework}",
                   f"{where} frames no longer sent mid-walk",
                   f"none: {framework} does not use {inp}; torque as the model, no fault bit", "stop",
                   framework=framework, how={"input": inp, "page": page, "ticks": 15})
    name = f"stream_stops_{inp}" + (f"_page{page}" if page is not None else "") + ("_av" if framework != "foot_sensors" else "")
    return Row(name, f"{where} stream stops{fw if framework != 'foot_sensors' else ''}",
               f"{where} frames no longer sent mid-walk (the {inp} input's other frames still sent)" if page is not None
               else f"{inp} frames no longer sent mid-walk",
               "gait `fault`, zero torque, STEP_FAULT once the age passes fresh_ms; stays there when the stream "
               "comes back until the enable is released, then torque after a new enable",
               "stop", bound=(f"fresh_ms:{inp}", "fault_bound_ms"), bits=(STEP,), framework=framework,
               how={"input": inp, "page": page})


ROWS: list[Row] = [
    # ---- a sensor stream stops
    _stop("fsr_l"),
    _stop("fsr_r"),
    _stop("fsr_l", page=1),
    _stop("emg"),
    _stop("enable"),
    _stop("hip_vel_l", "actuators_velocity"),
    _stop("hip_vel_r", "actuators_velocity"),
    _stop("hip_vel_l", "foot_sensors", needed=False),
    _stop("fsr_l", "actuators_velocity", needed=False),
    Row("ak_reply_stops_motor_1", "AK drive 1's replies stop (AK binding, actuators_velocity)",
        "the AK_Reply page of motor 1 (left hip) no longer sent; motor 2's still sent",
        "as stream_stops_fsr_l: hip_vel_l ages, gait `fault`, zero torque (AK code nearest 0), STEP_FAULT",
        "stop", bound=("fresh_ms:hip_vel_l", "fault_bound_ms"), bits=(STEP,), framework="actuators_velocity",
        binding="ak", how={"input": "hip_vel_l", "page": 1}),
    Row("ak_reply_stops_motor_2", "AK drive 2's replies stop (AK binding, actuators_velocity)",
        "the AK_Reply page of motor 2 (right hip) no longer sent", "as ak_reply_stops_motor_1, for hip_vel_r",
        "stop", bound=("fresh_ms:hip_vel_r", "fault_bound_ms"), bits=(STEP,), framework="actuators_velocity",
        binding="ak", how={"input": "hip_vel_r", "page": 2}),
    Row("ak_reply_unknown_motor", "a reply of a motor the binding does not name (AK binding)",
        "AK_Reply pages of motor 3 every tick for 20 ticks",
        "not ours: ignored and counted, no fault bit, torque as the model", "extra_frame",
        framework="actuators_velocity", binding="ak", how={"frame": ("hip_vel_l", b"\x03" + bytes(7))}),
    Row("ak_reply_wrong_dlc", "wrong DLC on a drive reply (AK binding)", "an AK_Reply of motor 1 with 4 bytes (8 due)",
        "as wrong_dlc_emg", "extra_frame", bits=(BAD_FRAME,), framework="actuators_velocity", binding="ak",
        how={"frame": ("hip_vel_l", b"\x01\x80\x00\x80")}),
    # ---- timing of frames
    Row("late_within_fresh", "fsr_l frames late, within fresh_ms",
        "every fsr_l frame sent 3 ticks (30 ms) after its time, for 20 ticks",
        "none: the step runs on 30 ms old values (fresh); torque as the model, no fault bit", "late",
        how={"input": "fsr_l", "delay": 3}),
    Row("late_beyond_fresh", "fsr_l frames late, beyond fresh_ms",
        "every fsr_l frame sent 5 ticks (50 ms) after its time, for 20 ticks",
        "gait `fault`, zero torque, STEP_FAULT when the gap passes fresh_ms; delayed frames that flow again do not "
        "clear it: the enable must be released", "late",
        bound=("fresh_ms:fsr_l", "fault_bound_ms"), bits=(STEP,), how={"input": "fsr_l", "delay": 5}),
    Row("duplicated_frames", "every frame duplicated", "each sensor and enable frame sent twice, for 20 ticks",
        "none: a frame stored twice is stored once; torque as the model, no fault bit", "duplicate"),
    Row("reordered_in_tick", "frames reordered within a tick",
        "each tick's frames sent in reverse order (insole page 1 before page 0), for 20 ticks",
        "none: frames of one tick are stamped alike; torque as the model, no fault bit", "reorder_tick"),
    Row("reordered_across_ticks", "frames reordered across ticks",
        "fsr_l frames of ticks k and k+1 swapped (k's sent after k+1's, in tick k+1), for 20 ticks",
        "none: the frame received last wins (the DBC has no sequence counter), so the step sees the older value "
        "for a tick; age within fresh_ms, no fault bit, torque as the model", "reorder_ticks",
        how={"input": "fsr_l"}),
    # ---- malformed frames
    Row("wrong_dlc_emg", "wrong DLC", "an Emg frame of 1 byte (the DBC says 2) mid-walk",
        "frame dropped and counted, BAD_FRAME latched, zero torque from that tick; cleared when the enable is "
        "released, torque after a new enable", "extra_frame", bits=(BAD_FRAME,), how={"frame": ("emg", b"\x01")}),
    Row("wrong_dlc_enable", "wrong DLC", "an Enable frame of 2 bytes (the DBC says 1) mid-walk",
        "as wrong_dlc_emg", "extra_frame", bits=(BAD_FRAME,), how={"frame": ("enable", b"\x01\x00")}),
    Row("unknown_insole_page", "unknown multiplexer page", "an Insole_L frame with page 2 (the DBC defines 0 and 1)",
        "as wrong_dlc_emg", "extra_frame", bits=(BAD_FRAME,), how={"frame": ("fsr_l", b"\x02" + bytes(7))}),
    Row("unknown_ids", "unknown ids", "frames on ids 0x7AB and 0x1234567 (extended) every tick for 20 ticks",
        "ignored and counted (`unknown ids:`), no fault bit, torque as the model", "unknown_ids"),
    # ---- values
    Row("emg_out_of_range", "out-of-range value", "EMG 1.2 (spec range [0, 1], inside the DBC's [0, 1.5]) for 5 ticks",
        "gait `fault`, zero torque, STEP_FAULT in the same tick; stays until the enable is released", "values",
        bits=(STEP,), how={"set": {"emg": 1.2}, "ticks": 5}),
    Row("fsr_out_of_range", "out-of-range value", "fsr_l sensor 6 at 3500 N (spec range [0, 3000]) for 5 ticks",
        "as emg_out_of_range", "values", bits=(STEP,), how={"set": {"fsr_l[5]": 3500.0}, "ticks": 5}),
    Row("hip_vel_out_of_range_av", "out-of-range value (actuators_velocity)",
        "hip_vel_l 1500 deg/s (spec range [-1000, 1000]) for 5 ticks", "as emg_out_of_range", "values",
        bits=(STEP,), framework="actuators_velocity", how={"set": {"hip_vel_l": 1500.0}, "ticks": 5}),
    Row("hip_vel_out_of_range_foot_sensors", "out-of-range value, not needed by foot_sensors",
        "hip_vel_l 1500 deg/s for 5 ticks", "none: foot_sensors does not use the hip velocity; torque as the model",
        "values", how={"set": {"hip_vel_l": 1500.0}, "ticks": 5}),
    Row("nan_input", "NaN and infinite sensor values",
        "NaN EMG, then +inf fsr_l sensor 1, into the step's inputs",
        "gait `fault`, zero torque, STEP_FAULT in the same tick; the NaN never reaches the torque", "nan",
        bits=(STEP,), only=("host",),
        not_run="cannot arrive: every input signal of the DBC is an integer (checked); the same compiled step is "
                "fed NaN in the host column"),
    Row("nan_parameter", "NaN parameter value", "ParamSet k_myo = NaN (a float32 signal) mid-walk",
        "refused, acked -2 (ERANGE) with the value in effect, PARAM_REFUSED for that tick; torque unaffected", "param",
        bits=(PARAM_REFUSED,), how={"param": "k_myo", "value": float("nan"), "rc": -2}),
    Row("stuck_fsr_loaded", "stuck FSR (in range)", "fsr_l held at 400 N on every sensor for 150 ticks (1.5 strides)",
        "not detected in foot_sensors (a stuck in-range value is valid there; `auto` detects it, see "
        "insole_stuck_auto): the left leg stays in stance, so once its debounce has passed the gait is only "
        "double_stance or single_stance_l; each torque within max(k_double, k_single) x tau_exo, no fault bit",
        "values", how={"set": {"fsr_l": [400.0] * 8}, "ticks": 150, "only": ("double_stance", "single_stance_l")}),
    Row("stuck_fsr_unloaded", "stuck FSR at zero (in range)", "fsr_l held at 0 N for 150 ticks",
        "not detected in foot_sensors: the left leg stays in swing; while both legs swing the gait holds its "
        "state, then it stays in single_stance_r (left torque k_swing x tau_exo = 0) from the right foot's next "
        "stance on; no fault bit, torque within the allocation bound", "values",
        how={"set": {"fsr_l": [0.0] * 8}, "ticks": 150, "from": "single_stance_r", "only": ("single_stance_r",)}),
    Row("saturated_emg", "saturated EMG", "EMG at the top of its range (1.0) for 40 ticks",
        "none: tau_exo = K_myo, each torque its factor x K_myo and at most K_myo, no fault bit", "values",
        how={"set": {"emg": 1.0}, "ticks": 40}),
    Row("encoder_spike_av", "hip velocity spike (actuators_velocity)",
        "hip_vel_l 900 deg/s (in range) for one tick",
        "none: a valid sample; a spurious peak may start swing (debounced by min_ms), torque within the "
        "allocation bound and as the model, no fault bit", "values", framework="actuators_velocity",
        how={"set": {"hip_vel_l": 900.0}, "ticks": 1}),
    Row("encoder_spike_out_of_range_av", "hip velocity spike beyond its range (actuators_velocity)",
        "hip_vel_r -1900 deg/s for one tick",
        "gait `fault`, zero torque, STEP_FAULT in the same tick, held after the spike until the enable is "
        "released", "values", bits=(STEP,), framework="actuators_velocity",
        how={"set": {"hip_vel_r": -1900.0}, "ticks": 1}),
    # ---- sensor fallback (framework auto): an insole unusable, the hips valid
    Row("insole_stops_auto", "fsr_l stream stops (auto)", "fsr_l frames no longer sent mid-walk; the hips valid",
        "no fault: SourceL set (the left leg on the hip-encoder rules) once the age passes fresh_ms, SourceR "
        "stays 0; no fault bit, torque continues (as the model)", "source", bound=("fresh_ms:fsr_l", "tick"),
        framework="auto", how={"kind": "stop", "input": "fsr_l", "output": "source_l"}),
    Row("insole_nan_auto", "NaN insole value (auto)", "NaN fsr_l sensor 3 into the step's inputs for 20 ticks",
        "no fault: SourceL set in the same tick; no fault bit, torque continues, the NaN never reaches it",
        "source_nan", framework="auto", how={"output": "source_l"}, only=("host",),
        not_run="cannot arrive: every input signal of the DBC is an integer; the same compiled step is fed NaN "
                "in the host column"),
    Row("insole_out_of_range_auto", "out-of-range insole value (auto)",
        "fsr_l sensor 6 at 3500 N (spec range [0, 3000]) for 20 ticks",
        "no fault: SourceL set in the same tick; no fault bit, torque continues", "source",
        framework="auto", how={"kind": "values", "set": {"fsr_l[5]": 3500.0}, "ticks": 20, "output": "source_l"}),
    Row("insole_stuck_auto", "stuck insole (auto)", "fsr_l frames constant (every sensor 400 N) from the tick the "
        "left foot is loaded, the right foot walking", "no fault: SourceL set once a cluster has been still for "
        "stuck_ms (from the tick after its last change) while the other foot moves; no fault bit, torque continues",
        "source", bound=("param:stuck_ms", "tick"), framework="auto",
        how={"kind": "values", "set": {"fsr_l": [400.0] * 8}, "phase": 0, "output": "source_l"}),
    Row("insole_returns_auto", "the insole comes back (auto)", "fsr_l frames stop for 20 ticks, then flow again",
        "SourceL back to 0 (the left leg on its insole) once the insole has been usable for return_ms, counted "
        "from the first tick its frames flow again; no fault bit, torque throughout", "source",
        bound=("param:return_ms", "tick"), framework="auto",
        how={"kind": "return", "input": "fsr_l", "ticks": 20, "output": "source_l"}),
    Row("insoles_and_hip_lost_auto", "both insoles and a hip stream lost (auto)",
        "fsr_l, fsr_r and hip_vel_l frames no longer sent mid-walk",
        "no source left for either leg: gait `fault`, zero torque, STEP_FAULT once the ages pass fresh_ms; "
        "SourceL and SourceR stay 0 (the hips are not valid to fall back on)", "stop",
        bound=("fresh_ms:hip_vel_l", "fault_bound_ms"), bits=(STEP,), framework="auto",
        how={"inputs": ("fsr_l", "fsr_r", "hip_vel_l"), "input": "fsr_l", "page": None}),
    # ---- parameters
    Row("param_out_of_range", "parameter out of range", "ParamSet k_myo = 99 (range [0, 40]) mid-walk",
        "refused (never applied), acked -2 (ERANGE) with the value in effect, PARAM_REFUSED for that tick only; "
        "torque unaffected", "param", bits=(PARAM_REFUSED,), how={"param": "k_myo", "value": 99.0, "rc": -2}),
    Row("param_unknown_index", "unknown parameter index", "ParamSet index 999 mid-walk",
        "refused, acked -1 (EUNKNOWN), PARAM_REFUSED for that tick only; torque unaffected", "param",
        bits=(PARAM_REFUSED,), how={"param": 999, "value": 1.0, "rc": -1}),
    Row("param_locked_while_walking", "a parameter that is not live changed while walking",
        "ParamSet k_double = 0.8 (in range, not `live`) while the enable is held",
        "refused (never applied), acked -3 (ELOCKED) with the value in effect, PARAM_REFUSED for that tick only; "
        "torque unaffected; the same request while disabled is applied", "param",
        bits=(PARAM_REFUSED,), how={"param": "k_double", "value": 0.8, "rc": -3}),
    Row("param_live_while_walking", "the live parameter changed while walking", "ParamSet k_myo = 12 (`live`, in "
        "range) while the enable is held", "applied before the step of that tick, acked 0 with 12; torque follows "
        "(as the model), no fault bit", "param", how={"param": "k_myo", "value": 12.0, "rc": 0}),
    # ---- the enable
    Row("enable_while_input_stale", "enable held while a needed input is stale",
        "EMG stops while disabled; the enable is pressed and held; EMG comes back with the enable still held",
        "no torque at any tick: gait `fault` (STEP_FAULT) while EMG is stale and still after it comes back; "
        "torque only after a release and a new press", "enable_stale",
        bits=(STEP,), how={"input": "emg"}),
    Row("enable_held_at_start_inputs_missing", "enable held at start, an input not yet received",
        "a fresh runtime; from tick 0 the enable held and every input but EMG sent; EMG from tick 20",
        "gait `fault` (STEP_FAULT) from tick 0, no torque; EMG arriving does not start torque while the enable "
        "stays held: release and press again", "enable_at_start", bits=(STEP,), how={"missing": "emg"}),
    Row("enable_held_at_start", "enable held at start, every input present",
        "a fresh runtime; from tick 0 the enable held and every input sent",
        "as specified: torque from tick 0 (the spec takes a held, fresh enable as the operator's; it has no "
        "start-up interlock that would ask for a release first)", "enable_at_start", how={"missing": None}),
    Row("enable_repressed_without_release", "enable re-pressed without a release after a fault",
        "a wrong-DLC frame latches BAD_FRAME; the enable frames stop (stale) for 15 ticks, then say 1 again",
        "a stale enable is not a release: zero torque throughout (BAD_FRAME held, STEP_FAULT while stale); only a "
        "fresh 0 clears it", "enable_stale_latch", bits=(BAD_FRAME,)),
    # ---- the port
    Row("transport_drops_and_returns", "transport drops and comes back",
        "C: the sensor client disconnects mid-walk and reconnects; host: python-can send fails for 3 ticks",
        "TRANSPORT latched: the first tick the drives hear again carries zero torque and the bit; cleared when the "
        "enable is released", "transport", bits=(TRANSPORT,)),
    Row("transport_receive_error", "the transport fails for good (a receive error)",
        "python-can's receive raises (the adapter is gone) mid-walk",
        "no further tick: zero-torque commands and the status with SHUTDOWN go out (where sending still works), "
        "the run ends with exit status 1", "recv_error", bits=(SHUTDOWN,), only=("host",),
        not_run="no receive error a client can cause (a lost client is the row above); a socket or device error "
                "ends gaitspec-rt the same way, with exit status 1"),
    Row("sync_stops", "the SYNC stops (SYNC mode)", "sensor frames go on for 30 ticks' time (300 ms) without a SYNC",
        "no tick: nothing is sent, no command and no heartbeat, so the drives stop on their heartbeat timeout; "
        "ticks resume with the next SYNC (SYNC time stands still meanwhile: no input ages)", "sync_stops"),
    Row("sync_overrun", "tick overrun in SYNC mode (the runtime a tick behind the bus)",
        "gaitspec-rt stopped (SIGSTOP) while 3 ticks' frames and SYNCs arrive, then SIGCONT",
        "the first queued SYNC runs its tick as usual; each SYNC already read before the last tick's frames "
        "went out is a deadline miss: OVERRUN latched, zero torque from that tick; cleared when the enable is "
        "released", "sync_overrun", bound=("tick",), bits=(OVERRUN,), only=("c",),
        not_run="not detected (a gap): the host runtime's SYNC mode has no deadline-miss rule, since python-can "
                "gives no arrival time on the runtime's clock; its timer mode detects overruns (next row)"),
    Row("tick_overrun", "tick overrun", "C: timer mode, SIGSTOP for 60 ms then SIGCONT; host: timer mode, the step "
        "stalls 35 ms in one tick", "OVERRUN latched, a deadline miss counted, zero torque from the next tick; "
        "cleared when the enable is released", "overrun", bound=("tick",), bits=(OVERRUN,), deterministic=False),
    Row("sigterm_mid_walk", "SIGTERM mid-walk", "SIGTERM to the runtime process while it assists",
        "zero-torque commands, status with SHUTDOWN, a `stopped` heartbeat, then exit 0; no tick with torque "
        "after the signal but the one in progress", "sigterm", bound=("tick",), bits=(SHUTDOWN,),
        deterministic=False),
]

TIMED = ("overrun", "sigterm")  # scenarios run in timer mode or as processes, not on the shared SYNC runtime
BEGIN = "<!-- fault-matrix:begin (generated by tests/test_fault_matrix.py; GAITSPEC_WRITE_DOCS=1 rewrites it) -->"
END = "<!-- fault-matrix:end -->"


@dataclass
class Measured:
    ticks: int | None  # reaction time in ticks (None: no fault to react to)
    ms: float | None = None  # wall-clock ms, where the row measures it
    note: str = ""

    def text(self) -> str:
        if self.ticks is None:
            return self.note or "no fault"
        out = f"{self.ticks} tick{'' if self.ticks == 1 else 's'}"
        if self.ms is not None:
            out += f" ({self.ms:.0f} ms)"
        return out + (f", {self.note}" if self.note else "")


def cell(row: Row, runtime: str, measured: dict[tuple[str, str], Measured]) -> str:
    if runtime not in row.only:
        return f"n/a: {row.not_run}"
    m = measured.get((runtime, row.name))
    return m.text() if m is not None else "not measured"


def test_id(row: Row) -> str:
    """The row's tests in tests/test_fault_matrix.py (* is the runtime: c or host)."""
    return f"test_timed_row[{row.name}-*]" if row.scenario in TIMED else f"test_row[*-{row.name}]"


def table(spec: ir.Spec, measured: dict[tuple[str, str], Measured]) -> str:
    head = ["| fault | injection | expected reaction | bound | measured, C runtime | measured, host runtime | test |",
            "|---|---|---|---|---|---|---|"]
    lines = [f"| {r.fault} | {r.injection} | {r.reaction} | {bound_text(r, spec)} | {cell(r, 'c', measured)} | "
             f"{cell(r, 'host', measured)} | `{test_id(r)}` |" for r in ROWS]
    return "\n".join([BEGIN, *head, *lines, END])
