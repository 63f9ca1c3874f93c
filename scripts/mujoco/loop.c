// The sampled force-control loop of vsfc's tests/bench/cases/rigid-paper.toml, on MuJoCo 2.2:
// the plant is puma560.xml integrated by MuJoCo's RK4 (mjINT_RK4) with the torque held over each
// step; the contact spring-damper is a passive force (mjcb_passive), so RK4 evaluates it at every
// stage; the controller is a transcription of vsfc's src/control/controller.cpp (continuous law,
// digital W_f sampled at force ticks, exact ZOH second filter and integrator, computed-torque
// resolved acceleration at T_P with the J^T f_m feed-forward held at the force sample), with its
// nominal model taken from MuJoCo (M with armature, qfrc_bias, site Jacobian, cdof_dot).
//
// Usage: loop MODEL.xml --q q1 q2 q3 q4 q5 q6 [--substeps N] [--out FILE.csv]
//   --q         start joint angles (rad), at rest, in contact at the 3 N equilibrium (vsfc's
//               first trajectory row; compare.sh reads it from vsfc's CSV)
//   --substeps  RK4 steps per position period (1: dt = T_P; 2, 4: the convergence check)
//   --out       CSV of t_s and the true contact force in the task frame (N), one row per tick
// Prints loop_wall_s (the 5-s loop alone) and process_wall_s (from main's entry, model load
// included) to stderr.
#include <math.h>
#include <mujoco/mujoco.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

// ---- The case (tests/bench/cases/rigid-paper.toml) and vsfc's defaults it relies on ----------
static const double kTF = 0.0106;  // controller.force_period_s
static const int kDivider = 6;     // force_period_s / position_period_s
static const double kDuration = 5.0;
static const double kKp[6] = {900, 900, 900, 900, 900, 900};  // 1/s^2
static const double kKv[6] = {60, 60, 60, 60, 60, 60};        // 1/s
static const double kTs = 0.02;                               // surface_time_constant_s
static const double kKs = 0.156667;                           // surface_gain
static const double kKi = 2e-4;                               // integrator_gain_m_per_N_s
static const double kT = 0.0166667;                           // filter2_time_constant_s
static const double kDelta = 0.38;                            // cont_delta_N
static const double kTf = 0.02;     // measurement.filter_time_constant_s (digital)
static const int kSampleEvery = 6;  // measurement.rate = "force": sampled at force ticks
static const double kF0 = 3.0, kF1 = 6.0, kStepAt = 1.0;   // reference, N along task z; s
static const double kPe[3] = {0.45, -0.15, -0.25};         // surface_point_m
static const double kN[3] = {0.0, 0.0, 1.0};               // surface_normal (into free space)
static const double kKe = 5e4, kDe = 50.0;                 // N/m, N s/m (linear normal law)
static const double kDlsManip = 1e-3, kDlsDamping = 0.02;  // vsfc defaults
// Joint torque limits: none for the built-in PUMA 560 (infinite), so no clipping.

// ---- Small linear algebra ---------------------------------------------------------------------
static void cross(const double a[3], const double b[3], double c[3]) {
  c[0] = a[1] * b[2] - a[2] * b[1];
  c[1] = a[2] * b[0] - a[0] * b[2];
  c[2] = a[0] * b[1] - a[1] * b[0];
}
static double dot3(const double a[3], const double b[3]) {
  return a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
}
// R^T v and R v for row-major 3x3 R
static void mulT(const double R[9], const double v[3], double o[3]) {
  for (int i = 0; i < 3; ++i) o[i] = R[i] * v[0] + R[3 + i] * v[1] + R[6 + i] * v[2];
}
static void mul(const double R[9], const double v[3], double o[3]) {
  for (int i = 0; i < 3; ++i) o[i] = R[3 * i] * v[0] + R[3 * i + 1] * v[1] + R[3 * i + 2] * v[2];
}

