# CAN binding of the default spec (carry_assist.yaml) to carry_assist.dbc: the paper's set-up
# with the project's own drive frames. Scale, offset, range and unit of every value come from
# the DBC; this file only says which signal carries which input and output.
can: 1
doc: Two insoles in pages, EMG, enable and two hip drives with the own command frame, at 100 Hz.
dbc: ../carry_assist.dbc
bitrate: 1000000
sync: Sync
inputs:
  fsr_l: {message: Insole_L, signals: [Fsr1, Fsr2, Fsr3, Fsr4, Fsr5, Fsr6, Fsr7, Fsr8]}
  fsr_r: {message: Insole_R, signals: [Fsr1, Fsr2, Fsr3, Fsr4, Fsr5, Fsr6, Fsr7, Fsr8]}
  hip_vel_l: {message: DriveState_L, signal: Velocity}
  hip_vel_r: {message: DriveState_R, signal: Velocity}
  emg: {message: Emg, signal: Envelope}
  enable: {message: Enable, signal: Enable}
drives:
  left: {protocol: gaitspec, output: tau_l, command: DriveCmd_L, torque: Torque, counter: Counter, reply: DriveState_L, position: Position}
  right: {protocol: gaitspec, output: tau_r, command: DriveCmd_R, torque: Torque, counter: Counter, reply: DriveState_R, position: Position}
status: {message: Status, machine: gait, gait_state: GaitState, fault_bits: FaultBits, tick: Tick, spec_hash: SpecHash, outputs: {source_l: SourceL, source_r: SourceR}}
heartbeat: {message: Heartbeat, state: State, tick: Tick}
params: {set: ParamSet, ack: ParamAck, index: Index, value: Value, result: Result}
