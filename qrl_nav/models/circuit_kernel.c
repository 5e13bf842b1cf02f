// Copyright 2026 The qrl_nav authors
// SPDX-License-Identifier: Apache-2.0
/*
 * Fused forward pass and adjoint backward pass of the re-uploading circuit of
 * qrl_nav/models/circuit.py, for one whole batch in one call.
 *
 * Samples are vectorised, not amplitudes: LANES samples go through every operation
 * together, one SIMD lane each (GCC/Clang vector extensions, so no loop has to be
 * auto-vectorised), and every gate is one pass over amplitude pairs whose body is 16
 * vector multiplies and 12 adds, whatever the qubit (built with -ffp-contract=off: no FMAs,
 * so every compiler rounds alike). A state is an array of vectors: amplitude a's real parts
 * of the LANES samples at [2 a], their imaginary parts at [2 a + 1].
 *
 * Conventions (the same as circuit.py and gates.py): wire 0 is the most significant amplitude bit; a
 * single-qubit unitary is a quaternion a = (a0, a1, a2, a3) with
 * U = a0 I - i (a1 X + a2 Y + a3 Z); a rotation R_axis(t) is (cos t/2, sin t/2 e_axis);
 * the quaternion of U_p U_q is the Hamilton product p q. The encoding angle of layer l,
 * qubit j, position k is lambda[l, j, k] x[b, (j + k) mod f] about the caller's axes[k].
 *
 * Fused layers: between two CZ rings each qubit's rotations fuse into one quaternion.
 * With layer0_ring (the paper's layer 0, RX RY RZ then the CZ ring) there are
 * n_fused = L + 1: fused layer 0 is the initial block alone and fused layer g >= 1 is
 * re-uploading layer g - 1; without it n_fused = L and the initial block joins layer 0.
 *
 * Backward is the adjoint method: with the cotangents g of the outputs, O = sum_m g_m Z_m
 * and E = <psi|O|psi>, dE = 2 Re <phi|d psi> for phi = O psi. Walking the gates in reverse,
 * psi <- U^dagger psi and phi <- U^dagger phi, and between the two the gradient of E with
 * respect to the gate's quaternion is 2 Re <phi| dU/da_i |psi>. The quaternion of each
 * (layer, qubit) is the product of its rotations; its gradient reaches each rotation angle
 * through prefix products (dR/dt = R (0, e/2)).
 *
 * Only gates in the light cone of the measured qubits are applied (the caller passes one
 * bit mask per fused layer); the CZ ring of a fused layer is folded into the first gate
 * pass of the next. Compiled twice, for float (REAL_IS_DOUBLE undefined) and for double.
 *
 * Every lane computes alone, so a sample's outputs are the same bits whatever the vector
 * width. Only the weight gradients sum over samples: lane_add sums a vector's lanes in
 * groups of an AVX2 vector's width (8 floats, 4 doubles), each group added to the total in
 * order, so a 16-lane AVX-512 build sums a batch exactly as the 8-lane AVX2 build does.
 * -DNATIVE_REDUCTION sums all of a vector's lanes at once instead (the native path), and
 * -DVECTOR_BYTES=64 builds 16-lane vectors on any CPU (GCC splits them into AVX2 halves):
 * the test of the canonical reduction.
 */

#include <math.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

#ifndef VECTOR_BYTES
#ifdef __AVX512F__
#define VECTOR_BYTES 64
#else
#define VECTOR_BYTES 32
#endif
#endif

#ifdef REAL_IS_DOUBLE
typedef double real;
typedef int64_t integer;
#else
typedef float real;
typedef int32_t integer;
#endif

#define LANES ((int)(VECTOR_BYTES / sizeof(real)))
typedef real vec __attribute__((vector_size(VECTOR_BYTES)));
typedef integer ivec __attribute__((vector_size(VECTOR_BYTES)));

typedef struct { vec w, x, y, z; } quat;  /* (a0, a1, a2, a3), one lane per sample */

enum { AXIS_X, AXIS_Y, AXIS_Z };

int qrl_lanes(void) { return LANES; }

static inline vec splat(real value) { return (vec){0} + value; }

#ifdef NATIVE_REDUCTION
#define REDUCTION_LANES LANES
#else
#define REDUCTION_LANES ((int)(32 / sizeof(real)))  /* an AVX2 vector: the canonical order */
#endif

/* total += the lanes of v, in groups of REDUCTION_LANES; groups holding only padding
 * (past count, the chunk's samples) are skipped, as a narrower build never has them. */
static inline void lane_add(real *total, vec v, int count) {
  for (int start = 0; start < count; start += REDUCTION_LANES) {
    real sum = 0;
    for (int b = start; b < start + REDUCTION_LANES; ++b) sum += v[b];
    *total += sum;
  }
}

/* ------------------------------------------------------------------ trigonometry */