// Solves A x = b (6x6 row-major, copied) by LU with partial pivoting; returns det(A).
static double solve6(const double Ain[36], const double b[6], double x[6]) {
  double A[36], r[6];
  memcpy(A, Ain, sizeof A);
  memcpy(r, b, sizeof r);
  double det = 1.0;
  for (int c = 0; c < 6; ++c) {
    int p = c;
    for (int i = c + 1; i < 6; ++i)
      if (fabs(A[6 * i + c]) > fabs(A[6 * p + c])) p = i;
    if (p != c) {
      for (int j = 0; j < 6; ++j) {
        double t = A[6 * c + j];
        A[6 * c + j] = A[6 * p + j];
        A[6 * p + j] = t;
      }
      double t = r[c];
      r[c] = r[p];
      r[p] = t;
      det = -det;
    }
    det *= A[6 * c + c];
    if (A[6 * c + c] == 0) continue;
    for (int i = c + 1; i < 6; ++i) {
      const double f = A[6 * i + c] / A[6 * c + c];
      for (int j = c; j < 6; ++j) A[6 * i + j] -= f * A[6 * c + j];
      r[i] -= f * r[c];
    }
  }
  for (int i = 5; i >= 0; --i) {
    double s = r[i];
    for (int j = i + 1; j < 6; ++j) s -= A[6 * i + j] * x[j];
    x[i] = s / A[6 * i + i];
  }
  return det;
}

// Rotation vector of R (row-major), as Eigen's AngleAxisd(R): through the unit quaternion,
// angle = 2 atan2(|v|, |w|), accurate for small angles.
static void rotation_vector(const double R[9], double out[3]) {
  double q[4];
  mju_mat2Quat(q, R);
  const double n = sqrt(q[1] * q[1] + q[2] * q[2] + q[3] * q[3]);
  if (n < 1e-300) {
    out[0] = out[1] = out[2] = 0;
    return;
  }
  const double s = q[0] < 0 ? -1.0 : 1.0;
  const double angle = 2.0 * atan2(n, fabs(q[0]));
  for (int i = 0; i < 3; ++i) out[i] = s * q[1 + i] / n * angle;
}

// ---- The plant's contact: a passive force, evaluated at every RK4 stage ------------------------
static int g_site = -1;       // the tool point (origin of {6})
static int g_in_contact = 1;  // the run starts in contact (vsfc's contact mode)
static double g_pe[3];        // surface point

// Normal force on the tool (N, along n), from the tool point's position and velocity.
static double contact_normal(const mjModel* m, const mjData* d, double jacp[18]) {
  mj_jacSite(m, d, jacp, NULL, g_site);
  const double* x = d->site_xpos + 3 * g_site;
  double v[3] = {0, 0, 0};
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 6; ++j) v[i] += jacp[6 * i + j] * d->qvel[j];
  const double dx[3] = {g_pe[0] - x[0], g_pe[1] - x[1], g_pe[2] - x[2]};
  const double pen = dot3(kN, dx), pen_rate = -dot3(kN, v);
  return kKe * pen + kDe * pen_rate;
}

static void contact_passive(const mjModel* m, mjData* d) {
  if (!g_in_contact) return;
  double jacp[18];
  const double fn = contact_normal(m, d, jacp);
  // F_c = fn n acts on the tool: qfrc += J_p^T F_c
  for (int j = 0; j < 6; ++j)
    d->qfrc_passive[j] += fn * (jacp[j] * kN[0] + jacp[6 + j] * kN[1] + jacp[12 + j] * kN[2]);
}

// ---- The controller (vsfc's HybridController, this case's paths only) --------------------------
typedef struct {
  double RK[9];  // task frame K in base axes (columns x_K, y_K, z_K), row-major
  double p0[3], R0[9];
  double f_m[3], f[3], f_prev[3], w_k[3], Xf_k[3], z[3];
  long force_tick_start;
} Controller;

