/*
 * The C API from C: configuration and its errors, the pool, and a spacecraft turning
 * once an orbit with a biased gyro and a star tracker, against the closed-form truth.
 * Built and run by `cargo xtask c-api` (host cc); exit status 0 when every check holds.
 */
#include <math.h>
#include <stdio.h>
#include <string.h>

#include "ekf.h"

static int failures = 0;

#define CHECK(cond)                                                            \
  do {                                                                         \
    if (!(cond)) {                                                             \
      printf("FAIL %s:%d: %s\n", __FILE__, __LINE__, #cond);                  \
      failures++;                                                              \
    }                                                                          \
  } while (0)

/* The attitude after turning by the rotation vector phi (rad) from the identity:
 * ECI -> body, scalar last (a body-axis rotation, as the filter's convention). */
static void truth(const double phi[3], float q[4]) {
  double a = sqrt(phi[0] * phi[0] + phi[1] * phi[1] + phi[2] * phi[2]);
  double s = a > 1e-12 ? sin(0.5 * a) / a : 0.5;
  for (int i = 0; i < 3; i++) q[i] = (float)(phi[i] * s);
  q[3] = (float)cos(0.5 * a);
}

/* The angle between two attitudes, rad: 2 asin |vec(a ⊗ b⁻¹)| (acos of the dot
 * product loses the small angles to rounding). */
static double angle(const float a[4], const float b[4]) {
  double v[3];
  double ax = a[0], ay = a[1], az = a[2], aw = a[3];
  double bx = -b[0], by = -b[1], bz = -b[2], bw = b[3];
  v[0] = aw * bx + bw * ax + (ay * bz - az * by);
  v[1] = aw * by + bw * ay + (az * bx - ax * bz);
  v[2] = aw * bz + bw * az + (ax * by - ay * bx);
  double n = sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2]);
  return 2.0 * asin(n > 1.0 ? 1.0 : n);
}

static void errors_are_codes(void) {
  EkfConfig cfg;
  uint32_t h = 99;
  CHECK(ekf_config_thesis(NULL) == EKF_E_NULL);
  CHECK(ekf_config_thesis(&cfg) == EKF_OK);
  CHECK(ekf_create(NULL, &h) == EKF_E_NULL);
  CHECK(ekf_create(&cfg, NULL) == EKF_E_NULL);
  EkfConfig bad = cfg;
  bad.gyro_arw_deg_sqrt_s = -1.0f;
  CHECK(ekf_create(&bad, &h) == EKF_E_CONFIG_GYRO_NOISE);
  bad = cfg;
  bad.star_dcm_body_to_tracker[0] = 2.0f;
  CHECK(ekf_create(&bad, &h) == EKF_E_CONFIG_STAR_MOUNTING);
  bad = cfg;
  bad.star_arcsec_3sigma[2] = NAN;
  CHECK(ekf_create(&bad, &h) == EKF_E_CONFIG_STAR_SIGMA);
  CHECK(h == 99); /* nothing written on a refusal */
  /* The pool: EKF_MAX_FILTERS filters, then full; a destroyed one frees its place. */
  uint32_t hs[EKF_MAX_FILTERS];
  for (int i = 0; i < EKF_MAX_FILTERS; i++) CHECK(ekf_create(&cfg, &hs[i]) == EKF_OK);
  CHECK(ekf_create(&cfg, &h) == EKF_E_FULL);
  for (int i = 0; i < EKF_MAX_FILTERS; i++) CHECK(ekf_destroy(hs[i]) == EKF_OK);
  CHECK(ekf_destroy(hs[0]) == EKF_E_HANDLE);
  CHECK(ekf_destroy(12345) == EKF_E_HANDLE);
  EkfEstimate e;
  CHECK(ekf_estimate(0, &e) == EKF_E_HANDLE);
}