/*
 * sin and cos of every lane, Cephes' reduction by multiples of pi/4 (three-part
 * Cody-Waite) and minimax polynomials: about one ulp for |t| below the limit, past which a
 * lane is recomputed with libm.
 */
#ifdef REAL_IS_DOUBLE
#define TRIG_LIMIT 1.0e9
static const real DP1 = 7.85398125648498535156E-1, DP2 = 3.77489470793079817668E-8,
                  DP3 = 2.69515142907905952645E-15;
static inline vec sin_poly(vec z, vec zz) {
  vec p = splat(1.58962301576546568060E-10);
  p = p * zz - 2.50507477628578072866E-8;
  p = p * zz + 2.75573136213857245213E-6;
  p = p * zz - 1.98412698295895385996E-4;
  p = p * zz + 8.33333333332211858878E-3;
  p = p * zz - 1.66666666666666307295E-1;
  return z + z * zz * p;
}
static inline vec cos_poly(vec zz) {
  vec p = splat(-1.13585365213876817300E-11);
  p = p * zz + 2.08757008419747316778E-9;
  p = p * zz - 2.75573141792967388112E-7;
  p = p * zz + 2.48015872888517045348E-5;
  p = p * zz - 1.38888888888730564116E-3;
  p = p * zz + 4.16666666666665929218E-2;
  return 1.0 - 0.5 * zz + zz * zz * p;
}
#else
#define TRIG_LIMIT 8192.0f
static const real DP1 = 0.78515625f, DP2 = 2.4187564849853515625e-4f,
                  DP3 = 3.77489497744594108e-8f;
static inline vec sin_poly(vec z, vec zz) {
  return ((-1.9515295891E-4f * zz + 8.3321608736E-3f) * zz - 1.6666654611E-1f) * zz * z + z;
}
static inline vec cos_poly(vec zz) {
  return ((2.443315711809948E-5f * zz - 1.388731625493765E-3f) * zz + 4.166664568298827E-2f)
         * zz * zz - 0.5f * zz + 1.0f;
}
#endif

#define FOUR_OVER_PI ((real)1.27323954473516268615)

static inline void sincos_vec(vec t, vec *sin_out, vec *cos_out) {
  const ivec sign_bit = (ivec){0} + ((integer)1 << (8 * sizeof(real) - 1));
  const ivec t_bits = (ivec)t;
  const vec magnitude = (vec)(t_bits & ~sign_bit);
  /* octant j rounded up to even: z = |t| - j pi/4 in [-pi/4, pi/4], quadrant j / 2 */
  ivec j = __builtin_convertvector(magnitude * FOUR_OVER_PI, ivec);
  j = (j + 1) & ~(integer)1;
  const vec y = __builtin_convertvector(j, vec);
  const vec z = ((magnitude - y * DP1) - y * DP2) - y * DP3;
  const vec zz = z * z;
  const ivec s = (ivec)sin_poly(z, zz), c = (ivec)cos_poly(zz);
  const ivec swap = (j & 2) != 0;  /* odd quadrant: sin and cos trade places */
  ivec sin_bits = (s & ~swap) | (c & swap);
  ivec cos_bits = (c & ~swap) | (s & swap);
  /* sin < 0 in quadrants 2, 3 (and for t < 0); cos < 0 in quadrants 1, 2 */
  sin_bits ^= (((j & 4) != 0) & sign_bit) ^ (t_bits & sign_bit);
  cos_bits ^= ((((j >> 1) ^ (j >> 2)) & 1) != 0) & sign_bit;
  *sin_out = (vec)sin_bits;
  *cos_out = (vec)cos_bits;
  for (int b = 0; b < LANES; ++b) {
    if (!(magnitude[b] < TRIG_LIMIT)) {  /* also NaN: libm's answer */
      (*sin_out)[b] = (real)sin((double)t[b]);
      (*cos_out)[b] = (real)cos((double)t[b]);
    }
  }
}

/* ------------------------------------------------------------------ quaternions */

static const quat ZERO = {{0}, {0}, {0}, {0}};

static inline quat identity(void) {
  quat p = ZERO;
  p.w = splat(1);
  return p;
}

/* R p for R = (c, s e_axis): the Hamilton product with a rotation on the left. */
static inline quat rotate_left(quat p, vec c, vec s, int axis) {
  quat r;
  if (axis == AXIS_X) {
    r.w = c * p.w - s * p.x; r.x = c * p.x + s * p.w;
    r.y = c * p.y - s * p.z; r.z = c * p.z + s * p.y;
  } else if (axis == AXIS_Y) {
    r.w = c * p.w - s * p.y; r.x = c * p.x + s * p.z;
    r.y = c * p.y + s * p.w; r.z = c * p.z - s * p.x;
  } else {
    r.w = c * p.w - s * p.z; r.x = c * p.x - s * p.y;
    r.y = c * p.y + s * p.x; r.z = c * p.z + s * p.w;
  }
  return r;
}

