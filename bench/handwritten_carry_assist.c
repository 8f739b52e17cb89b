/* Hand-written carry_assist step, written directly from spec/carry_assist.yaml as an embedded
 * engineer would without a generator: per-leg arrays, each leg on its foot rules or its hip
 * rules (never both tested), the insole range checks done once, a tick counter only for the
 * fault wait (the gait machine's only timed transition). It keeps the reference semantics bit
 * for bit: the filters, prev() values and stuck-detection counters advance every tick whatever
 * the framework, the ramps and saturations round as the spec's model does.
 * bench/step_cost.py checks that it and the generated step give identical outputs. */
#include "handwritten_carry_assist.h"

static uint32_t ms_to_ticks(double ms)
{
    const double t = ms * 100.0 / 1000.0;
    uint32_t n;
    if (!(t > 0.0)) {
        return 0u;
    }
    if (t >= 4294967295.0) {
        return UINT32_MAX;
    }
    n = (uint32_t)t;
    return ((double)n < t) ? n + 1u : n;
}

void hw_params_init(hw_params *p)
{
    p->framework = HW_FOOT_SENSORS;
    p->k_myo = 10.0f;
    p->emg_max = 1.0f;
    p->k_double = 0.5f;
    p->k_single = 0.5f;
    p->k_swing = 0.0f;
    p->fsr_on = 110.0f;
    p->fsr_off = 100.0f;
    p->fsr2_on = 0.4f;
    p->fsr2_off = 0.2f;
    p->fsr2_avg_ms = 1000.0f;
    p->fsr2_min = 10.0f;
    p->hip_sign = 0u;
    p->stance_cross = 0u;
    p->peak_min = 90.0f;
    p->hip_lp_ms = 0.0f;
    p->debounce_ms = 100.0f;
    p->ramp = HW_RAMP_NONE;
    p->ramp_on_ms = 100.0f;
    p->ramp_off_ms = 100.0f;
    p->stuck_tol = 1.0f;
    p->stuck_ms = 1500.0f;
    p->moving_ms = 1000.0f;
    p->return_ms = 1000.0f;
    p->stuck_ticks = ms_to_ticks((double)p->stuck_ms);
    p->moving_ticks = ms_to_ticks((double)p->moving_ms);
    p->return_ticks = ms_to_ticks((double)p->return_ms);
    p->debounce_ticks = ms_to_ticks((double)p->debounce_ms);
    p->ramp_on_ticks = ms_to_ticks((double)p->ramp_on_ms);
    p->ramp_off_ticks = ms_to_ticks((double)p->ramp_off_ms);
    p->lp_alpha = (float)(10.0 / ((double)p->hip_lp_ms + 10.0));
    p->load_alpha = (float)(10.0 / ((double)p->fsr2_avg_ms + 10.0));
}

void hw_set_framework(hw_params *p, uint8_t framework)
{
    p->framework = framework;
}

void hw_set_ramp(hw_params *p, uint8_t shape, float on_ms, float off_ms)
{
    p->ramp = shape;
    p->ramp_on_ms = on_ms;
    p->ramp_off_ms = off_ms;
    p->ramp_on_ticks = ms_to_ticks((double)on_ms);
    p->ramp_off_ticks = ms_to_ticks((double)off_ms);
}

void hw_init(hw_state *s)
{
    int i;
    for (i = 0; i < 2; i++) {
        s->src[i] = HW_SRC_FEET;
        s->leg[i] = HW_STANCE;
        s->prev_sum[i] = s->prev_back[i] = s->prev_front[i] = 0.0f;
        s->still_sum[i] = s->still_back[i] = s->still_front[i] = s->usable[i] = 0u;
        s->leg_ticks[i] = 0u;
        s->lp[i] = 0.0f;
        s->prev[i] = 0.0f;
        s->prev2[i] = 0.0f;
        s->load[i][0] = s->load[i][1] = 0.0f;
        s->ramp[i].y = 0.0f;
        s->ramp[i].start = 0.0f;
        s->ramp[i].target = 0.0f;
        s->ramp[i].k = 0u;
        s->ramp[i].n = 0u;
    }
    s->gait = HW_DISABLED;
    s->fault_ticks = 0u;
    s->started = false;
}

