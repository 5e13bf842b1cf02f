// SPDX-License-Identifier: Apache-2.0
/*
 * Fused forward pass and adjoint backward pass of the re-uploading circuit of
 * qrl_nav/models/quantum.py, for one whole batch in one call.
 *
 * Samples are vectorised, not amplitudes: LANES samples go through every loop together,
 * one SIMD lane each, so every gate is one plain loop over amplitude pairs whose body is a
 * handful of vector FMAs, whatever the qubit. A state is held as (amplitude, part, lane):
 * amplitude a's real parts of the LANES samples, then their imaginary parts.
 *
 * Conventions (the same as quantum.py): wire 0 is the most significant amplitude bit; a
 * single-qubit unitary is a quaternion a = (a0, a1, a2, a3) with
 * U = a0 I - i (a1 X + a2 Y + a3 Z); a rotation R_axis(t) is (cos t/2, sin t/2 e_axis);
 * the quaternion of U_p U_q is the Hamilton product p q.
 *
 * Backward is the adjoint method: with the cotangents g of the outputs, O = sum_m g_m Z_m
 * and E = <psi|O|psi>, dE = 2 Re <phi|d psi> for phi = O psi. Walking the gates in reverse,
 * psi <- U^dagger psi and phi <- U^dagger phi, and between the two the gradient of E with
 * respect to the gate's quaternion is 2 Re <phi| dU/da_i |psi>. The quaternion of each
 * (layer, qubit) is the product of its rotations; its gradient reaches each rotation angle
 * through prefix products (dR/dt = R (0, e/2)).
 *
 * Compiled twice, for float (REAL_IS_DOUBLE undefined) and double.
 */

#include <math.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

#ifdef REAL_IS_DOUBLE
typedef double real;
#define LANES 8
#else
typedef float real;
#define LANES 16
#endif

#define AXIS_X 0
#define AXIS_Y 1
#define AXIS_Z 2

/* One rotation acting on a (layer, qubit): half-angle cosine and sine per lane. */
typedef struct {
  const real *cos_half;  /* LANES values */
  const real *sin_half;
  int axis;
} rotation;

int qrl_lanes(void) { return LANES; }

/* p <- R p for R = (c, s e_axis): the Hamilton product with a rotation on the left. */
static inline void rotate_left(real *restrict p, const real *restrict c, const real *restrict s,
                               int axis, real sign) {
  real *p0 = p, *p1 = p + LANES, *p2 = p + 2 * LANES, *p3 = p + 3 * LANES;
  for (int b = 0; b < LANES; ++b) {
    const real cb = c[b], sb = sign * s[b];
    const real q0 = p0[b], q1 = p1[b], q2 = p2[b], q3 = p3[b];
    if (axis == AXIS_X) {
      p0[b] = cb * q0 - sb * q1; p1[b] = cb * q1 + sb * q0;
      p2[b] = cb * q2 - sb * q3; p3[b] = cb * q3 + sb * q2;
    } else if (axis == AXIS_Y) {
      p0[b] = cb * q0 - sb * q2; p1[b] = cb * q1 + sb * q3;
      p2[b] = cb * q2 + sb * q0; p3[b] = cb * q3 - sb * q1;
    } else {
      p0[b] = cb * q0 - sb * q3; p1[b] = cb * q1 - sb * q2;
      p2[b] = cb * q2 + sb * q1; p3[b] = cb * q3 + sb * q0;
    }
  }
}

/* dE/dt per lane: <h, (0, e_axis / 2) p>, the derivative of R(t) p's coefficient. */
static inline void angle_gradient(const real *restrict h, const real *restrict p, int axis,
                                  real *restrict out) {
  const real *h0 = h, *h1 = h + LANES, *h2 = h + 2 * LANES, *h3 = h + 3 * LANES;
  const real *p0 = p, *p1 = p + LANES, *p2 = p + 2 * LANES, *p3 = p + 3 * LANES;
  for (int b = 0; b < LANES; ++b) {
    real dot;
    if (axis == AXIS_X) {
      dot = -h0[b] * p1[b] + h1[b] * p0[b] - h2[b] * p3[b] + h3[b] * p2[b];
    } else if (axis == AXIS_Y) {
      dot = -h0[b] * p2[b] + h1[b] * p3[b] + h2[b] * p0[b] - h3[b] * p1[b];
    } else {
      dot = -h0[b] * p3[b] - h1[b] * p2[b] + h2[b] * p1[b] + h3[b] * p0[b];
    }
    out[b] = (real)0.5 * dot;
  }
}