/* dE/dt: <h, (0, e_axis / 2) p>, the derivative of R(t) p pulled back through R. */
static inline vec angle_gradient(quat h, quat p, int axis) {
  vec dot;
  if (axis == AXIS_X) {
    dot = -h.w * p.x + h.x * p.w - h.y * p.z + h.z * p.y;
  } else if (axis == AXIS_Y) {
    dot = -h.w * p.y + h.x * p.z + h.y * p.w - h.z * p.x;
  } else {
    dot = -h.w * p.z - h.x * p.y + h.y * p.x + h.z * p.w;
  }
  return (real)0.5 * dot;
}

/* ------------------------------------------------------------------ state vectors */

/* U (x0 + i y0, x1 + i y1) for U = [[a0 - i a3, -a2 - i a1], [a2 - i a1, a0 + i a3]] */
#define GATE(a, x0, y0, x1, y1, r0, i0, r1, i1)                 \
  do {                                                          \
    r0 = (a).w * x0 + (a).z * y0 - (a).y * x1 + (a).x * y1;     \
    i0 = (a).w * y0 - (a).z * x0 - (a).y * y1 - (a).x * x1;     \
    r1 = (a).y * x0 + (a).x * y0 + (a).w * x1 - (a).z * y1;     \
    i1 = (a).y * y0 - (a).x * x0 + (a).w * y1 + (a).z * x1;     \
  } while (0)

static inline quat dagger(quat a) { return (quat){a.w, -a.x, -a.y, -a.z}; }

/* One gate pass; with_signs is a constant at each call, so each variant has its own loop. */
static inline __attribute__((always_inline)) void gate_pass(
    vec *restrict state, int n_qubits, int qubit, quat a, const real *restrict signs,
    const int with_signs) {
  const int64_t size = (int64_t)1 << n_qubits;
  const int64_t stride = (int64_t)1 << (n_qubits - 1 - qubit);
  for (int64_t high = 0; high < size; high += 2 * stride) {
    for (int64_t a0 = high; a0 < high + stride; ++a0) {
      const int64_t a1 = a0 + stride;
      vec x0 = state[2 * a0], y0 = state[2 * a0 + 1], x1 = state[2 * a1], y1 = state[2 * a1 + 1];
      if (with_signs) {
        x0 *= signs[a0]; y0 *= signs[a0]; x1 *= signs[a1]; y1 *= signs[a1];
      }
      GATE(a, x0, y0, x1, y1, state[2 * a0], state[2 * a0 + 1], state[2 * a1],
           state[2 * a1 + 1]);
    }
  }
}

/* Apply U to one qubit; signs (or NULL): a diagonal applied first (the previous CZ ring). */
static void apply_gate(vec *restrict state, int n_qubits, int qubit, quat a,
                       const real *restrict signs) {
  if (signs) {
    gate_pass(state, n_qubits, qubit, a, signs, 1);
  } else {
    gate_pass(state, n_qubits, qubit, a, NULL, 0);
  }
}

static void apply_signs(vec *restrict state, int n_qubits, const real *restrict signs) {
  const int64_t size = (int64_t)1 << n_qubits;
  for (int64_t a = 0; a < size; ++a) {
    state[2 * a] *= signs[a];
    state[2 * a + 1] *= signs[a];
  }
}

/*
 * One gate of the adjoint sweep: psi and phi are after the gate on entry, before it on exit
 * (and before the diagonal signs, when given, that apply_gate applied first). Returns
 * 2 Re <phi_after| dU/da_i |psi_before> for i = 0..3.
 *
 * Two passes over the pairs (psi first, then the gradient and phi) and the signs last: in
 * one pass the accumulators, U and both pairs need more vector registers than AVX2 has, and
 * the spills cost about 8 % of the backward. Every amplitude and every accumulator sees the
 * same operations in the same order either way, so the results are the same to the bit.
 */
