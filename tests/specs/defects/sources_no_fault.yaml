# Deliberate defect for tests/test_verify.py: with `framework: auto` a dead force sensor is left to
# the fallback, so when the hip encoder is dead too nothing faults and the torque keeps flowing.
gaitspec: 1
name: sources_no_fault
doc: One leg, a force sensor and a hip encoder as its backup, a fault state.
rate_hz: 100
real: float32

inputs:
  force:  {unit: N, range: [0, 1000], fresh_ms: 30}
  hip:    {unit: deg/s, range: [-1000, 1000], fresh_ms: 30}
  enable: {type: bool, fresh_ms: 100}

params:
  framework: {enum: [force_only, auto], default: force_only}
  k:       {unit: Nm, range: [0, 10], default: 5}
  f_on:    {unit: N, range: [0, 500], default: 60}
  f_off:   {unit: N, range: [0, 500], default: 30}

signals:
  fallback: "framework == auto"
  force_ok: "valid(force)"
  hip_ok: "valid(hip)"
  ok: "valid(enable) and (fallback or force_ok)"  # DEFECT

machines:
  src:
    doc: Which input carries the phase.
    initial: force
    states:
      force: {}
      hip: {}
    transitions:
      - {from: force, to: hip, when: "fallback and not force_ok and hip_ok"}
      - {from: hip, to: force, when: "not fallback or force_ok"}
  leg:
    initial: idle
    out: {g: 0}
    states:
      idle: {}
      stance: {out: {g: 1}}
      swing: {out: {g: 0.5}}
      fault: {}
    transitions:
      - {from: "*", to: fault, priority: 0, when: "not ok"}
      - {from: fault, to: idle, when: "ok and not enable"}
      - {from: "*", except: [fault], to: idle, when: "not enable"}
      - {from: [idle, swing], to: stance, priority: 2, when: "enable and src.force and force > f_on"}
      - {from: [idle, stance], to: swing, priority: 2, when: "enable and src.force and force < f_off and force <= f_on"}
      - {from: [idle, swing], to: stance, priority: 2, when: "enable and src.hip and hip < 0"}
      - {from: [idle, stance], to: swing, priority: 2, when: "enable and src.hip and hip > 0"}

outputs:
  g:   {expr: "leg.g", range: [0, 1]}
  tau: {expr: "if leg.fault then 0 else g * k", unit: Nm, range: [0, 10]}

invariants:
  - {name: tau_bounded, expr: "tau >= 0 and tau <= k"}
  - {name: fault_zero, expr: "leg.fault -> tau == 0"}

safety:
  fault_bound_ms: 10
  sources:
    leg: [force, hip]