/* One amplitude pair (bit 0, bit 1 of the gate's qubit) through U = quaternion a. */
static inline void gate_pair(real *restrict r0, real *restrict i0, real *restrict r1,
                             real *restrict i1, const real *restrict a, real sign) {
  const real *a0 = a, *a1 = a + LANES, *a2 = a + 2 * LANES, *a3 = a + 3 * LANES;
  for (int b = 0; b < LANES; ++b) {
    /* sign -1 gives U^dagger = (a0, -a1, -a2, -a3) */
    const real c0 = a0[b], c1 = sign * a1[b], c2 = sign * a2[b], c3 = sign * a3[b];
    const real x0 = r0[b], y0 = i0[b], x1 = r1[b], y1 = i1[b];
    /* [[a0 - i a3, -a2 - i a1], [a2 - i a1, a0 + i a3]] (x0 + i y0, x1 + i y1) */
    r0[b] = c0 * x0 + c3 * y0 - c2 * x1 + c1 * y1;
    i0[b] = c0 * y0 - c3 * x0 - c2 * y1 - c1 * x1;
    r1[b] = c2 * x0 + c1 * y0 + c0 * x1 - c3 * y1;
    i1[b] = c2 * y0 - c1 * x0 + c0 * y1 + c3 * x1;
  }
}

/* Amplitude a's real parts start at state + 2 a LANES, its imaginary parts LANES later. */
#define RE(state, a) ((state) + (size_t)(2 * (a)) * LANES)
#define IM(state, a) ((state) + (size_t)(2 * (a) + 1) * LANES)

static void apply_gate(real *state, int n_qubits, int qubit, const real *a) {
  const int64_t size = (int64_t)1 << n_qubits;
  const int64_t stride = (int64_t)1 << (n_qubits - 1 - qubit);
  for (int64_t high = 0; high < size; high += 2 * stride) {
    for (int64_t a0 = high; a0 < high + stride; ++a0) {
      gate_pair(RE(state, a0), IM(state, a0), RE(state, a0 + stride), IM(state, a0 + stride),
                a, 1);
    }
  }
}

/* One gate of the adjoint sweep: psi and phi are after the gate on entry, before on exit;
 * grad (4 x LANES) accumulates 2 Re <phi_after| dU/da_i |psi_before>. */
static void adjoint_gate(real *psi, real *phi, int n_qubits, int qubit, const real *a,
                         real *restrict grad) {
  const int64_t size = (int64_t)1 << n_qubits;
  const int64_t stride = (int64_t)1 << (n_qubits - 1 - qubit);
  real acc[4][LANES];
  memset(acc, 0, sizeof acc);
  for (int64_t high = 0; high < size; high += 2 * stride) {
    for (int64_t a0 = high; a0 < high + stride; ++a0) {
      const int64_t a1 = a0 + stride;
      real *restrict sr0 = RE(psi, a0), *restrict si0 = IM(psi, a0);
      real *restrict sr1 = RE(psi, a1), *restrict si1 = IM(psi, a1);
      gate_pair(sr0, si0, sr1, si1, a, -1);
      const real *restrict fr0 = RE(phi, a0), *restrict fi0 = IM(phi, a0);
      const real *restrict fr1 = RE(phi, a1), *restrict fi1 = IM(phi, a1);
      for (int b = 0; b < LANES; ++b) {
        /* M_rs = sum conj(phi_r) psi_s: dU/da0 = I, -iX, -iY = [[0, -1], [1, 0]], -iZ */
        acc[0][b] += fr0[b] * sr0[b] + fi0[b] * si0[b] + fr1[b] * sr1[b] + fi1[b] * si1[b];
        acc[1][b] += fr0[b] * si1[b] - fi0[b] * sr1[b] + fr1[b] * si0[b] - fi1[b] * sr0[b];
        acc[2][b] += fr1[b] * sr0[b] + fi1[b] * si0[b] - fr0[b] * sr1[b] - fi0[b] * si1[b];
        acc[3][b] += fr0[b] * si0[b] - fi0[b] * sr0[b] - fr1[b] * si1[b] + fi1[b] * sr1[b];
      }
      gate_pair(RE(phi, a0), IM(phi, a0), RE(phi, a1), IM(phi, a1), a, -1);
    }
  }
  for (int i = 0; i < 4; ++i) {
    for (int b = 0; b < LANES; ++b) grad[i * LANES + b] += 2 * acc[i][b];
  }
}