static void task_frame(double RK[9]) {
  const double z[3] = {-kN[0], -kN[1], -kN[2]};
  double x[3] = {1 - z[0] * z[0], -z[0] * z[1], -z[0] * z[2]};
  double nx = sqrt(dot3(x, x));
  if (nx < 1e-6) {
    x[0] = -z[1] * z[0];
    x[1] = 1 - z[1] * z[1];
    x[2] = -z[1] * z[2];
    nx = sqrt(dot3(x, x));
  }
  for (int i = 0; i < 3; ++i) x[i] /= nx;
  double y[3];
  cross(z, x, y);
  for (int i = 0; i < 3; ++i) {
    RK[3 * i] = x[i];
    RK[3 * i + 1] = y[i];
    RK[3 * i + 2] = z[i];
  }
}

// The sensor's reading in the sensor frame S (the tool frame): the rigid sensor, with tool gravity
// and inertia compensated exactly, reports the force the tool exerts on the environment, -F_c.
static void sensor_S(const mjData* d, double fn, double out[3]) {
  const double f[3] = {-fn * kN[0], -fn * kN[1], -fn * kN[2]};
  mulT(d->site_xmat + 9 * g_site, f, out);
}

static void reference(double t, double* fd_z) {
  *fd_z = t >= kStepAt ? kF1 : kF0;  // a step: f_d' = 0
}

// J'(q, q') q' of the tool point from MuJoCo's cdof_dot (= cvel x cdof, mj_comVel): the spatial
// acceleration at q'' = 0, moved from the com-based origin to the point with the w x v term.
static void jdot_qdot(const mjModel* m, const mjData* d, int body, double out[6]) {
  double a[6] = {0, 0, 0, 0, 0, 0};
  for (int b = body; b > 0; b = m->body_parentid[b])
    for (int j = m->body_dofadr[b]; j < m->body_dofadr[b] + m->body_dofnum[b]; ++j)
      for (int i = 0; i < 6; ++i) a[i] += d->cdof_dot[6 * j + i] * d->qvel[j];
  const double* c = d->subtree_com + 3 * m->body_rootid[body];
  const double* p = d->site_xpos + 3 * g_site;
  const double r[3] = {p[0] - c[0], p[1] - c[1], p[2] - c[2]};
  const double* w = d->cvel + 6 * body;
  double wr[3], vp[3], ar[3], wv[3];
  cross(w, r, wr);
  for (int i = 0; i < 3; ++i) vp[i] = w[3 + i] + wr[i];
  cross(a, r, ar);
  cross(w, vp, wv);
  for (int i = 0; i < 3; ++i) {
    out[i] = a[3 + i] + ar[i] + wv[i];  // linear, at the tool point
    out[3 + i] = a[i];                  // angular
  }
}

