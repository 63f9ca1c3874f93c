// Prints MuJoCo's joint-space inertia matrix M(q) (with armature), gravity torque G(q), C(q,q')q',
// the tool point's position and the tool-point Jacobian for puma560.xml at a joint state, as
// JSON, to compare with `vsfc model puma560 --q ... --json`.
// Usage: model_check MODEL.xml q1 .. q6 [qd1 .. qd6]
#include <mujoco/mujoco.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

static void print_vec(const char* name, const mjtNum* x, int n, int last) {
  printf("  \"%s\": [", name);
  for (int i = 0; i < n; ++i) printf("%s%.17g", i ? ", " : "", x[i]);
  printf("]%s\n", last ? "" : ",");
}

int main(int argc, char** argv) {
  if (argc != 8 && argc != 14) {
    fprintf(stderr, "usage: %s MODEL.xml q1..q6 [qd1..qd6]\n", argv[0]);
    return 2;
  }
  char err[1000] = "";
  mjModel* m = mj_loadXML(argv[1], NULL, err, sizeof err);
  if (!m) {
    fprintf(stderr, "mj_loadXML: %s\n", err);
    return 1;
  }
  if (err[0]) fprintf(stderr, "mj_loadXML warning: %s\n", err);
  mjData* d = mj_makeData(m);
  const int nv = m->nv;
  for (int i = 0; i < nv; ++i) d->qpos[i] = atof(argv[2 + i]);
  // Gravity: bias at q' = 0.
  mj_forward(m, d);
  mjtNum G[6], M[36], Cqd[6] = {0}, jacp[18], jacr[18];
  memcpy(G, d->qfrc_bias, sizeof G);
  mj_fullM(m, M, d->qM);
  const int tool = mj_name2id(m, mjOBJ_SITE, "tool");
  mj_jacSite(m, d, jacp, jacr, tool);
  printf("{\n");
  print_vec("q_rad", d->qpos, nv, 0);
  print_vec("tool_position_m", d->site_xpos + 3 * tool, 3, 0);
  print_vec("tool_rotation_rowmajor", d->site_xmat + 9 * tool, 9, 0);
  print_vec("gravity_N_m", G, nv, 0);
  print_vec("inertia_rowmajor_kg_m2", M, nv * nv, 0);
  print_vec("jacobian_linear_rowmajor", jacp, 3 * nv, 0);
  print_vec("jacobian_angular_rowmajor", jacr, 3 * nv, argc == 8);
  if (argc == 14) {
    for (int i = 0; i < nv; ++i) d->qvel[i] = atof(argv[8 + i]);
    mj_forward(m, d);
    for (int i = 0; i < nv; ++i) Cqd[i] = d->qfrc_bias[i] - G[i];
    print_vec("coriolis_qd_N_m", Cqd, nv, 1);
  }
  printf("}\n");
  mj_deleteData(d);
  mj_deleteModel(m);
  return 0;
}
