# The default spec as it was before the sensor fallback (framework auto) was added: the
# reference tests/test_fallback.py compares the default spec's other frameworks with, so that
# the fallback is shown to change nothing outside auto. Kept as it was; not to be edited.
# Gait-phase detection and torque allocation of a back-support exoskeleton assisting carrying.
# Two detection frameworks (foot sensors, actuators velocity), phase-dependent allocation of
# tau_exo = K_myo * EMG / EMG_max between the legs, and optional ramped transitions.
gaitspec: 1
name: carry_assist_before_fallback
doc: Carrying assistance with gait-phase dependent torque allocation.
rate_hz: 100
real: float32

inputs:
  fsr_l:     {shape: [8], unit: N, range: [0, 3000], fresh_ms: 30, doc: "left insole, sensor 1 heel .. 8 toe"}
  fsr_r:     {shape: [8], unit: N, range: [0, 3000], fresh_ms: 30, doc: "right insole, sensor 1 heel .. 8 toe"}
  hip_vel_l: {unit: deg/s, range: [-1000, 1000], fresh_ms: 30, doc: "left hip angular velocity from the actuator encoder"}
  hip_vel_r: {unit: deg/s, range: [-1000, 1000], fresh_ms: 30, doc: "right hip angular velocity from the actuator encoder"}
  emg:       {unit: "1", range: [0, 1], fresh_ms: 100, doc: "forearm EMG envelope"}
  enable:    {type: bool, fresh_ms: 100, doc: "operator enable; torque flows only while it is held"}

params:
  framework:   {enum: [foot_sensors, foot_sensors_2, actuators_velocity], default: foot_sensors}
  k_myo:       {unit: Nm, range: [0, 40], default: 10, live: true, doc: "user-selected gain K_myo"}  # live: the user's gain knob while walking; the others re-shape the gait logic mid-stride
  emg_max:     {unit: "1", range: [0.05, 1], default: 1, doc: "EMG_forearm^MAX"}
  k_double:    {range: [0, 1], default: 0.5, doc: "factor of each leg in double stance"}
  k_single:    {range: [0, 1], default: 0.5, doc: "factor of the stance leg in single stance (1.0 gives it the whole torque)"}
  k_swing:     {range: [0, 1], default: 0.0, doc: "factor of the swing leg"}
  fsr_on:      {unit: N, range: [0, 1000], default: 110, doc: "cluster force that starts stance (8-sensor insole)"}
  fsr_off:     {unit: N, range: [0, 1000], default: 100, doc: "total foot force below this starts swing (8-sensor insole)"}
  fsr2_on:     {range: [0, 2], default: 0.4, doc: "heel or forefoot sensor above this fraction of the foot's recent mean load starts stance (2-sensor insole)"}
  fsr2_off:    {range: [0, 2], default: 0.2, doc: "the two sensors' sum below this fraction of the foot's recent mean load starts swing (2-sensor insole)"}
  fsr2_avg_ms: {unit: ms, range: [100, 10000], default: 1000, doc: "time constant of each of the two low-pass stages that average the foot's load (2-sensor insole)"}
  fsr2_min:    {unit: N, range: [0, 1000], default: 10, doc: "least threshold: an insole unloaded for long (sitting, lifted) is not read as loaded by its noise (2-sensor insole)"}
  hip_sign:    {enum: [flexion_positive, extension_positive], default: flexion_positive}
  stance_cross: {enum: [upward, downward], default: upward, doc: "direction of the contralateral zero crossing that starts stance"}
  peak_min:    {unit: deg/s, range: [0, 500], default: 90, doc: "minimum height of the ipsilateral velocity peak that starts swing"}
  hip_lp_ms:   {unit: ms, range: [0, 200], default: 0, doc: "time constant of the hip velocity low-pass (0: none; each 5 ms adds 3-5 ms of delay)"}
  debounce_ms: {unit: ms, range: [0, 500], default: 100, doc: "minimum time in a leg phase"}
  ramp:        {enum: [none, linear, smoothstep, minjerk, cosine], default: none, doc: "shape of the allocation transitions (none: the paper's instant switch)"}
  ramp_on_ms:  {unit: ms, range: [0, 500], default: 0}
  ramp_off_ms: {unit: ms, range: [0, 500], default: 0}