static quat adjoint_gate(vec *restrict psi, vec *restrict phi, int n_qubits, int qubit, quat a,
                         const real *restrict signs) {
  const int64_t size = (int64_t)1 << n_qubits;
  const int64_t stride = (int64_t)1 << (n_qubits - 1 - qubit);
  const quat inverse = dagger(a);
  for (int64_t high = 0; high < size; high += 2 * stride) {
    for (int64_t a0 = high; a0 < high + stride; ++a0) {
      const int64_t a1 = a0 + stride;
      const vec x0 = psi[2 * a0], y0 = psi[2 * a0 + 1], x1 = psi[2 * a1],
                y1 = psi[2 * a1 + 1];  /* GATE writes its outputs as it goes */
      GATE(inverse, x0, y0, x1, y1, psi[2 * a0], psi[2 * a0 + 1], psi[2 * a1],
           psi[2 * a1 + 1]);
    }
  }
  quat acc = ZERO;
  for (int64_t high = 0; high < size; high += 2 * stride) {
    for (int64_t a0 = high; a0 < high + stride; ++a0) {
      const int64_t a1 = a0 + stride;
      const vec sr0 = psi[2 * a0], si0 = psi[2 * a0 + 1], sr1 = psi[2 * a1],
                si1 = psi[2 * a1 + 1];
      const vec fr0 = phi[2 * a0], fi0 = phi[2 * a0 + 1], fr1 = phi[2 * a1],
                fi1 = phi[2 * a1 + 1];
      /* M_rs = sum conj(phi_r) psi_s; dU/da_i = I, -iX, -iY = [[0, -1], [1, 0]], -iZ */
      acc.w += fr0 * sr0 + fi0 * si0 + fr1 * sr1 + fi1 * si1;
      acc.x += fr0 * si1 - fi0 * sr1 + fr1 * si0 - fi1 * sr0;
      acc.y += fr1 * sr0 + fi1 * si0 - fr0 * sr1 - fi0 * si1;
      acc.z += fr0 * si0 - fi0 * sr0 - fr1 * si1 + fi1 * sr1;
      GATE(inverse, fr0, fi0, fr1, fi1, phi[2 * a0], phi[2 * a0 + 1], phi[2 * a1],
           phi[2 * a1 + 1]);
    }
  }
  if (signs) {
    apply_signs(psi, n_qubits, signs);
    apply_signs(phi, n_qubits, signs);
  }
  return (quat){2 * acc.w, 2 * acc.x, 2 * acc.y, 2 * acc.z};
}

/* Product state of the qubits' columns U|0> = (a0 - i a3, a2 - i a1), wire 0 first. */
static void product_state(vec *restrict state, int n_qubits, const quat *layer0) {
  state[0] = splat(1);
  state[1] = splat(0);
  int64_t size = 1;
  for (int qubit = 0; qubit < n_qubits; ++qubit) {
    const quat u = layer0[qubit];
    for (int64_t a = size - 1; a >= 0; --a) {  /* downwards: 2a, 2a + 1 >= a are read */
      const vec x = state[2 * a], y = state[2 * a + 1];
      state[4 * a + 2] = x * u.y + y * u.x;  /* (x + i y)(a2 - i a1) */
      state[4 * a + 3] = y * u.y - x * u.x;
      state[4 * a] = x * u.w + y * u.z;  /* (x + i y)(a0 - i a3) */
      state[4 * a + 1] = y * u.w - x * u.z;
    }
    size *= 2;
  }
}

static inline real z_sign(int64_t amplitude, int n_qubits, int wire) {
  return (amplitude >> (n_qubits - 1 - wire) & 1) ? -1 : 1;
}

/* ------------------------------------------------------------------ the circuit */

typedef struct {
  int batch, n_qubits, n_layers, n_features, n_measured;
  int layer0_ring;          /* 1: a CZ ring follows the initial block */
  int n_fused;              /* fused layers, n_layers + layer0_ring */
  const int32_t *measured;  /* n_measured wires */
  const int32_t *cones;     /* per fused layer, bit j set where qubit j's gate is applied */
  const int32_t *axes;      /* (f,): AXIS_X, AXIS_Y or AXIS_Z of each encoding position */
  const real *x, *lambdas;  /* (B, f), (L, q, f) */
  const real *weights, *initial;  /* (L, q, 3), (q, 3) */
  const real *signs;              /* (2**q,) CZ ring diagonal */
} circuit;

static inline int in_cone(const circuit *c, int fused, int qubit) {
  return c->cones[fused] >> qubit & 1;
}

/* Per-call and per-chunk scratch memory. */
typedef struct {
  real *fixed_cos, *fixed_sin;  /* (L + 1, q, 3): variational blocks, then the initial one */
  vec *state;                   /* psi (and phi after it, for the adjoint pass) */
  vec *features;                /* (f,): this chunk's x, one lane per sample */
  quat *quaternions;            /* (G, q), G = n_fused */
  vec *rot_cos, *rot_sin;       /* (G, q, f + 6): each (fused, qubit)'s rotations in order */
  int *rot_axis;                /* (G, q, f + 6) */
  int *rot_count;               /* (G, q) */
  quat *prefix;                 /* (f + 7,) */
  vec *left, *trailing;         /* (2**q,) complex each: layer 0's contractions */
} workspace;

static void workspace_free(workspace *w) {
  free(w->fixed_cos); free(w->fixed_sin); free(w->state); free(w->features);
  free(w->quaternions); free(w->rot_cos); free(w->rot_sin); free(w->rot_axis);
  free(w->rot_count); free(w->prefix); free(w->left); free(w->trailing);
}

static void *vectors(size_t count, size_t size) {
  /* aligned_alloc needs a multiple of the alignment */
  return aligned_alloc(VECTOR_BYTES, (count * size + VECTOR_BYTES - 1) / VECTOR_BYTES
                                     * VECTOR_BYTES);
}