static void apply_signs(real *state, int n_qubits, const real *signs) {
  const int64_t size = (int64_t)1 << n_qubits;
  for (int64_t a = 0; a < size; ++a) {
    real *re = RE(state, a), *im = IM(state, a);
    const real sign = signs[a];
    for (int b = 0; b < LANES; ++b) { re[b] *= sign; im[b] *= sign; }
  }
}

/* Product state of the qubits' columns U|0> = (a0 - i a3, a2 - i a1), wire 0 first. */
static void product_state(real *state, int n_qubits, const real *quaternions /* q x 4 x L */) {
  for (int b = 0; b < LANES; ++b) { RE(state, 0)[b] = 1; IM(state, 0)[b] = 0; }
  int64_t size = 1;
  for (int qubit = 0; qubit < n_qubits; ++qubit) {
    const real *q0 = quaternions + (size_t)qubit * 4 * LANES;
    const real *q1 = q0 + LANES, *q2 = q0 + 2 * LANES, *q3 = q0 + 3 * LANES;
    for (int64_t a = size - 1; a >= 0; --a) {
      real *restrict re = RE(state, a), *restrict im = IM(state, a);
      real *restrict re0 = RE(state, 2 * a), *restrict im0 = IM(state, 2 * a);
      real *restrict re1 = RE(state, 2 * a + 1), *restrict im1 = IM(state, 2 * a + 1);
      for (int b = 0; b < LANES; ++b) {
        const real x = re[b], y = im[b];
        /* (x + i y)(q0 - i q3) and (x + i y)(q2 - i q1) */
        re1[b] = x * q2[b] + y * q1[b]; im1[b] = y * q2[b] - x * q1[b];
        re0[b] = x * q0[b] + y * q3[b]; im0[b] = y * q0[b] - x * q3[b];
      }
    }
    size *= 2;
  }
}

typedef struct {
  int batch, n_qubits, n_layers, n_features, n_measured;
  const int32_t *measured;  /* n_measured wires */
  const int32_t *cones;     /* per layer, bit j set where qubit j's gate is applied */
  const real *enc_cos, *enc_sin;  /* (L, q, f, B) half-angle cos, sin of the encoding */
  const real *weights, *initial;  /* (L, q, 3), (q, 3) */
  const real *signs;              /* (2**q,) CZ ring diagonal */
} circuit;

/* Half-angle cos and sin of the sample-independent angles, broadcast over the lanes. */
typedef struct {
  real *cos_half, *sin_half;  /* (L + 1, q, 3, LANES): layers' variational blocks, initial */
} fixed_trig;

static int fixed_trig_init(fixed_trig *trig, const circuit *c) {
  const size_t count = (size_t)(c->n_layers + 1) * c->n_qubits * 3;
  trig->cos_half = malloc(count * LANES * sizeof(real));
  trig->sin_half = malloc(count * LANES * sizeof(real));
  if (!trig->cos_half || !trig->sin_half) return -1;
  for (size_t i = 0; i < count; ++i) {
    const size_t variational = (size_t)c->n_layers * c->n_qubits * 3;
    const real angle = i < variational ? c->weights[i] : c->initial[i - variational];
    const real cos_half = (real)cos(0.5 * (double)angle);
    const real sin_half = (real)sin(0.5 * (double)angle);
    for (int b = 0; b < LANES; ++b) {
      trig->cos_half[i * LANES + b] = cos_half;
      trig->sin_half[i * LANES + b] = sin_half;
    }
  }
  return 0;
}

static void fixed_trig_free(fixed_trig *trig) {
  free(trig->cos_half);
  free(trig->sin_half);
}