signals:
  # Clusters: back = sensors 1-4 (heel to midfoot, lateral), front = sensors 5-8 (midfoot
  # medial to toe). The 2-sensor variant keeps sensor 1 (heel: first contact) and sensor 7
  # (first metatarsal head: loaded from foot flat through push-off, among the last to unload).
  fs8: "framework == foot_sensors"
  fs2: "framework == foot_sensors_2"
  av:  "framework == actuators_velocity"
  back_l:  "if fs2 then fsr_l[0] else sum(fsr_l[0:4])"
  front_l: "if fs2 then fsr_l[6] else sum(fsr_l[4:8])"
  back_r:  "if fs2 then fsr_r[0] else sum(fsr_r[0:4])"
  front_r: "if fs2 then fsr_r[6] else sum(fsr_r[4:8])"
  # 2-sensor thresholds follow the foot's own load: its two sensors' sum averaged over a few
  # strides (two low-pass stages), so a heavier or lighter wearer, a softer insole or a weak
  # sensor scales the thresholds with the signal; fsr2_min keeps them above the noise floor.
  mean2_l: {expr: "lowpass(lowpass(fsr_l[0] + fsr_l[6], fsr2_avg_ms), fsr2_avg_ms)", unit: N}
  mean2_r: {expr: "lowpass(lowpass(fsr_r[0] + fsr_r[6], fsr2_avg_ms), fsr2_avg_ms)", unit: N}
  f_on_l:  {expr: "if fs2 then max(fsr2_on * mean2_l, fsr2_min) else fsr_on", unit: N}
  f_off_l: {expr: "if fs2 then max(fsr2_off * mean2_l, fsr2_min) else fsr_off", unit: N}
  f_on_r:  {expr: "if fs2 then max(fsr2_on * mean2_r, fsr2_min) else fsr_on", unit: N}
  f_off_r: {expr: "if fs2 then max(fsr2_off * mean2_r, fsr2_min) else fsr_off", unit: N}
  # Schmitt trigger: either cluster loaded starts stance (heel strike, or a flat or forefoot
  # landing); the whole foot unloaded starts swing. Testing the total rather than each cluster
  # keeps roll-over, when the load is split between heel and forefoot, from looking like a
  # toe-off. Thresholds tuned on gaitpdb GaCo01 (docs/evaluation.md).
  load_l:   "back_l > f_on_l or front_l > f_on_l"
  unload_l: "back_l + front_l < f_off_l"
  load_r:   "back_r > f_on_r or front_r > f_on_r"
  unload_r: "back_r + front_r < f_off_r"
  # Actuators velocity: hip flexion positive after the sign convention, lightly filtered.
  sgn: "if hip_sign == flexion_positive then 1 else -1"
  hv_l: "lowpass(sgn * hip_vel_l, hip_lp_ms)"
  hv_r: "lowpass(sgn * hip_vel_r, hip_lp_ms)"
  # For each leg, the contralateral zero crossing starts stance ...
  cross_l: "if stance_cross == upward then crosses_up(hv_r, 0) else crosses_down(hv_r, 0)"
  cross_r: "if stance_cross == upward then crosses_up(hv_l, 0) else crosses_down(hv_l, 0)"
  # ... and the ipsilateral flexion-velocity peak (found one tick late) starts swing.
  peak_l: "peak(hv_l, peak_min)"
  peak_r: "peak(hv_r, peak_min)"
  feet_ok: "valid(fsr_l, fsr_r)"
  hips_ok: "valid(hip_vel_l, hip_vel_r)"
  sensors_ok: {expr: "valid(emg, enable) and (if av then hips_ok else feet_ok)", doc: "the inputs the chosen framework needs are fresh, finite and in range"}
  tau_exo: {expr: "k_myo * clamp(emg / emg_max, 0, 1)", unit: Nm}