static int workspace_init(workspace *w, const circuit *c, int with_adjoint) {
  memset(w, 0, sizeof *w);
  const int q = c->n_qubits, f = c->n_features;
  const size_t fixed = (size_t)(c->n_layers + 1) * q * 3;
  w->fixed_cos = malloc(fixed * sizeof(real));
  w->fixed_sin = malloc(fixed * sizeof(real));
  w->state = vectors(((size_t)2 << q) * (with_adjoint ? 2 : 1), sizeof(vec));
  w->features = vectors(f, sizeof(vec));
  w->quaternions = vectors((size_t)c->n_fused * q, sizeof(quat));
  const size_t rotations = (size_t)c->n_fused * q * (f + 6);
  w->rot_cos = vectors(rotations, sizeof(vec));
  w->rot_sin = vectors(rotations, sizeof(vec));
  w->rot_axis = malloc(rotations * sizeof(int));
  w->rot_count = malloc((size_t)c->n_fused * q * sizeof(int));
  w->prefix = vectors(f + 7, sizeof(quat));
  w->left = vectors((size_t)2 << q, sizeof(vec));
  w->trailing = vectors((size_t)2 << q, sizeof(vec));
  if (!(w->fixed_cos && w->fixed_sin && w->state && w->features && w->quaternions &&
        w->rot_cos && w->rot_sin && w->rot_axis && w->rot_count && w->prefix && w->left &&
        w->trailing)) {
    workspace_free(w);
    return -1;
  }
  for (size_t i = 0; i < fixed; ++i) {
    const size_t variational = (size_t)c->n_layers * q * 3;
    const double angle = i < variational ? c->weights[i] : c->initial[i - variational];
    w->fixed_cos[i] = (real)cos(0.5 * angle);
    w->fixed_sin[i] = (real)sin(0.5 * angle);
  }
  return 0;
}

/* This chunk's features, one lane per sample; padded lanes 0. */
static void load_features(const circuit *c, int start, int count, vec *features) {
  for (int k = 0; k < c->n_features; ++k) {
    features[k] = splat(0);
    for (int b = 0; b < count; ++b) features[k][b] = c->x[(size_t)(start + b) * c->n_features + k];
  }
}

/* The rotations of (fused, qubit) in the order they act, into the workspace's cache. */
static void layer_rotations(const circuit *c, workspace *w, int fused, int qubit) {
  const int q = c->n_qubits, f = c->n_features;
  const int layer = fused - c->layer0_ring;  /* re-uploading layer; -1: the initial block */
  const size_t offset = ((size_t)fused * q + qubit) * (f + 6);
  vec *cos_half = w->rot_cos + offset, *sin_half = w->rot_sin + offset;
  int *axis = w->rot_axis + offset;
  int n = 0;
  if (fused == 0) {
    for (int t = 0; t < 3; ++t, ++n) {
      const size_t i = ((size_t)c->n_layers * q + qubit) * 3 + t;
      cos_half[n] = splat(w->fixed_cos[i]);
      sin_half[n] = splat(w->fixed_sin[i]);
      axis[n] = t;
    }
  }
  if (layer >= 0) {
    for (int k = 0; k < f; ++k, ++n) {
      const real lambda = c->lambdas[((size_t)layer * q + qubit) * f + k];
      sincos_vec((real)0.5 * lambda * w->features[(qubit + k) % f], &sin_half[n], &cos_half[n]);
      axis[n] = c->axes[k];
    }
    for (int t = 0; t < 3; ++t, ++n) {
      const size_t i = ((size_t)layer * q + qubit) * 3 + t;
      cos_half[n] = splat(w->fixed_cos[i]);
      sin_half[n] = splat(w->fixed_sin[i]);
      axis[n] = t;
    }
  }
  w->rot_count[(size_t)fused * q + qubit] = n;
}

/* Quaternions of every (fused layer, qubit) in the light cone (identity elsewhere). */
static void layer_quaternions(const circuit *c, workspace *w) {
  const int q = c->n_qubits, f = c->n_features;
  for (int fused = 0; fused < c->n_fused; ++fused) {
    for (int qubit = 0; qubit < q; ++qubit) {
      const size_t i = (size_t)fused * q + qubit;
      quat p = identity();
      if (in_cone(c, fused, qubit)) {
        layer_rotations(c, w, fused, qubit);
        const vec *cos_half = w->rot_cos + i * (f + 6), *sin_half = w->rot_sin + i * (f + 6);
        const int *axis = w->rot_axis + i * (f + 6);
        for (int t = 0; t < w->rot_count[i]; ++t) {
          p = rotate_left(p, cos_half[t], sin_half[t], axis[t]);
        }
      }
      w->quaternions[i] = p;
    }
  }
}

