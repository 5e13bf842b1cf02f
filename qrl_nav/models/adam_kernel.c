/* Copyright 2026 The qrl_nav authors */
/* SPDX-License-Identifier: Apache-2.0
 *
 * One Adam step over a flat float32 weight buffer, in one pass, rounding as torch does.
 *
 * torch's single-tensor Adam runs, per element (float32, opmath float):
 *   exp_avg.lerp_(grad, 1 - beta1)            m = fma(w1, g - m, m)       (weight < 0.5)
 *   exp_avg_sq.mul_(beta2)                    v = v * beta2
 *             .addcmul_(grad, grad, 1 - beta2)  v = fma(w2 * g, g, v)
 *   denom = (exp_avg_sq.sqrt() / bc2).add_(eps) d = sqrt(v) / bc2 + eps
 *   param.addcdiv_(exp_avg, denom, -step_size)  p = p + (-step_size * m) / d
 * and its sqrt of a float tensor is MKL's vsSqrt (not correctly rounded), so the caller
 * passes torch's own vsSqrt; qrl_nav/learner/optim.py checks the result against torch's operations
 * before it uses this kernel. Build with -ffp-contract=off: the fmas above are explicit and
 * no other product may fuse.
 */
#include <math.h>

typedef void (*unary_fn)(int n, const float *a, float *y);

#define BLOCK 1024  /* elements per vsSqrt call: the roots stay in L1 */

void qrl_adam(long n, float *restrict param, const float *restrict grad,
              float *restrict exp_avg, float *restrict exp_avg_sq, float one_minus_beta1,
              float beta2, float one_minus_beta2, float bias_correction2_sqrt, float eps,
              float neg_step_size, unary_fn vs_sqrt)
{
    float root[BLOCK];
    for (long start = 0; start < n; start += BLOCK) {
        long count = n - start < BLOCK ? n - start : BLOCK;
        float *m = exp_avg + start, *v = exp_avg_sq + start, *p = param + start;
        const float *g = grad + start;
        for (long i = 0; i < count; i++) {
            m[i] = fmaf(one_minus_beta1, g[i] - m[i], m[i]);
            v[i] = fmaf(one_minus_beta2 * g[i], g[i], v[i] * beta2);
        }
        vs_sqrt((int)count, v, root);
        for (long i = 0; i < count; i++) {
            float denom = root[i] / bias_correction2_sqrt + eps;
            p[i] = p[i] + neg_step_size * m[i] / denom;
        }
    }
}