machines:
  leg_l:
    doc: Phase of the left leg.
    initial: stance
    states:
      stance: {min_ms: debounce_ms}
      swing:  {min_ms: debounce_ms}
    transitions:
      - {from: swing,  to: stance, when: "not av and load_l"}
      - {from: stance, to: swing,  when: "not av and unload_l"}
      - {from: swing,  to: stance, when: "av and cross_l"}
      - {from: stance, to: swing,  when: "av and peak_l"}
  leg_r:
    doc: Phase of the right leg.
    initial: stance
    states:
      stance: {min_ms: debounce_ms}
      swing:  {min_ms: debounce_ms}
    transitions:
      - {from: swing,  to: stance, when: "not av and load_r"}
      - {from: stance, to: swing,  when: "not av and unload_r"}
      - {from: swing,  to: stance, when: "av and cross_r"}
      - {from: stance, to: swing,  when: "av and peak_r"}
  gait:
    doc: Gait state and the allocation factor of each leg.
    initial: disabled
    out: {k_l: 0, k_r: 0}
    states:
      disabled:        {doc: "waiting for enable; zero torque"}
      double_stance:   {out: {k_l: k_double, k_r: k_double}}
      single_stance_l: {out: {k_l: k_single, k_r: k_swing}}
      single_stance_r: {out: {k_l: k_swing,  k_r: k_single}}
      fault:           {doc: "a needed input is stale, NaN or out of range; zero torque until inputs are good, the ramps cut short have run out and enable is released"}
    transitions:
      - {from: "*", to: fault, priority: 0, when: "not sensors_ok"}
      - {from: fault, to: disabled, after_ms: ramp_off_ms, when: "sensors_ok and not enable"}  # a ramp the fault cut short must not resume as torque
      - {from: "*", except: [fault], to: disabled, priority: 1, when: "not enable"}
      - {from: [disabled, single_stance_l, single_stance_r], to: double_stance, priority: 2, when: "enable and leg_l.stance and leg_r.stance"}
      - {from: [disabled, double_stance, single_stance_r], to: single_stance_l, priority: 2, when: "enable and leg_l.stance and leg_r.swing"}
      - {from: [disabled, double_stance, single_stance_l], to: single_stance_r, priority: 2, when: "enable and leg_r.stance and leg_l.swing"}

outputs:
  k_l: {expr: "gait.k_l", range: [0, 1], ramp: {shape: ramp, on_ms: ramp_on_ms, off_ms: ramp_off_ms}, doc: "ramped allocation factor, left"}
  k_r: {expr: "gait.k_r", range: [0, 1], ramp: {shape: ramp, on_ms: ramp_on_ms, off_ms: ramp_off_ms}, doc: "ramped allocation factor, right"}
  tau_l: {expr: "if gait.fault then 0 else k_l * tau_exo", unit: Nm, range: [0, 40], doc: "left hip torque command"}
  tau_r: {expr: "if gait.fault then 0 else k_r * tau_exo", unit: Nm, range: [0, 40], doc: "right hip torque command"}

invariants:
  - {name: torque_bounded, expr: "tau_l >= 0 and tau_l <= k_myo and tau_r >= 0 and tau_r <= k_myo"}
  - {name: fault_is_zero, expr: "gait.fault -> tau_l == 0 and tau_r == 0"}
  - {name: disabled_settles_to_zero, expr: "gait.disabled and settled(k_l) and settled(k_r) -> tau_l == 0 and tau_r == 0"}
  - {name: swing_leg_free_r, expr: "k_swing == 0 and gait.single_stance_l and settled(k_r) -> tau_r == 0"}
  - {name: swing_leg_free_l, expr: "k_swing == 0 and gait.single_stance_r and settled(k_l) -> tau_l == 0"}
  - {name: factors_in_unit_range, expr: "k_l >= 0 and k_l <= 1 and k_r >= 0 and k_r <= 1"}

safety:
  fault_bound_ms: 10