/* Per-chunk copies of the encoding's cos and sin, padded lanes set to the identity. */
static void load_encoding(const circuit *c, int start, int count, real *cos_half,
                          real *sin_half) {
  const size_t angles = (size_t)c->n_layers * c->n_qubits * c->n_features;
  for (size_t i = 0; i < angles; ++i) {
    const real *src_cos = c->enc_cos + i * c->batch + start;
    const real *src_sin = c->enc_sin + i * c->batch + start;
    for (int b = 0; b < LANES; ++b) {
      cos_half[i * LANES + b] = b < count ? src_cos[b] : 1;
      sin_half[i * LANES + b] = b < count ? src_sin[b] : 0;
    }
  }
}

/* The rotations of (layer, qubit) in the order they act; returns how many. */
static int layer_rotations(const circuit *c, const fixed_trig *trig, const real *cos_half,
                           const real *sin_half, int layer, int qubit, rotation *out) {
  int n = 0;
  const int q = c->n_qubits, f = c->n_features;
  if (layer == 0) {
    for (int t = 0; t < 3; ++t) {
      const size_t i = ((size_t)c->n_layers * q + qubit) * 3 + t;
      out[n++] = (rotation){trig->cos_half + i * LANES, trig->sin_half + i * LANES, t};
    }
  }
  for (int k = 0; k < f; ++k) {
    const size_t i = ((size_t)layer * q + qubit) * f + k;
    out[n++] = (rotation){cos_half + i * LANES, sin_half + i * LANES, k % 3};
  }
  for (int t = 0; t < 3; ++t) {
    const size_t i = ((size_t)layer * q + qubit) * 3 + t;
    out[n++] = (rotation){trig->cos_half + i * LANES, trig->sin_half + i * LANES, t};
  }
  return n;
}

/* Quaternions of every (layer, qubit) of one chunk: (L, q, 4, LANES). */
static void layer_quaternions(const circuit *c, const fixed_trig *trig, const real *cos_half,
                              const real *sin_half, rotation *rotations, real *quaternions) {
  for (int layer = 0; layer < c->n_layers; ++layer) {
    for (int qubit = 0; qubit < c->n_qubits; ++qubit) {
      real *p = quaternions + ((size_t)layer * c->n_qubits + qubit) * 4 * LANES;
      for (int b = 0; b < LANES; ++b) { p[b] = 1; p[LANES + b] = 0; }
      memset(p + 2 * LANES, 0, 2 * LANES * sizeof(real));
      const int n = layer_rotations(c, trig, cos_half, sin_half, layer, qubit, rotations);
      for (int t = 0; t < n; ++t) {
        rotate_left(p, rotations[t].cos_half, rotations[t].sin_half, rotations[t].axis, 1);
      }
    }
  }
}

/* Run one chunk to its final state. */
static void simulate(const circuit *c, const real *quaternions, real *state) {
  const int q = c->n_qubits;
  product_state(state, q, quaternions);
  for (int layer = 1; layer < c->n_layers; ++layer) {
    apply_signs(state, q, c->signs);  /* CZ ring of the previous layer */
    for (int qubit = 0; qubit < q; ++qubit) {
      if (c->cones[layer] >> qubit & 1) {
        apply_gate(state, q, qubit, quaternions + ((size_t)layer * q + qubit) * 4 * LANES);
      }
    }
  }
}

static inline real z_sign(int64_t amplitude, int n_qubits, int wire) {
  return (amplitude >> (n_qubits - 1 - wire) & 1) ? -1 : 1;
}

typedef struct {
  real *state, *quaternions, *cos_half, *sin_half;
  rotation *rotations;
} workspace;

static int workspace_init(workspace *w, const circuit *c, int with_adjoint) {
  const size_t amplitudes = (size_t)1 << c->n_qubits;
  const size_t angles = (size_t)c->n_layers * c->n_qubits * c->n_features;
  /* psi, then phi for the adjoint pass */
  w->state = aligned_alloc(64, (with_adjoint ? 2 : 1) * amplitudes * 2 * LANES * sizeof(real));
  w->quaternions = malloc((size_t)c->n_layers * c->n_qubits * 4 * LANES * sizeof(real));
  w->cos_half = malloc((angles + 1) * LANES * sizeof(real));
  w->sin_half = malloc((angles + 1) * LANES * sizeof(real));
  w->rotations = malloc(((size_t)c->n_features + 6) * sizeof(rotation));
  return w->state && w->quaternions && w->cos_half && w->sin_half && w->rotations ? 0 : -1;
}