// One position tick k at the state in d (mj_forward done): writes the torque into qfrc_applied.
static long g_dls_ticks = 0;
static void controller_step(Controller* C, const mjModel* m, mjData* d, long k, double fn,
                            int tool_body) {
  const double TP = kTF / kDivider, t = (double)k * TP;
  const double* R = d->site_xmat + 9 * g_site;
  const double* p = d->site_xpos + 3 * g_site;
  if (k % kSampleEvery == 0) {  // force sample, rotated into K, then the digital W_f
    double fS[3], fW[3];
    sensor_S(d, fn, fS);
    mul(R, fS, fW);
    memcpy(C->f_prev, C->f_m, sizeof C->f_m);
    mulT(C->RK, fW, C->f_m);
    const double b = exp(-TP * kSampleEvery / kTf);
    for (int j = 0; j < 3; ++j) C->f[j] = b * C->f[j] + (1.0 - b) * C->f_m[j];
  }
  double fd[3] = {0, 0, 0};
  reference(t, &fd[2]);
  if (k % kDivider == 0) {  // force tick: W and W_i to t_k exactly (ZOH), then the law
    const double tau_k = (double)(k - C->force_tick_start) * TP;
    const double e = exp(-tau_k / kT);
    for (int j = 0; j < 3; ++j) {
      C->Xf_k[j] += kKi * (C->z[j] * tau_k + kT * (C->w_k[j] - C->z[j]) * (1.0 - e));
      C->w_k[j] = C->z[j] + (C->w_k[j] - C->z[j]) * e;
    }
    C->force_tick_start = k;
    for (int j = 0; j < 3; ++j) {  // force_axes = "xyz"
      const double fdot = (C->f_m[j] - C->f[j]) / kTf;
      const double fe = fd[j] - C->f[j], fe_dot = 0.0 - fdot;
      const double h = kTs * fe_dot + fe - kKs * C->w_k[j];
      C->z[j] = fabs(fe) * h / (fabs(h) + kDelta);  // continuous law, eqs. 24, 25
    }
  }
  double Xr[3], Xr_d[3], Xr_dd[3];
  const double tau = (double)(k - C->force_tick_start) * TP, e = exp(-tau / kT);
  for (int j = 0; j < 3; ++j) {
    const double w = C->z[j] + (C->w_k[j] - C->z[j]) * e;
    Xr[j] = C->Xf_k[j] + kKi * (C->z[j] * tau + kT * (C->w_k[j] - C->z[j]) * (1.0 - e));
    Xr_d[j] = kKi * w;
    Xr_dd[j] = kKi * (C->z[j] - w) / kT;
  }
  // Position loop: resolved acceleration in K, computed torque with MuJoCo's model.
  double jacp[18], jacr[18], J[36];
  mj_jacSite(m, d, jacp, jacr, g_site);
  memcpy(J, jacp, sizeof jacp);
  memcpy(J + 18, jacr, sizeof jacr);
  double v[6] = {0, 0, 0, 0, 0, 0};
  for (int i = 0; i < 6; ++i)
    for (int j = 0; j < 6; ++j) v[i] += J[6 * i + j] * d->qvel[j];
  double jd[6];
  jdot_qdot(m, d, tool_body, jd);
  double dp[3] = {p[0] - C->p0[0], p[1] - C->p0[1], p[2] - C->p0[2]}, X[3], Xd[3], wK[3];
  mulT(C->RK, dp, X);
  mulT(C->RK, v, Xd);
  mulT(C->RK, v + 3, wK);
  double Rerr[9], rv[3], eR[3];  // R0 R^T
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j)
      Rerr[3 * i + j] = C->R0[3 * i] * R[3 * j] + C->R0[3 * i + 1] * R[3 * j + 1] +
                        C->R0[3 * i + 2] * R[3 * j + 2];
  rotation_vector(Rerr, rv);
  mulT(C->RK, rv, eR);
  double a_lin[3], a_rot[3], acc[6];
  for (int j = 0; j < 3; ++j) {
    a_lin[j] = Xr_dd[j] + kKv[j] * (Xr_d[j] - Xd[j]) + kKp[j] * (Xr[j] - X[j]);
    a_rot[j] = -kKv[3 + j] * wK[j] + kKp[3 + j] * eR[j];
  }
  mul(C->RK, a_lin, acc);
  mul(C->RK, a_rot, acc + 3);
  for (int i = 0; i < 6; ++i) acc[i] -= jd[i];
  double qdd[6];
  const double det = solve6(J, acc, qdd);
  if (fabs(det) < kDlsManip) {  // damped least squares (not reached in this case)
    double A[36], y[6];
    const double l2 = kDlsDamping * kDlsDamping;
    for (int i = 0; i < 6; ++i)
      for (int j = 0; j < 6; ++j) {
        double s = 0;
        for (int c = 0; c < 6; ++c) s += J[6 * i + c] * J[6 * j + c];
        A[6 * i + j] = s + (i == j ? l2 : 0.0);
      }
    solve6(A, acc, y);
    for (int c = 0; c < 6; ++c) {
      qdd[c] = 0;
      for (int i = 0; i < 6; ++i) qdd[c] += J[6 * i + c] * y[i];
    }
    ++g_dls_ticks;
  }
  // tau = M q''* + C q' + G + J^T [R_K f_m; 0]   (M includes the armature Jm G^2)
  double Mq[6], fW[3];
  mj_mulM(m, d, Mq, qdd);
  mul(C->RK, C->f_m, fW);
  for (int j = 0; j < 6; ++j)
    d->qfrc_applied[j] =
        Mq[j] + d->qfrc_bias[j] + jacp[j] * fW[0] + jacp[6 + j] * fW[1] + jacp[12 + j] * fW[2];
}

