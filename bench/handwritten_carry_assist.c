/* Hand-written carry_assist step, written directly from spec/carry_assist.yaml as an embedded
 * engineer would without a generator (as of the spec's defaults and signals when it was written): per-leg arrays, lazily evaluated checks (the foot sensors
 * are only summed and range-checked in the foot-sensor frameworks, the hip detectors only
 * evaluated in the actuators-velocity one), no tick counter for the gait machine (nothing reads
 * it). It keeps the reference semantics bit for bit: the filters and prev() values advance every
 * tick whatever the framework, the ramps and saturations round as the spec's model does.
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
    p->ramp_on_ms = 0.0f;
    p->ramp_off_ms = 0.0f;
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
        s->leg[i] = HW_STANCE;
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
    s->started = false;
}

static inline bool in_range(const float *x, float lo, float hi)
{
    int k;
    for (k = 0; k < 8; k++) {
        if (!(x[k] >= lo && x[k] <= hi)) {
            return false;
        }
    }
    return true;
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
 * foot unloaded starts swing), or (actuators velocity) its own velocity peak ends stance and the
 * other leg's zero crossing ends swing; both only after the debounce time. */
static inline void leg_update(uint8_t *leg, uint32_t *ticks, const hw_params *p, bool av, const float *f,
                              float load, float hv, float pv, float pv2, float hv_other, float pv_other)
{
    const bool stance = *leg == HW_STANCE;
    uint32_t t = *ticks;
    bool go = false;
    if (t < UINT32_MAX) {
        t++;
    }
    if (t >= p->debounce_ticks) {
        if (av) {
            if (stance) {
                go = pv >= p->peak_min && pv > pv2 && hv <= pv;
            } else {
                go = p->stance_cross == 0u ? (pv_other < 0.0f && hv_other >= 0.0f) : (pv_other > 0.0f && hv_other <= 0.0f);
            }
        } else {
            const bool two = p->framework == HW_FOOT_SENSORS_2;
            const float back = two ? f[0] : ((f[0] + f[1]) + f[2]) + f[3];
            const float front = two ? f[6] : ((f[4] + f[5]) + f[6]) + f[7];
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

void hw_step(hw_state *s, const hw_params *p, const hw_inputs *in, hw_outputs *out)
{
    const bool first = !s->started;
    const bool av = p->framework == HW_ACTUATORS_VELOCITY;
    const float sgn = p->hip_sign == 0u ? 1.0f : -1.0f;
    float hv_l, pv_l, pv2_l, hv_r, pv_r, pv2_r;

    hip_filter(sgn * in->hip_vel_l, first, p->lp_alpha, &s->lp[0], &s->prev[0], &s->prev2[0], &hv_l, &pv_l, &pv2_l);
    hip_filter(sgn * in->hip_vel_r, first, p->lp_alpha, &s->lp[1], &s->prev[1], &s->prev2[1], &hv_r, &pv_r, &pv2_r);
    /* The 2-sensor insole's mean load: two low-pass stages of heel + metatarsal, every tick. */
    load_filter(in->fsr_l[0] + in->fsr_l[6], first, p->load_alpha, s->load[0]);
    load_filter(in->fsr_r[0] + in->fsr_r[6], first, p->load_alpha, s->load[1]);
    leg_update(&s->leg[0], &s->leg_ticks[0], p, av, in->fsr_l, s->load[0][1], hv_l, pv_l, pv2_l, hv_r, pv_r);
    leg_update(&s->leg[1], &s->leg_ticks[1], p, av, in->fsr_r, s->load[1][1], hv_r, pv_r, pv2_r, hv_l, pv_l);

    /* Gait: fault, disabled, or the phase the legs give. */
    {
        const bool ok = in->emg_age_ms <= 100u && in->emg >= 0.0f && in->emg <= 1.0f && in->enable_age_ms <= 100u
            && (av ? (in->hip_vel_l_age_ms <= 30u && in->hip_vel_l >= -1000.0f && in->hip_vel_l <= 1000.0f
                      && in->hip_vel_r_age_ms <= 30u && in->hip_vel_r >= -1000.0f && in->hip_vel_r <= 1000.0f)
                   : (in->fsr_l_age_ms <= 30u && in_range(in->fsr_l, 0.0f, 3000.0f)
                      && in->fsr_r_age_ms <= 30u && in_range(in->fsr_r, 0.0f, 3000.0f)));
        uint8_t g = s->gait;
        float k_l, k_r;
        if (g == HW_FAULT) {
            if (ok && !in->enable) {
                g = HW_DISABLED;
            }
        } else if (!ok) {
            g = HW_FAULT;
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
    s->started = true;
}
