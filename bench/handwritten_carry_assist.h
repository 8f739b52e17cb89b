/* Hand-written carry_assist controller: the baseline that bench/step_cost.py compares the
 * generated step against. Same inputs, parameters and outputs as spec/carry_assist.yaml. */
#ifndef HANDWRITTEN_CARRY_ASSIST_H
#define HANDWRITTEN_CARRY_ASSIST_H

#include <stdbool.h>
#include <stdint.h>

enum { HW_FOOT_SENSORS = 0, HW_FOOT_SENSORS_2 = 1, HW_ACTUATORS_VELOCITY = 2, HW_AUTO = 3 };
enum { HW_RAMP_NONE = 0, HW_RAMP_LINEAR = 1, HW_RAMP_SMOOTHSTEP = 2, HW_RAMP_MINJERK = 3, HW_RAMP_COSINE = 4 };
enum { HW_STANCE = 0, HW_SWING = 1 };
enum { HW_SRC_FEET = 0, HW_SRC_HIPS = 1 };
enum { HW_DISABLED = 0, HW_DOUBLE = 1, HW_SINGLE_L = 2, HW_SINGLE_R = 3, HW_FAULT = 4 };

typedef struct {
    float fsr_l[8];
    uint32_t fsr_l_age_ms;
    float fsr_r[8];
    uint32_t fsr_r_age_ms;
    float hip_vel_l;
    uint32_t hip_vel_l_age_ms;
    float hip_vel_r;
    uint32_t hip_vel_r_age_ms;
    float emg;
    uint32_t emg_age_ms;
    bool enable;
    uint32_t enable_age_ms;
} hw_inputs;

typedef struct {
    uint8_t framework;
    float k_myo, emg_max, k_double, k_single, k_swing;
    float fsr_on, fsr_off, fsr2_on, fsr2_off, fsr2_avg_ms, fsr2_min;
    uint8_t hip_sign, stance_cross;
    float peak_min, hip_lp_ms, debounce_ms;
    uint8_t ramp;
    float ramp_on_ms, ramp_off_ms;
    float stuck_tol, stuck_ms, moving_ms, return_ms;
    /* derived */
    uint32_t debounce_ticks, ramp_on_ticks, ramp_off_ticks;
    uint32_t stuck_ticks, moving_ticks, return_ticks;
    float lp_alpha, load_alpha;
} hw_params;

typedef struct {
    float y, start, target;
    uint32_t k, n;
} hw_ramp;

typedef struct {
    uint8_t src[2]; /* phase source of each leg: 0 left, 1 right */
    uint8_t leg[2];
    uint32_t leg_ticks[2];
    uint8_t gait;
    uint32_t fault_ticks; /* ticks in fault (the only state whose time is read) */
    float lp[2];    /* filtered hip velocity */
    float prev[2];  /* its value one tick ago */
    float prev2[2]; /* two ticks ago */
    float load[2][2]; /* per foot: the 2-sensor load after the first and the second low-pass */
    hw_ramp ramp[2];
    /* per foot, stuck-insole detection: the last tick's total, back and front cluster force, and
     * how many ticks in a row the total, the back and the front have been still, and the insole usable */
    float prev_sum[2], prev_back[2], prev_front[2];
    uint32_t still_sum[2], still_back[2], still_front[2], usable[2];
    bool started;
} hw_state;

typedef struct {
    float k_l, k_r, tau_l, tau_r, source_l, source_r;
} hw_outputs;

void hw_params_init(hw_params *p);
void hw_set_framework(hw_params *p, uint8_t framework);
void hw_set_ramp(hw_params *p, uint8_t shape, float on_ms, float off_ms);
void hw_init(hw_state *s);
void hw_step(hw_state *s, const hw_params *p, const hw_inputs *in, hw_outputs *out);

#endif
