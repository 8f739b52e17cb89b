# CAN binding of the 1 kHz test spec (carry_assist_1khz.yaml) to carry_assist_1khz.dbc: CubeMars
# AK drives in MIT mode (torque only) on both hips, commanded and replying every tick.
can: 1
doc: The paper's sensors with AK80-9 drives in MIT mode, at 1 kHz.
dbc: carry_assist_1khz.dbc
bitrate: 1000000
sync: Sync
inputs:
  fsr_l: {message: Insole_L, signals: [Fsr1, Fsr2, Fsr3, Fsr4, Fsr5, Fsr6, Fsr7, Fsr8]}
  fsr_r: {message: Insole_R, signals: [Fsr1, Fsr2, Fsr3, Fsr4, Fsr5, Fsr6, Fsr7, Fsr8]}
  hip_vel_l: {message: AK_Reply, signal: V_1, convert: "rad/s -> deg/s"}
  hip_vel_r: {message: AK_Reply, signal: V_2, convert: "rad/s -> deg/s"}
  emg: {message: Emg, signal: Envelope}
  enable: {message: Enable, signal: Enable}
drives:
  left: {protocol: ak_mit, output: tau_l, motor_id: 1, command: AK_Cmd_1, reply: AK_Reply, position: P_1,
         p_range: [-12.5, 12.5], v_range: [-50, 50], t_range: [-18, 18]}
  right: {protocol: ak_mit, output: tau_r, motor_id: 2, command: AK_Cmd_2, reply: AK_Reply, position: P_2,
          p_range: [-12.5, 12.5], v_range: [-50, 50], t_range: [-18, 18]}
status: {message: Status, machine: gait, gait_state: GaitState, fault_bits: FaultBits, tick: Tick, spec_hash: SpecHash, outputs: {source_l: SourceL, source_r: SourceR}}
heartbeat: {message: Heartbeat, state: State, tick: Tick}
params: {set: ParamSet, ack: ParamAck, index: Index, value: Value, result: Result}
