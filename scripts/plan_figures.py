#!/usr/bin/env python3
"""Figures of a `scanplan plan` run: plan.json (or plan_refused.json) in OUT_DIR.

usage: plan_figures.py OUT_DIR [OUT_DIR ...]
"""
import json
import os
import sys

for d in sys.argv[1:]:
    f = os.path.join(d, "plan.json")
    if not os.path.exists(f):
        f = os.path.join(d, "plan_refused.json")
    j = json.load(open(f))
    v = {c["constraint"]: c for c in j["verification"]}
    ko = max((c for k, c in v.items() if k.startswith("keep_out")), key=lambda c: c["value"])
    it = j["iterations"]
    last = it[-1] if it else {}
    t = j["times"]
    print(f"{d}: {os.path.basename(f)} converged {j['converged']} iterations {len(it)} nodes {j['nodes']}")
    print(f"  scaled |nu|_1 last {last.get('virtual_control_l1', float('nan')):.2e}, step {last.get('step', float('nan')):.2e}")
    print(f"  flight {j['flight']['time_s']:.2f} s, {j['flight']['distance_m']:.1f} m, {j['flight']['views']} views")
    print(f"  c1 LoS max {v['line_of_sight']['value']:.2e}; keep-out largest g {ko['value']:.2e} ({ko['constraint']})")
    for k in ["thrust_max", "thrust_min", "tilt", "speed", "rate", "torque", "thrust_rate", "view_look", "view_position"]:
        c = v[k]
        print(f"  {k}: {c['value']:.4g} vs limit {c['limit']:.4g} (ok {c['ok']})")
    print("  stages: " + ", ".join(f"{k} {t[k]:.2f}" for k in t))
    if j.get("refused"):
        print(f"  REFUSED: {j['refused']}")