static double now_s(void) {
  struct timespec ts;
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

int main(int argc, char** argv) {
  const double t_main = now_s();
  const char *xml = NULL, *out = NULL;
  double q0[6];
  int have_q = 0, substeps = 1, repeat = 1, serve = 0;
  for (int i = 1; i < argc; ++i) {
    if (!strcmp(argv[i], "--q") && i + 6 < argc) {
      for (int j = 0; j < 6; ++j) q0[j] = strtod(argv[++i], NULL);
      have_q = 1;
    } else if (!strcmp(argv[i], "--substeps") && i + 1 < argc) {
      substeps = atoi(argv[++i]);
    } else if (!strcmp(argv[i], "--repeat") && i + 1 < argc) {
      repeat = atoi(argv[++i]);
    } else if (!strcmp(argv[i], "--serve")) {
      serve = 1;  // one run per line on stdin, its wall time (s) on stdout; ends at end of input
    } else if (!strcmp(argv[i], "--out") && i + 1 < argc) {
      out = argv[++i];
    } else if (!xml && argv[i][0] != '-') {
      xml = argv[i];
    } else {
      fprintf(stderr, "unknown argument '%s'\n", argv[i]);
      return 2;
    }
  }
  if (serve && (repeat != 1 || out)) {
    fprintf(stderr, "--serve takes neither --repeat nor --out\n");
    return 2;
  }
  if (!xml || !have_q || substeps < 1 || repeat < 1) {
    fprintf(
        stderr,
        "usage: %s MODEL.xml --q q1..q6 [--substeps N] [--repeat N | --serve] [--out FILE.csv]\n",
        argv[0]);
    return 2;
  }
  char err[1000] = "";
  mjModel* m = mj_loadXML(xml, NULL, err, sizeof err);
  if (!m) {
    fprintf(stderr, "mj_loadXML: %s\n", err);
    return 1;
  }
  if (m->nv != 6) {
    fprintf(stderr, "%s: expected 6 joints, got %d\n", xml, m->nv);
    return 1;
  }
  const double TP = kTF / kDivider;
  m->opt.timestep = TP / substeps;
  m->opt.integrator = mjINT_RK4;
  g_site = mj_name2id(m, mjOBJ_SITE, "tool");
  if (g_site < 0) {
    fprintf(stderr, "%s: no site 'tool'\n", xml);
    return 1;
  }
  const int tool_body = m->site_bodyid[g_site];
  memcpy(g_pe, kPe, sizeof g_pe);
  mjcb_passive = contact_passive;
  mjData* d = mj_makeData(m);
  const long K = lround(kDuration / TP);
  double* fz = malloc(sizeof(double) * (size_t)(K + 1) * 3);
  long lost = 0;
  double* loop_times = malloc(sizeof(double) * (size_t)repeat);
  Controller C;
  for (int rep = 0; serve || rep < repeat; rep += !serve) {  // serve: until end of input
    if (serve) {  // one run per input line (of any length); end of input ends the program
      int ch;
      while ((ch = getchar()) != EOF && ch != '\n') {
      }
      if (ch == EOF) break;
    }
    // Every repetition runs the same 5-s loop from the same start (warm caches after the first),
    // as vsfc's benchmark repeats simulate() in one process.
    mj_resetData(m, d);
    g_in_contact = 1;
    g_dls_ticks = 0;
    lost = 0;
    const double t0 = now_s();
    for (int j = 0; j < 6; ++j) d->qpos[j] = q0[j];  // at rest: qvel = 0 after the reset
    memset(&C, 0, sizeof C);
    task_frame(C.RK);
    for (long k = 0; k <= K; ++k) {
      mj_forward(m, d);  // kinematics, M, bias and the contact at the state of tick k
      double jacp[18];
      const double fn = contact_normal(m, d, jacp);
      if (fn < 0 && g_in_contact) {  // vsfc's contact mode ends when the force falls through 0
        g_in_contact = 0;
        ++lost;
      }
      const double fS = g_in_contact ? fn : 0.0;
      double fK[3] = {0, 0, 0};
      {
        const double f[3] = {-fS * kN[0], -fS * kN[1], -fS * kN[2]};
        mulT(C.RK, f, fK);  // the force on the environment in K (vsfc's f_true)
      }
      for (int i = 0; i < 3; ++i) fz[3 * k + i] = fK[i];
      if (k == 0) {  // HybridController::reset
        memcpy(C.p0, d->site_xpos + 3 * g_site, sizeof C.p0);
        memcpy(C.R0, d->site_xmat + 9 * g_site, sizeof C.R0);
        double s[3], w[3];
        sensor_S(d, fS, s);
        mul(C.R0, s, w);
        mulT(C.RK, w, C.f_m);
        memcpy(C.f, C.f_m, sizeof C.f);
        memcpy(C.f_prev, C.f_m, sizeof C.f);
      }
      if (k == K) break;
      controller_step(&C, m, d, k, fS, tool_body);
      // qacc under the new torque (position and velocity stages are those of tick k), then RK4
      mj_forwardSkip(m, d, mjSTAGE_VEL, 1);
      mj_RungeKutta(m, d, 4);
      for (int s = 1; s < substeps; ++s) mj_step(m, d);
    }
    const double dt = now_s() - t0;
    if (serve) {  // no statistics kept: the driver pairs the times
      printf("%.9f\n", dt);
      fflush(stdout);
    } else {
      loop_times[rep] = dt;
    }
  }
  if (serve) return 0;
  // The first run's time (a process that runs the loop once) and the median of all.
  const double loop_s = loop_times[0];
  for (int i = 1; i < repeat; ++i)  // insertion sort of the repeats
    for (int j = i; j > 0 && loop_times[j] < loop_times[j - 1]; --j) {
      const double t = loop_times[j];
      loop_times[j] = loop_times[j - 1];
      loop_times[j - 1] = t;
    }
  const double loop_median_s = repeat % 2
                                   ? loop_times[repeat / 2]
                                   : 0.5 * (loop_times[repeat / 2 - 1] + loop_times[repeat / 2]);
  if (out) {
    FILE* fp = fopen(out, "w");
    if (!fp) {
      perror(out);
      return 1;
    }
    fprintf(fp, "t_s,f_true_x_N,f_true_y_N,f_true_z_N\n");
    for (long k = 0; k <= K; ++k)
      fprintf(fp, "%.17g,%.17g,%.17g,%.17g\n", (double)k * TP, fz[3 * k], fz[3 * k + 1],
              fz[3 * k + 2]);
    fclose(fp);
  }
  fprintf(stderr,
          "mujoco %s RK4 dt = T_P/%d = %.6g s, %ld ticks, contact_lost=%ld dls_ticks=%ld "
          "f_z_end=%.9f N\n",
          mj_versionString(), substeps, m->opt.timestep, K, lost, g_dls_ticks, fz[3 * K + 2]);
  fprintf(stderr, "loop_wall_s=%.6f\nloop_median_s=%.6f\nrepeats=%d\nprocess_wall_s=%.6f\n", loop_s,
          loop_median_s, repeat, now_s() - t_main);
  free(fz);
  mj_deleteData(d);
  mj_deleteModel(m);
  return 0;
}