/* Run one chunk to its final state. */
static void simulate(const circuit *c, const quat *quaternions, vec *state) {
  const int q = c->n_qubits;
  product_state(state, q, quaternions);
  for (int fused = 1; fused < c->n_fused; ++fused) {
    const real *signs = c->signs;  /* the previous fused layer's CZ ring, with the first gate */
    for (int qubit = 0; qubit < q; ++qubit) {
      if (in_cone(c, fused, qubit)) {
        apply_gate(state, q, qubit, quaternions[(size_t)fused * q + qubit], signs);
        signs = NULL;
      }
    }
    if (signs) apply_signs(state, q, signs);
  }
}

/* One network's forward (see qrl_forward). */
static int forward_network(int batch, int n_qubits, int n_layers, int n_features, int n_measured,
                int layer0_ring, const int32_t *measured, const int32_t *cones,
                const int32_t *axes, const real *x, const real *lambdas, const real *weights,
                const real *initial, const real *signs, real *out, real *saved) {
  const circuit c = {batch, n_qubits, n_layers, n_features, n_measured, layer0_ring,
                     n_layers + layer0_ring, measured, cones, axes, x, lambdas, weights,
                     initial, signs};
  const int64_t size = (int64_t)1 << n_qubits;
  workspace w;
  if (workspace_init(&w, &c, 0)) return -1;
  for (int start = 0; start < batch; start += LANES) {
    const int count = batch - start < LANES ? batch - start : LANES;
    load_features(&c, start, count, w.features);
    layer_quaternions(&c, &w);
    simulate(&c, w.quaternions, w.state);
    for (int m = 0; m < n_measured; ++m) {
      vec expectation = splat(0);
      for (int64_t a = 0; a < size; ++a) {
        const vec re = w.state[2 * a], im = w.state[2 * a + 1];
        expectation += z_sign(a, n_qubits, measured[m]) * (re * re + im * im);
      }
      for (int b = 0; b < count; ++b) out[(size_t)(start + b) * n_measured + m] = expectation[b];
    }
    if (saved) {
      memcpy(saved + (size_t)(start / LANES) * size * 2 * LANES, w.state,
             (size_t)size * 2 * sizeof(vec));
    }
  }
  workspace_free(&w);
  return 0;
}

/* Gradient of one (fused layer, qubit)'s quaternion, grad_q, back to its angles. */
static void rotations_backward(const circuit *c, workspace *w, int fused, int qubit, int start,
                               int count, quat grad_q, real *grad_x, real *grad_lambdas,
                               real *grad_weights, real *grad_initial) {
  const int q = c->n_qubits, f = c->n_features;
  const int layer = fused - c->layer0_ring;  /* re-uploading layer; -1: the initial block */
  const size_t offset = ((size_t)fused * q + qubit) * (f + 6);
  const vec *cos_half = w->rot_cos + offset, *sin_half = w->rot_sin + offset;
  const int *axis = w->rot_axis + offset;
  const int n = w->rot_count[(size_t)fused * q + qubit];
  w->prefix[0] = identity();
  for (int t = 0; t < n; ++t) {
    w->prefix[t + 1] = rotate_left(w->prefix[t], cos_half[t], sin_half[t], axis[t]);
  }
  const int encoding_start = fused == 0 ? 3 : 0;  /* past the initial block's 3 */
  quat h = grad_q;  /* the cotangent pulled back through the rotations after t */
  for (int t = n - 1; t >= 0; --t) {
    h = rotate_left(h, cos_half[t], -sin_half[t], axis[t]);  /* R^T h */
    const vec grad = angle_gradient(h, w->prefix[t], axis[t]);
    if (t < encoding_start) {
      lane_add(&grad_initial[qubit * 3 + t], grad, count);
    } else if (t < encoding_start + f) {
      const int k = t - encoding_start, feature = (qubit + k) % f;
      const size_t i = ((size_t)layer * q + qubit) * f + k;
      lane_add(&grad_lambdas[i], grad * w->features[feature], count);  /* padding: x = 0 */
      if (grad_x) {
        for (int b = 0; b < count; ++b) {
          grad_x[(size_t)(start + b) * f + feature] += grad[b] * c->lambdas[i];
        }
      }
    } else {
      lane_add(&grad_weights[((size_t)layer * q + qubit) * 3 + (t - encoding_start - f)], grad,
               count);
    }
  }
}

/*
 * Gradients of the layer-0 quaternions from phi, the cotangent of the product state
 * psi_0 = u_0 (x) ... (x) u_{q-1}, u_j = U_j|0> = (a0 - i a3, a2 - i a1): with
 * c_j[s] = sum over the other qubits of conj(phi) prod_{i != j} u_i, dE/da0 = 2 Re c_j[0],
 * dE/da3 = 2 Im c_j[0], dE/da2 = 2 Re c_j[1], dE/da1 = 2 Im c_j[1]. The qubits before j
 * are contracted into `left` one at a time and those after j are the trailing product
 * state, so all q cost about three passes over the state instead of q adjoint gates.
 */
