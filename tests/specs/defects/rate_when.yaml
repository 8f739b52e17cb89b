# tests/test_verify.py: small_base with a choice of ramp shape, `none` (an instant switch)
# included; its rate bound is declared for the ramped shapes only (`when`), and holds.
gaitspec: 1
name: rate_when
doc: One leg, one force sensor, ramped allocation, a fault state.
rate_hz: 100
real: float32

inputs:
  force:  {unit: N, range: [0, 1000], fresh_ms: 30}
  enable: {type: bool, fresh_ms: 100}

params:
  k:       {unit: Nm, range: [0, 10], default: 5}
  f_on:    {unit: N, range: [0, 500], default: 60}
  f_off:   {unit: N, range: [0, 500], default: 30}
  ramp:    {enum: [none, linear], default: linear}
  ramp_ms: {unit: ms, range: [100, 300], default: 200}

signals:
  ok: "valid(force, enable)"

machines:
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
      - {from: [idle, swing], to: stance, priority: 2, when: "enable and force > f_on"}
      - {from: [idle, stance], to: swing, priority: 2, when: "enable and force < f_off and force <= f_on"}

outputs:
  g:   {expr: "leg.g", range: [0, 1], ramp: {shape: ramp, on_ms: ramp_ms, off_ms: ramp_ms}}
  tau: {expr: "if leg.fault then 0 else g * k", unit: Nm, range: [0, 10]}

invariants:
  - {name: tau_bounded, expr: "tau >= 0 and tau <= k"}
  - {name: fault_zero, expr: "leg.fault -> tau == 0"}

safety:
  fault_bound_ms: 10
  max_rate: {g: {limit: 12, when: "ramp != none"}}
