# A small spec for held(): a press counts once the force has stayed above a level for
# hold_ms; a short held() on the enable, one in a branch that is not always taken, and two
# structurally identical calls that share one counter.
gaitspec: 1
name: held_small
doc: One force sensor and an enable; held() with a parameter, a literal, zero and a branch.
rate_hz: 100
real: float32

inputs:
  force:  {unit: N, range: [0, 1000], fresh_ms: 30}
  enable: {type: bool, fresh_ms: 100}

params:
  level:   {unit: N, range: [0, 1000], default: 100}
  hold_ms: {unit: ms, range: [0, 500], default: 50}

signals:
  pressed: "valid(force) and force > level"
  pressed_long: "held(pressed, hold_ms)"
  settled_on: "held(enable, 25)"
  instant: "held(pressed, 0)"
  branch: "if enable then held(force > 2 * level, 30) else false"
  again: "held(pressed, hold_ms) and settled_on"

machines:
  press:
    initial: idle
    out: {g: 0}
    states:
      idle: {}
      active: {out: {g: 1}}
    transitions:
      - {from: idle, to: active, when: "again"}
      - {from: active, to: idle, when: "not pressed_long or not enable"}

outputs:
  g:        {expr: "press.g", range: [0, 1]}
  long_o:   {expr: "if pressed_long then 1 else 0", range: [0, 1]}
  on_o:     {expr: "if settled_on then 1 else 0", range: [0, 1]}
  instant_o: {expr: "if instant then 1 else 0", range: [0, 1]}
  branch_o: {expr: "if branch then 1 else 0", range: [0, 1]}

invariants:
  - {name: instant_is_pressed, expr: "instant == pressed"}
  - {name: active_needs_long, expr: "press.active -> pressed_long"}