static void workspace_free(workspace *w) {
  free(w->state);
  free(w->quaternions);
  free(w->cos_half);
  free(w->sin_half);
  free(w->rotations);
}

/*
 * Forward: expectation values out (B, m) of the measured wires. When saved is not NULL it
 * receives each chunk's final state, (ceil(B / LANES), 2**q, 2, LANES), for the backward.
 * Returns 0, or -1 when memory ran out.
 */
int qrl_forward(int batch, int n_qubits, int n_layers, int n_features, int n_measured,
                const int32_t *measured, const int32_t *cones, const real *enc_cos,
                const real *enc_sin, const real *weights, const real *initial,
                const real *signs, real *out, real *saved) {
  const circuit c = {batch, n_qubits, n_layers, n_features, n_measured, measured, cones,
                     enc_cos, enc_sin, weights, initial, signs};
  const int64_t size = (int64_t)1 << n_qubits;
  fixed_trig trig = {0};
  workspace w = {0};
  int status = fixed_trig_init(&trig, &c) || workspace_init(&w, &c, 0) ? -1 : 0;
  for (int start = 0; status == 0 && start < batch; start += LANES) {
    const int count = batch - start < LANES ? batch - start : LANES;
    load_encoding(&c, start, count, w.cos_half, w.sin_half);
    layer_quaternions(&c, &trig, w.cos_half, w.sin_half, w.rotations, w.quaternions);
    simulate(&c, w.quaternions, w.state);
    for (int m = 0; m < n_measured; ++m) {
      real expectation[LANES] = {0};
      for (int64_t a = 0; a < size; ++a) {
        const real sign = z_sign(a, n_qubits, measured[m]);
        const real *re = RE(w.state, a), *im = IM(w.state, a);
        for (int b = 0; b < LANES; ++b) expectation[b] += sign * (re[b] * re[b] + im[b] * im[b]);
      }
      for (int b = 0; b < count; ++b) out[(size_t)(start + b) * n_measured + m] = expectation[b];
    }
    if (saved) {
      memcpy(saved + (size_t)(start / LANES) * size * 2 * LANES, w.state,
             (size_t)size * 2 * LANES * sizeof(real));
    }
  }
  workspace_free(&w);
  fixed_trig_free(&trig);
  return status;
}

/*
 * Backward from the states saved by qrl_forward and the output cotangents grad_out (B, m).
 * Accumulates (+=) into grad_lambdas (L, q, f), grad_weights (L, q, 3), grad_initial (q, 3)
 * and, where not NULL, grad_x (B, f). x (B, f) and lambdas (L, q, f) are the encoding's
 * inputs, angle = lambda[l, j, k] * x[b, (j + k) mod f]. Returns 0, or -1 out of memory.
 */
