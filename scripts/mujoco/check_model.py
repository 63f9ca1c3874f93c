#!/usr/bin/env python3
"""Compares puma560.xml (through model_check) with `vsfc model puma560` at random states: the
inertia matrix (with rotor inertia), gravity torque, C(q, q') q', tool pose and Jacobian of the
bare arm (BARE_XML: make_puma560_xml.py --tool-mass 0, as `vsfc model` has no tool), and
checks that XML's tool is vsfc's add_point_mass_at_tool: a 0.2 kg point at the tool point adds
exactly m J_p^T J_p to M and m J_p^T (-g) to G.
Usage: check_model.py VSFC MODEL_CHECK XML BARE_XML [N]"""
import json, random, subprocess, sys

vsfc, checker, xml, bare = sys.argv[1:5]
n = int(sys.argv[5]) if len(sys.argv) > 5 else 20
rng = random.Random(14)
worst = {"inertia": 0.0, "gravity": 0.0, "coriolis": 0.0, "position": 0.0, "jacobian": 0.0,
         "tool M": 0.0, "tool G": 0.0}
TOOL_MASS, G0 = 0.2, 9.81


def rel(a, b):
    scale = max(max(abs(x) for x in b), 1e-300)
    return max(abs(x - y) for x, y in zip(a, b)) / scale


for i in range(n):
    q = [rng.uniform(-3, 3) for _ in range(6)]
    qd = [rng.uniform(-2, 2) for _ in range(6)]
    fmt = lambda v: ",".join(repr(x) for x in v)
    V = json.loads(subprocess.check_output(
        [vsfc, "model", "puma560", "--q", fmt(q), "--qd", fmt(qd), "--no-friction", "--json"]))
    M = json.loads(subprocess.check_output(
        [checker, bare] + [repr(x) for x in q] + [repr(x) for x in qd]))
    worst["inertia"] = max(worst["inertia"],
                           rel(M["inertia_rowmajor_kg_m2"], [x for r in V["inertia"] for x in r]))
    worst["gravity"] = max(worst["gravity"], rel(M["gravity_N_m"], V["gravity"]))
    worst["coriolis"] = max(worst["coriolis"], rel(M["coriolis_qd_N_m"], V["coriolis"]))
    worst["position"] = max(worst["position"],
                            rel(M["tool_position_m"], [V["fk"][r][3] for r in range(3)]))
    T = json.loads(subprocess.check_output([checker, xml] + [repr(x) for x in q]))
    Jp = [T["jacobian_linear_rowmajor"][6 * r:6 * r + 6] for r in range(3)]
    dM = [TOOL_MASS * sum(Jp[r][i] * Jp[r][j] for r in range(3)) for i in range(6) for j in range(6)]
    dG = [TOOL_MASS * G0 * Jp[2][i] for i in range(6)]
    worst["tool M"] = max(worst["tool M"], rel(
        [a - b for a, b in zip(T["inertia_rowmajor_kg_m2"], M["inertia_rowmajor_kg_m2"])], dM))
    worst["tool G"] = max(worst["tool G"],
                          rel([a - b for a, b in zip(T["gravity_N_m"], M["gravity_N_m"])], dG))
    Jv = [x for r in V["jacobian"] for x in r]
    worst["jacobian"] = max(worst["jacobian"], rel(
        M["jacobian_linear_rowmajor"] + M["jacobian_angular_rowmajor"], Jv))
print(f"{n} random states, largest difference relative to the largest entry:")
for k, v in worst.items():
    print(f"  {k:9s} {v:.2e}")
sys.exit(0 if max(worst.values()) < 1e-9 else 1)
