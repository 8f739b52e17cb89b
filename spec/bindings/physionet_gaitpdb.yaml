# Column binding for the PhysioNet gaitpdb insole recordings (8 force sensors per foot, 100 Hz).
binding: 1
doc: PhysioNet gaitpdb force insoles; EMG is not recorded, so it is held at a stated constant.
match: [fsr_l1_N, fsr_r8_N, grf_l_N]
time: {column: time_s, rate_hz: 100}
inputs:
  fsr_l: {columns: [fsr_l1_N, fsr_l2_N, fsr_l3_N, fsr_l4_N, fsr_l5_N, fsr_l6_N, fsr_l7_N, fsr_l8_N]}
  fsr_r: {columns: [fsr_r1_N, fsr_r2_N, fsr_r3_N, fsr_r4_N, fsr_r5_N, fsr_r6_N, fsr_r7_N, fsr_r8_N]}
  emg: {constant: 0.6}
  enable: {constant: 1}
reference:
  contact_l: contact_l
  contact_r: contact_r