static void product_state_backward(const circuit *c, workspace *w, const vec *phi,
                                   quat *grad_q) {
  const int q = c->n_qubits;
  const quat *u = w->quaternions;  /* layer 0 */
  /* trailing[offset_j + r]: product state of qubits j+1..q-1, offset_j = 2**(q-1-j) - 1 */
  vec *trailing = w->trailing, *left = w->left;
  trailing[0] = splat(1);
  trailing[1] = splat(0);
  for (int j = q - 1; j > 0; --j) {
    const int64_t size = (int64_t)1 << (q - 1 - j), from = size - 1, to = 2 * size - 1;
    const vec u0r = u[j].w, u0i = -u[j].z, u1r = u[j].y, u1i = -u[j].x;
    for (int64_t r = 0; r < size; ++r) {
      const vec vr = trailing[2 * (from + r)], vi = trailing[2 * (from + r) + 1];
      trailing[2 * (to + r)] = u0r * vr - u0i * vi;
      trailing[2 * (to + r) + 1] = u0r * vi + u0i * vr;
      trailing[2 * (to + size + r)] = u1r * vr - u1i * vi;
      trailing[2 * (to + size + r) + 1] = u1r * vi + u1i * vr;
    }
  }
  const int64_t full = (int64_t)1 << q;
  for (int64_t a = 0; a < full; ++a) {  /* left = conj(phi) */
    left[2 * a] = phi[2 * a];
    left[2 * a + 1] = -phi[2 * a + 1];
  }
  for (int j = 0; j < q; ++j) {
    const int64_t half = (int64_t)1 << (q - 1 - j), offset = half - 1;
    if (in_cone(c, 0, j)) {
      vec cr[2], ci[2];
      for (int bit = 0; bit < 2; ++bit) {
        vec sum_r = splat(0), sum_i = splat(0);
        for (int64_t r = 0; r < half; ++r) {
          const vec lr = left[2 * (bit * half + r)], li = left[2 * (bit * half + r) + 1];
          const vec vr = trailing[2 * (offset + r)], vi = trailing[2 * (offset + r) + 1];
          sum_r += lr * vr - li * vi;
          sum_i += lr * vi + li * vr;
        }
        cr[bit] = sum_r;
        ci[bit] = sum_i;
      }
      grad_q[j] = (quat){2 * cr[0], 2 * ci[1], 2 * cr[1], 2 * ci[0]};
    }
    /* contract qubit j: left[r] <- u_j[0] left[r] + u_j[1] left[r + half] */
    const vec u0r = u[j].w, u0i = -u[j].z, u1r = u[j].y, u1i = -u[j].x;
    for (int64_t r = 0; r < half; ++r) {
      const vec ar = left[2 * r], ai = left[2 * r + 1];
      const vec br = left[2 * (r + half)], bi = left[2 * (r + half) + 1];
      left[2 * r] = u0r * ar - u0i * ai + u1r * br - u1i * bi;
      left[2 * r + 1] = u0r * ai + u0i * ar + u1r * bi + u1i * br;
    }
  }
}

/* One network's backward (see qrl_backward). */
static int backward_network(int batch, int n_qubits, int n_layers, int n_features, int n_measured,
                 int layer0_ring, const int32_t *measured, const int32_t *cones,
                 const int32_t *axes, const real *x, const real *lambdas, const real *weights,
                 const real *initial, const real *signs, const real *saved,
                 const real *grad_out, real *grad_x, real *grad_lambdas, real *grad_weights,
                 real *grad_initial) {
  const circuit c = {batch, n_qubits, n_layers, n_features, n_measured, layer0_ring,
                     n_layers + layer0_ring, measured, cones, axes, x, lambdas, weights,
                     initial, signs};
  const int q = n_qubits;
  const int64_t size = (int64_t)1 << q;
  workspace w;
  if (workspace_init(&w, &c, 1)) return -1;
  vec *psi = w.state, *phi = w.state + 2 * size;
  for (int start = 0; start < batch; start += LANES) {
    const int count = batch - start < LANES ? batch - start : LANES;
    load_features(&c, start, count, w.features);
    layer_quaternions(&c, &w);
    memcpy(psi, saved + (size_t)(start / LANES) * size * 2 * LANES, (size_t)size * 2 * sizeof(vec));
    /* phi = O psi, O = sum_m g_m Z_m per lane (padded lanes: g = 0, so they add nothing) */
    vec g[n_measured];
    for (int m = 0; m < n_measured; ++m) {
      g[m] = splat(0);
      for (int b = 0; b < count; ++b) g[m][b] = grad_out[(size_t)(start + b) * n_measured + m];
    }
    for (int64_t a = 0; a < size; ++a) {
      vec weight = splat(0);
      for (int m = 0; m < n_measured; ++m) weight += z_sign(a, q, measured[m]) * g[m];
      phi[2 * a] = weight * psi[2 * a];
      phi[2 * a + 1] = weight * psi[2 * a + 1];
    }
    for (int fused = c.n_fused - 1; fused >= 1; --fused) {
      int first = -1;  /* the gate that carries the previous fused layer's CZ ring */
      for (int qubit = 0; qubit < q; ++qubit) {
        if (in_cone(&c, fused, qubit)) { first = qubit; break; }
      }
      if (first < 0) {
        apply_signs(psi, q, signs);
        apply_signs(phi, q, signs);
      }
      for (int qubit = q - 1; qubit >= 0; --qubit) {
        if (!in_cone(&c, fused, qubit)) continue;
        const size_t i = (size_t)fused * q + qubit;
        const quat grad_q = adjoint_gate(psi, phi, q, qubit, w.quaternions[i],
                                         qubit == first ? signs : NULL);
        rotations_backward(&c, &w, fused, qubit, start, count, grad_q, grad_x, grad_lambdas,
                           grad_weights, grad_initial);
      }
    }
    /* fused layer 0: phi is now the cotangent of the product state */
    quat grad_layer0[q];
    product_state_backward(&c, &w, phi, grad_layer0);
    for (int qubit = 0; qubit < q; ++qubit) {
      if (in_cone(&c, 0, qubit)) {
        rotations_backward(&c, &w, 0, qubit, start, count, grad_layer0[qubit], grad_x,
                           grad_lambdas, grad_weights, grad_initial);
      }
    }
  }
  workspace_free(&w);
  return 0;
}

