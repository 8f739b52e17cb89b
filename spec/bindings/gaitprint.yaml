# Column binding for the NONAN GaitPrint hip recordings (IMU suit, 200 Hz).
binding: 1
doc: GaitPrint hip angular velocity stands in for the actuator encoders; EMG held constant.
match: [hip_vel_l_dps, hip_vel_r_dps]
time: {column: time_s, rate_hz: 200}
inputs:
  hip_vel_l: {column: hip_vel_l_dps}
  hip_vel_r: {column: hip_vel_r_dps}
  emg: {constant: 0.6}
  enable: {constant: 1}
reference:
  contact_l: contact_l
  contact_r: contact_r