static void flies_against_the_truth(void) {
  EkfConfig cfg;
  uint32_t h;
  CHECK(ekf_config_thesis(&cfg) == EKF_OK);
  CHECK(ekf_create(&cfg, &h) == EKF_OK);
  EkfEstimate e;
  CHECK(ekf_estimate(h, &e) == EKF_E_NOT_INITIALISED);
  const double w[3] = {0.0, -0.0011, 0.0005}; /* rad/s */
  const float bias[3] = {0.01f, -0.02f, 0.005f}; /* rad/s */
  EkfQuat q0 = {{0.0f, 0.0f, 0.0f, 1.0f}};
  EkfVec3 zero = {{0.0f, 0.0f, 0.0f}};
  CHECK(ekf_init(h, &q0, &zero, 0) == EKF_OK);
  int fused = 0;
  for (int k = 1; k <= 20 * 300; k++) { /* 300 s at 20 Hz */
    uint64_t t_us = (uint64_t)k * 50000u;
    double t = (double)k * 0.05;
    EkfVec3 g;
    for (int i = 0; i < 3; i++) g.v[i] = (float)w[i] + bias[i];
    CHECK(ekf_propagate(h, &g, t_us) == EKF_OK);
    if (k % 20 == 0) {
      double phi[3] = {w[0] * t, w[1] * t, w[2] * t};
      EkfMeasurementSet set;
      memset(&set, 0, sizeof set);
      set.has_star = 1;
      truth(phi, set.star.q_eci_to_tracker);
      set.star.t_us = t_us;
      /* A measurement for slot 3, which the thesis's set leaves empty. */
      set.n_vector = 1;
      set.vector[0].slot = 3;
      set.vector[0].dir_sensor[0] = 1.0f;
      set.vector[0].ref_eci[0] = 1.0f;
      set.vector[0].t_us = t_us;
      EkfReport r;
      CHECK(ekf_update(h, &set, &r) == EKF_OK);
      CHECK(r.n == 2);
      CHECK(r.entries[0].outcome == EKF_INVALID);
      CHECK(r.entries[0].error == EKF_E_UNKNOWN_SENSOR);
      CHECK(r.entries[1].sensor == 0);
      fused += r.entries[1].outcome == EKF_FUSED;
    }
  }
  CHECK(ekf_estimate(h, &e) == EKF_OK);
  double phi[3] = {w[0] * 300.0, w[1] * 300.0, w[2] * 300.0};
  float qt[4];
  truth(phi, qt);
  double att = angle(e.q_eci_to_body, qt);
  double db = 0.0;
  for (int i = 0; i < 3; i++) db = fmax(db, fabs((double)e.gyro_bias_rad_s[i] - bias[i]));
  EkfHealth hl;
  CHECK(ekf_health(h, &hl) == EKF_OK);
  printf("300 s, a star solution a second (%d fused): attitude error %.2e rad "
         "(1σ %.2e), bias error %.2e rad/s (1σ %.2e); %u propagations, slot 3 refused "
         "%u times\n",
         fused, att, (double)e.sigma[0], db, (double)e.sigma[3],
         (unsigned)hl.propagations, (unsigned)hl.vector[3].invalid);
  /* Exact star solutions: the error is the filter's own settling, far inside its σ. */
  CHECK(fused >= 295);
  CHECK(att < 3.0 * e.sigma[0] && att < 2e-4);
  CHECK(db < 3.0 * e.sigma[3] && db < 1e-4);
  CHECK(hl.propagations == 6000u);
  CHECK(hl.initialised == 1);
  /* A NaN gyro sample is refused with its code, and the filter goes on. */
  EkfVec3 nan3 = {{NAN, 0.0f, 0.0f}};
  CHECK(ekf_propagate(h, &nan3, 300u * 1000000u + 50000u) == EKF_E_NON_FINITE);
  CHECK(ekf_propagate(h, NULL, 0) == EKF_E_NULL);
  CHECK(ekf_destroy(h) == EKF_OK);
}

int main(void) {
  errors_are_codes();
  flies_against_the_truth();
  if (failures) {
    printf("%d checks failed\n", failures);
    return 1;
  }
  printf("C API: every check passed\n");
  return 0;
}