/* Elements per network of the circuit's arrays. */
typedef struct { size_t x, lambdas, weights, initial, out, saved; } strides;

static strides network_strides(int batch, int n_qubits, int n_layers, int n_features,
                               int n_measured) {
  const size_t chunks = ((size_t)batch + LANES - 1) / LANES;
  return (strides){(size_t)batch * n_features, (size_t)n_layers * n_qubits * n_features,
                   (size_t)n_layers * n_qubits * 3, (size_t)n_qubits * 3,
                   (size_t)batch * n_measured, chunks * ((size_t)2 << n_qubits) * LANES};
}

/*
 * Forward of n_networks circuits of one shape, each with its own weights and batch: arrays
 * are stacked on a leading network axis, x (N, B, f), lambdas (N, L, q, f), weights
 * (N, L, q, 3), initial (N, q, 3), out (N, B, m) the expectation values of the measured
 * wires. layer0_ring (0 or 1), cones (n_layers + layer0_ring masks) and axes (f) are shared.
 * When saved is not NULL it receives each chunk's final state,
 * (N, ceil(B / LANES), 2**q, 2, LANES), for the backward. Returns 0, or -1 out of memory.
 */
int qrl_forward(int n_networks, int batch, int n_qubits, int n_layers, int n_features,
                int n_measured, int layer0_ring, const int32_t *measured, const int32_t *cones,
                const int32_t *axes, const real *x, const real *lambdas, const real *weights,
                const real *initial, const real *signs, real *out, real *saved) {
  const strides s = network_strides(batch, n_qubits, n_layers, n_features, n_measured);
  for (int n = 0; n < n_networks; ++n) {
    if (forward_network(batch, n_qubits, n_layers, n_features, n_measured, layer0_ring,
                        measured, cones, axes, x + n * s.x, lambdas + n * s.lambdas, weights + n * s.weights,
                        initial + n * s.initial, signs, out + n * s.out,
                        saved ? saved + n * s.saved : NULL)) {
      return -1;
    }
  }
  return 0;
}

/*
 * Backward from the states saved by qrl_forward and the output cotangents grad_out
 * (N, B, m). Accumulates (+=) into grad_lambdas (N, L, q, f), grad_weights (N, L, q, 3),
 * grad_initial (N, q, 3) and, where not NULL, grad_x (N, B, f). Returns 0, or -1 out of
 * memory.
 */
int qrl_backward(int n_networks, int batch, int n_qubits, int n_layers, int n_features,
                 int n_measured, int layer0_ring, const int32_t *measured,
                 const int32_t *cones, const int32_t *axes, const real *x,
                 const real *lambdas, const real *weights, const real *initial,
                 const real *signs, const real *saved, const real *grad_out, real *grad_x,
                 real *grad_lambdas, real *grad_weights, real *grad_initial) {
  const strides s = network_strides(batch, n_qubits, n_layers, n_features, n_measured);
  for (int n = 0; n < n_networks; ++n) {
    if (backward_network(batch, n_qubits, n_layers, n_features, n_measured, layer0_ring,
                         measured, cones, axes, x + n * s.x, lambdas + n * s.lambdas, weights + n * s.weights,
                         initial + n * s.initial, signs, saved + n * s.saved,
                         grad_out + n * s.out, grad_x ? grad_x + n * s.x : NULL,
                         grad_lambdas + n * s.lambdas, grad_weights + n * s.weights,
                         grad_initial + n * s.initial)) {
      return -1;
    }
  }
  return 0;
}
