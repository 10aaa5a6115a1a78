#!/usr/bin/env python3
"""FASTSim 3.1.0 and fueltwin side by side on UDDS, HWFET and US06 at 10 Hz.

Run by scripts/bench_fastsim.sh inside a virtualenv with fastsim==3.1.0. For each cycle: reads
the EPA schedule (1 Hz, FASTSim's own CSV format, from ../shared/data/cycles), resamples it to
10 Hz with FASTSim's Cycle.resample(0.1), runs FASTSim's 2012_Ford_Fusion.yaml over it (the
SimDrive built outside the timer, the best of several run() calls timed, history saving off and
on), writes the same 10 Hz trace as a canonical fueltwin CSV, and times fueltwin's estimator
over that file with the helper program (the best of repeated replays of a trace read once).
Prints steps per second both ways, their ratio, and fuel economy both ways; writes a JSON
summary.

Fuel economy is given in miles per gallon of gasoline equivalent at 33.7 kWh per gallon (the
convention of FASTSim's labels) for both programs, from each one's fuel energy, so the two are
comparable; fueltwin's own mpg (from fuel mass and the vehicle file's density) is given too.
"""

import argparse
import csv
import json
import os
import platform
import subprocess
import sys
import time

import fastsim as fsim

KWH_PER_GALLON = 33.7
METRES_PER_MILE = 1609.344


def load_cycle(path):
    with open(path, newline="") as f:
        rows = list(csv.DictReader(f))
    return fsim.Cycle.from_dict(
        {
            "time_seconds": [float(r["cycSecs"]) for r in rows],
            "speed_meters_per_second": [float(r["cycMps"]) for r in rows],
            "grade": [float(r.get("cycGrade", 0.0) or 0.0) for r in rows],
        }
    )


def time_fastsim(veh, cyc, params, save_interval, repeat):
    best = float("inf")
    result = None
    for _ in range(repeat):
        v = veh.copy()
        v.set_save_interval(save_interval)
        sd = fsim.SimDrive(v, cyc.copy(), params)
        t = time.perf_counter()
        sd.run()
        best = min(best, time.perf_counter() - t)
        result = sd
    return best, result


def fastsim_totals(sd):
    d = sd.to_dict()
    veh = d["veh"]
    conv = next(iter(veh["pt_type"].values()))
    fuel_j = conv["fc"]["state"]["energy_fuel_joules"]
    dist_m = veh["state"]["dist_meters"]
    return fuel_j, dist_m


def write_canonical(cyc, path):
    d = cyc.to_dict()
    t = d["time_seconds"]
    v = d["speed_meters_per_second"]
    g = d.get("grade", [0.0] * len(t))
    with open(path, "w") as f:
        f.write("time_s,speed_kph,grade_pct\n")
        for ti, vi, gi in zip(t, v, g):
            f.write(f"{ti:.1f},{vi * 3.6:.6f},{gi * 100.0:.6f}\n")


def mpgge(fuel_j, dist_m):
    if fuel_j <= 0:
        return float("nan")
    return (dist_m / METRES_PER_MILE) / (fuel_j / 3.6e6 / KWH_PER_GALLON)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cycles", required=True, help="folder with udds.csv, hwfet.csv, us06.csv")
    ap.add_argument("--work", required=True, help="folder for the 10 Hz CSV files")
    ap.add_argument("--helper", required=True, help="the bench-fastsim-helper binary")
    ap.add_argument("--vehicle", default="ford-fusion-2011", help="fueltwin vehicle")
    ap.add_argument("--lhv-j-per-kg", type=float, default=42.6e6, help="fueltwin vehicle's LHV")
    ap.add_argument("--repeat", type=int, default=7, help="FASTSim runs per cycle (best counts)")
    ap.add_argument("--json", help="write the summary here")
    a = ap.parse_args()

    veh = fsim.Vehicle.from_resource("2012_Ford_Fusion.yaml")
    sp = fsim.SimParams.default().to_dict()
    # At 10 Hz the Fusion falls a few hundred watts short of the trace in places; FASTSim's
    # reference runs in shared/data allow the miss as well.
    sp["trace_miss_opts"] = "Allow"
    params = fsim.SimParams.from_dict(sp)

    rows = []
    csvs = []
    for name in ["udds", "hwfet", "us06"]:
        cyc = load_cycle(os.path.join(a.cycles, f"{name}.csv")).resample(0.1)
        steps = cyc.len()
        best_off, sd = time_fastsim(veh, cyc, params, None, a.repeat)
        best_on, _ = time_fastsim(veh, cyc, params, 1, a.repeat)
        fuel_j, dist_m = fastsim_totals(sd)
        path = os.path.join(a.work, f"{name}_10hz.csv")
        write_canonical(cyc, path)
        csvs.append(path)
        rows.append(
            {
                "cycle": name,
                "steps": steps,
                "fastsim_steps_per_s": steps / best_off,
                "fastsim_steps_per_s_with_history": steps / best_on,
                "fastsim_distance_km": dist_m / 1000.0,
                "fastsim_fuel_mj": fuel_j / 1e6,
                "fastsim_mpgge": mpgge(fuel_j, dist_m),
            }
        )

    out = subprocess.run([a.helper, a.vehicle] + csvs, check=True, capture_output=True, text=True)
    ft = [json.loads(l) for l in out.stdout.splitlines() if l.strip()]
    for r, f in zip(rows, ft):
        fuel_j = f["fuel_g"] / 1000.0 * a.lhv_j_per_kg
        r.update(
            {
                "fueltwin_steps": f["steps"],
                "fueltwin_steps_per_s": f["steps_per_s"],
                "fueltwin_distance_km": f["distance_km"],
                "fueltwin_fuel_mj": fuel_j / 1e6,
                "fueltwin_mpgge": mpgge(fuel_j, f["distance_km"] * 1000.0),
                "fueltwin_mpg": f["mpg"],
                "ratio": f["steps_per_s"] / r["fastsim_steps_per_s"],
            }
        )

    print(
        f"FASTSim {fsim.__version__} (2012_Ford_Fusion.yaml) and fueltwin ({a.vehicle}, hot start) "
        f"at 10 Hz on {platform.machine()}, {os.cpu_count()} cores, Python {platform.python_version()}"
    )
    print(
        f"{'cycle':<6} {'steps':>6} {'FASTSim steps/s':>16} {'(history on)':>13} "
        f"{'fueltwin steps/s':>17} {'ratio':>6}   {'FASTSim mpgge':>13} {'fueltwin mpgge':>14} {'(mpg)':>6}"
    )
    for r in rows:
        print(
            f"{r['cycle']:<6} {r['steps']:>6} {r['fastsim_steps_per_s']:>16,.0f} "
            f"{r['fastsim_steps_per_s_with_history']:>13,.0f} {r['fueltwin_steps_per_s']:>17,.0f} "
            f"{r['ratio']:>5.1f}x   {r['fastsim_mpgge']:>13.1f} {r['fueltwin_mpgge']:>14.1f} "
            f"{r['fueltwin_mpg']:>6.1f}"
        )
    summary = {
        "fastsim_version": fsim.__version__,
        "machine": platform.machine(),
        "cores": os.cpu_count(),
        "python": platform.python_version(),
        "vehicle_fueltwin": a.vehicle,
        "vehicle_fastsim": "2012_Ford_Fusion.yaml",
        "kwh_per_gallon": KWH_PER_GALLON,
        "cycles": rows,
    }
    if a.json:
        with open(a.json, "w") as f:
            json.dump(summary, f, indent=2)
            f.write("\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