int qrl_backward(int batch, int n_qubits, int n_layers, int n_features, int n_measured,
                 const int32_t *measured, const int32_t *cones, const real *enc_cos,
                 const real *enc_sin, const real *weights, const real *initial,
                 const real *signs, const real *x, const real *lambdas, const real *saved,
                 const real *grad_out, real *grad_x, real *grad_lambdas, real *grad_weights,
                 real *grad_initial) {
  const circuit c = {batch, n_qubits, n_layers, n_features, n_measured, measured, cones,
                     enc_cos, enc_sin, weights, initial, signs};
  const int q = n_qubits, f = n_features;
  const int64_t size = (int64_t)1 << q;
  fixed_trig trig = {0};
  workspace w = {0};
  const size_t quaternion_count = (size_t)n_layers * q;
  real *grad_q = malloc(quaternion_count * 4 * LANES * sizeof(real));
  real *prefix = malloc(((size_t)f + 7) * 4 * LANES * sizeof(real));
  int status = fixed_trig_init(&trig, &c) || workspace_init(&w, &c, 1) || !grad_q || !prefix
               ? -1 : 0;
  real *psi = w.state, *phi = w.state + (size_t)size * 2 * LANES;
  for (int start = 0; status == 0 && start < batch; start += LANES) {
    const int count = batch - start < LANES ? batch - start : LANES;
    load_encoding(&c, start, count, w.cos_half, w.sin_half);
    layer_quaternions(&c, &trig, w.cos_half, w.sin_half, w.rotations, w.quaternions);
    memcpy(psi, saved + (size_t)(start / LANES) * size * 2 * LANES,
           (size_t)size * 2 * LANES * sizeof(real));
    /* phi = O psi, O = sum_m g_m Z_m per lane (padded lanes: g = 0) */
    for (int64_t a = 0; a < size; ++a) {
      real weight[LANES] = {0};
      for (int m = 0; m < n_measured; ++m) {
        const real sign = z_sign(a, q, measured[m]);
        for (int b = 0; b < count; ++b) {
          weight[b] += sign * grad_out[(size_t)(start + b) * n_measured + m];
        }
      }
      const real *re = RE(psi, a), *im = IM(psi, a);
      real *phi_re = RE(phi, a), *phi_im = IM(phi, a);
      for (int b = 0; b < LANES; ++b) { phi_re[b] = weight[b] * re[b]; phi_im[b] = weight[b] * im[b]; }
    }
    memset(grad_q, 0, quaternion_count * 4 * LANES * sizeof(real));
    for (int layer = n_layers - 1; layer >= 0; --layer) {
      for (int qubit = q - 1; qubit >= 0; --qubit) {
        if (cones[layer] >> qubit & 1) {
          const size_t i = ((size_t)layer * q + qubit) * 4 * LANES;
          adjoint_gate(psi, phi, q, qubit, w.quaternions + i, grad_q + i);
        }
      }
      if (layer > 0) {
        apply_signs(psi, q, signs);
        apply_signs(phi, q, signs);
      }
    }
    /* each (layer, qubit) quaternion back to its angles */
    for (int layer = 0; layer < n_layers; ++layer) {
      for (int qubit = 0; qubit < q; ++qubit) {
        if (!(cones[layer] >> qubit & 1)) continue;
        const int n = layer_rotations(&c, &trig, w.cos_half, w.sin_half, layer, qubit,
                                      w.rotations);
        for (int b = 0; b < LANES; ++b) { prefix[b] = 1; prefix[LANES + b] = 0; }
        memset(prefix + 2 * LANES, 0, 2 * LANES * sizeof(real));
        for (int t = 0; t < n; ++t) {
          real *next = prefix + (size_t)(t + 1) * 4 * LANES;
          memcpy(next, prefix + (size_t)t * 4 * LANES, 4 * LANES * sizeof(real));
          rotate_left(next, w.rotations[t].cos_half, w.rotations[t].sin_half,
                      w.rotations[t].axis, 1);
        }
        /* h: the cotangent of the product pulled back through the rotations after t */
        real h[4 * LANES], angle_grad[LANES];
        memcpy(h, grad_q + ((size_t)layer * q + qubit) * 4 * LANES, sizeof h);
        for (int t = n - 1; t >= 0; --t) {
          const rotation *r = &w.rotations[t];
          rotate_left(h, r->cos_half, r->sin_half, r->axis, -1);  /* conj(R) h = R^T h */
          angle_gradient(h, prefix + (size_t)t * 4 * LANES, r->axis, angle_grad);
          const int encoding_start = layer == 0 ? 3 : 0;
          if (t < encoding_start) {
            real sum = 0;
            for (int b = 0; b < count; ++b) sum += angle_grad[b];
            grad_initial[qubit * 3 + t] += sum;
          } else if (t < encoding_start + f) {
            const int k = t - encoding_start;
            const int feature = (qubit + k) % f;
            const size_t li = ((size_t)layer * q + qubit) * f + k;
            real sum = 0;
            for (int b = 0; b < count; ++b) {
              sum += angle_grad[b] * x[(size_t)(start + b) * f + feature];
            }
            grad_lambdas[li] += sum;
            if (grad_x) {
              for (int b = 0; b < count; ++b) {
                grad_x[(size_t)(start + b) * f + feature] += angle_grad[b] * lambdas[li];
              }
            }
          } else {
            real sum = 0;
            for (int b = 0; b < count; ++b) sum += angle_grad[b];
            grad_weights[((size_t)layer * q + qubit) * 3 + (t - encoding_start - f)] += sum;
          }
        }
      }
    }
  }
  free(prefix);
  free(grad_q);
  workspace_free(&w);
  fixed_trig_free(&trig);
  return status;
}