/* All 8 sensors within [lo, hi] (false for NaN). Counted without an early exit: an insole is
 * checked every tick (its return timer runs whatever the framework), and the loop without
 * branches lets the compiler test four sensors at a time. */
static inline bool in_range(const float *x, float lo, float hi)
{
    unsigned n = 0u;
    int k;
    for (k = 0; k < 8; k++) {
        n += (unsigned)(x[k] >= lo) & (unsigned)(x[k] <= hi);
    }
    return n == 8u;
}

static inline float shape(uint8_t which, float x)
{
    switch (which) {
    case HW_RAMP_LINEAR:
        return x;
    case HW_RAMP_SMOOTHSTEP:
        return x * x * (3.0f - 2.0f * x);
    case HW_RAMP_MINJERK:
        return x * x * x * (10.0f + x * (6.0f * x - 15.0f));
    default: {
        const float u = 3.1415927f * (x - 0.5f);
        const float u2 = u * u;
        const float sn = u * (1.0f + u2 * (-0.16666667f + u2 * (0.008333334f + u2 * (-1.984127e-04f
                         + u2 * (2.7557319e-06f + u2 * -2.5052108e-08f)))));
        return 0.5f + 0.5f * sn;
    }
    }
}

static inline float ramp_to(hw_ramp *r, const hw_params *p, bool first, float v)
{
    if (first) {
        r->y = v;
        r->start = v;
        r->target = v;
    } else if (v != r->target) {
        r->start = r->y;
        r->target = v;
        r->k = 0u;
        r->n = p->ramp == HW_RAMP_NONE ? 0u : (v > r->start ? p->ramp_on_ticks : p->ramp_off_ticks);
    }
    if (r->k < r->n) {
        r->k++;
    }
    if (r->k >= r->n) {
        r->y = v;
    } else {
        r->y = r->start + (v - r->start) * shape(p->ramp, (float)r->k / (float)r->n);
    }
    return r->y;
}

static inline float saturate(float v, float hi)
{
    if (!((v - v) == 0.0f)) {
        return 0.0f;
    }
    return v < 0.0f ? 0.0f : (v > hi ? hi : v);
}

/* Low-pass the hip velocity and shift its history (every tick, whatever the framework). */
static inline void hip_filter(float x, bool first, float alpha, float *lp, float *prev, float *prev2,
                              float *hv, float *pv, float *pv2)
{
    const float y = *lp;
    const float h = (first || !((y - y) == 0.0f)) ? x : y + alpha * (x - y);
    const float p1 = first ? h : *prev;
    *pv2 = first ? p1 : *prev2;
    *lp = h;
    *prev2 = p1;
    *prev = h;
    *hv = h;
    *pv = p1;
}

static inline float lowpass_f(float x, bool first, float alpha, float y)
{
    return (first || !((y - y) == 0.0f)) ? x : y + alpha * (x - y);
}

static inline void load_filter(float x, bool first, float alpha, float *stage)
{
    stage[0] = lowpass_f(x, first, alpha, stage[0]);
    stage[1] = lowpass_f(stage[0], first, alpha, stage[1]);
}

static inline float max_f(float a, float b)
{
    return a > b ? a : b;
}

/* One leg's phase: Schmitt trigger on its foot (either cluster loaded starts stance, the whole
 * foot unloaded starts swing), or (on the hips: actuators velocity, or its insole's fallback) its own velocity peak ends stance and the
 * other leg's zero crossing ends swing; both only after the debounce time. */
static inline void leg_update(uint8_t *leg, uint32_t *ticks, const hw_params *p, bool hips, float back,
                              float front, float load, float hv, float pv, float pv2, float hv_other, float pv_other)
{
    const bool stance = *leg == HW_STANCE;
    uint32_t t = *ticks;
    bool go = false;
    if (t < UINT32_MAX) {
        t++;
    }
    if (t >= p->debounce_ticks) {
        if (hips) {
            if (stance) {
                go = pv >= p->peak_min && pv > pv2 && hv <= pv;
            } else {
                go = p->stance_cross == 0u ? (pv_other < 0.0f && hv_other >= 0.0f) : (pv_other > 0.0f && hv_other <= 0.0f);
            }
        } else {
            const bool two = p->framework == HW_FOOT_SENSORS_2;
            if (stance) {
                const float off = two ? max_f(p->fsr2_off * load, p->fsr2_min) : p->fsr_off;
                go = back + front < off;
            } else {
                const float on = two ? max_f(p->fsr2_on * load, p->fsr2_min) : p->fsr_on;
                go = back > on || front > on;
            }
        }
    }
    if (go) {
        *leg = stance ? HW_SWING : HW_STANCE;
        t = 0u;
    }
    *ticks = t;
}

/* Ticks in a row a condition has held, saturating (held(b, ms) is count > ticks). */
static inline uint32_t count_if(uint32_t n, bool b)
{
    return b ? (n < UINT32_MAX ? n + 1u : n) : 0u;
}

static inline float abs_f(float x)
{
    return x < 0.0f ? -x : x;
}

/* One foot's stuck detection, first half: its clusters and whether its total force moved within
 * moving_ms. Runs every tick whatever the framework (prev() and held() are stateful). */
static inline bool foot_moving(hw_state *s, const hw_params *p, int i, bool first, float sum)
{
    const float prev = first ? sum : s->prev_sum[i];
    s->prev_sum[i] = sum;
    s->still_sum[i] = count_if(s->still_sum[i], abs_f(sum - prev) <= p->stuck_tol);
    return !(s->still_sum[i] > p->moving_ticks);
}

/* Second half: a cluster still for stuck_ms while the other foot moves is stuck; returns whether
 * the insole is usable (valid and not stuck) and counts how long it has been. */
static inline bool foot_usable(hw_state *s, const hw_params *p, int i, bool first, float back, float front,
                               bool other_moving, bool valid)
{
    const float pb = first ? back : s->prev_back[i];
    const float pf = first ? front : s->prev_front[i];
    bool usable;
    s->prev_back[i] = back;
    s->still_back[i] = count_if(s->still_back[i], abs_f(back - pb) <= p->stuck_tol && other_moving);
    s->prev_front[i] = front;
    s->still_front[i] = count_if(s->still_front[i], abs_f(front - pf) <= p->stuck_tol && other_moving);
    usable = valid && !(s->still_back[i] > p->stuck_ticks || s->still_front[i] > p->stuck_ticks);
    s->usable[i] = count_if(s->usable[i], usable);
    return usable;
}

/* A leg's phase source: onto the hips while its insole is unusable (framework auto), back once
 * the insole has been usable for return_ms, or at once when the hips fail and it is usable. */
static inline void source_update(uint8_t *src, const hw_params *p, bool fallback, bool usable, uint32_t usable_n,
                                 bool hips_ok)
{
    if (*src == HW_SRC_FEET) {
        if (fallback && !usable && hips_ok) {
            *src = HW_SRC_HIPS;
        }
    } else if (!fallback || (usable && !hips_ok) || usable_n > p->return_ticks) {
        *src = HW_SRC_FEET;
    }
}

void hw_step(hw_state *s, const hw_params *p, const hw_inputs *in, hw_outputs *out)
{
    const bool first = !s->started;
    const bool av = p->framework == HW_ACTUATORS_VELOCITY;
    const bool two = p->framework == HW_FOOT_SENSORS_2;
    const bool fallback = p->framework == HW_AUTO;
    const float sgn = p->hip_sign == 0u ? 1.0f : -1.0f;
    const float *fl = in->fsr_l, *fr = in->fsr_r;
    const bool ok_l = in->fsr_l_age_ms <= 30u && in_range(fl, 0.0f, 3000.0f);
    const bool ok_r = in->fsr_r_age_ms <= 30u && in_range(fr, 0.0f, 3000.0f);
    const bool hips_ok = in->hip_vel_l_age_ms <= 30u && in->hip_vel_l >= -1000.0f && in->hip_vel_l <= 1000.0f
        && in->hip_vel_r_age_ms <= 30u && in->hip_vel_r >= -1000.0f && in->hip_vel_r <= 1000.0f;
    const float back_l = two ? fl[0] : ((fl[0] + fl[1]) + fl[2]) + fl[3];
    const float front_l = two ? fl[6] : ((fl[4] + fl[5]) + fl[6]) + fl[7];
    const float back_r = two ? fr[0] : ((fr[0] + fr[1]) + fr[2]) + fr[3];
    const float front_r = two ? fr[6] : ((fr[4] + fr[5]) + fr[6]) + fr[7];
    float hv_l, pv_l, pv2_l, hv_r, pv_r, pv2_r;
    bool moving_l, moving_r, usable_l, usable_r;

    /* The 2-sensor insole's mean load: two low-pass stages of heel + metatarsal, every tick. */
    load_filter(fl[0] + fl[6], first, p->load_alpha, s->load[0]);
    load_filter(fr[0] + fr[6], first, p->load_alpha, s->load[1]);
    hip_filter(sgn * in->hip_vel_l, first, p->lp_alpha, &s->lp[0], &s->prev[0], &s->prev2[0], &hv_l, &pv_l, &pv2_l);
    hip_filter(sgn * in->hip_vel_r, first, p->lp_alpha, &s->lp[1], &s->prev[1], &s->prev2[1], &hv_r, &pv_r, &pv2_r);
    moving_l = foot_moving(s, p, 0, first, back_l + front_l);
    moving_r = foot_moving(s, p, 1, first, back_r + front_r);
    usable_l = foot_usable(s, p, 0, first, back_l, front_l, moving_r, ok_l);
    usable_r = foot_usable(s, p, 1, first, back_r, front_r, moving_l, ok_r);
    source_update(&s->src[0], p, fallback, usable_l, s->usable[0], hips_ok);
    source_update(&s->src[1], p, fallback, usable_r, s->usable[1], hips_ok);
    leg_update(&s->leg[0], &s->leg_ticks[0], p, av || s->src[0] == HW_SRC_HIPS, back_l, front_l, s->load[0][1],
               hv_l, pv_l, pv2_l, hv_r, pv_r);
    leg_update(&s->leg[1], &s->leg_ticks[1], p, av || s->src[1] == HW_SRC_HIPS, back_r, front_r, s->load[1][1],
               hv_r, pv_r, pv2_r, hv_l, pv_l);

    /* Gait: fault, disabled, or the phase the legs give. */
    {
        const bool ok = in->emg_age_ms <= 100u && in->emg >= 0.0f && in->emg <= 1.0f && in->enable_age_ms <= 100u
            && (av ? hips_ok : fallback ? (usable_l || hips_ok) && (usable_r || hips_ok) : ok_l && ok_r);
        uint8_t g = s->gait;
        float k_l, k_r;
        if (g == HW_FAULT) {
            /* wait ramp_off_ms: a ramp the fault cut short must not resume as torque */
            if (s->fault_ticks < UINT32_MAX) {
                s->fault_ticks++;
            }
            if (s->fault_ticks >= p->ramp_off_ticks && ok && !in->enable) {
                g = HW_DISABLED;
            }
        } else if (!ok) {
            g = HW_FAULT;
            s->fault_ticks = 0u;
        } else if (!in->enable) {
            g = HW_DISABLED;
        } else {
            const bool l = s->leg[0] == HW_STANCE, r = s->leg[1] == HW_STANCE;
            if (l && r) {
                g = HW_DOUBLE;
            } else if (l) {
                g = HW_SINGLE_L;
            } else if (r) {
                g = HW_SINGLE_R;
            }
        }
        s->gait = g;
        switch (g) {
        case HW_DOUBLE:
            k_l = p->k_double;
            k_r = p->k_double;
            break;
        case HW_SINGLE_L:
            k_l = p->k_single;
            k_r = p->k_swing;
            break;
        case HW_SINGLE_R:
            k_l = p->k_swing;
            k_r = p->k_single;
            break;
        default:
            k_l = 0.0f;
            k_r = 0.0f;
            break;
        }
        out->k_l = saturate(ramp_to(&s->ramp[0], p, first, k_l), 1.0f);
        out->k_r = saturate(ramp_to(&s->ramp[1], p, first, k_r), 1.0f);
        if (g == HW_FAULT) {
            out->tau_l = 0.0f;
            out->tau_r = 0.0f;
        } else {
            const float e = in->emg / p->emg_max;
            const float tau = p->k_myo * (e < 0.0f ? 0.0f : (e > 1.0f ? 1.0f : e));
            out->tau_l = saturate(out->k_l * tau, 40.0f);
            out->tau_r = saturate(out->k_r * tau, 40.0f);
        }
    }
    out->source_l = s->src[0] == HW_SRC_HIPS ? 1.0f : 0.0f;
    out->source_r = s->src[1] == HW_SRC_HIPS ? 1.0f : 0.0f;
    s->started = true;
}
