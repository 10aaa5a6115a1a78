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

With --fueltwin BIN it also times the whole process, side by side in the same run: UDDS
repeated --whole-repeats times (10: 136,990 steps at 10 Hz) through FASTSim's run() against
`fueltwin replay FILE` as a process (start, vehicle file, CSV parsing, every step, summary;
wall time and CPU time, each the best of --whole-runs; the CPU-time ratio is the steadier
one on a loaded machine), the same with `-j 1` (one thread: by default the file is read on a
thread of its own beside the model's, which uses a second core), and `fueltwin replay FILE
--out est.csv` with the estimate stream written. With --candump LOG it times `fueltwin replay LOG` too and gives
frames (lines) per second. The machine's load average is printed with the figures.

Fuel economy is given in miles per gallon of gasoline equivalent at 33.7 kWh per gallon (the
convention of FASTSim's labels) for both programs, from each one's fuel energy, so the two are
comparable; fueltwin's own mpg (from fuel mass and the vehicle file's density) is given too.
"""

import argparse
import csv
import json
import os
import platform
import resource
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


def time_fastsim(veh, cyc, params, save_interval, repeat, cpu=None):
    """The best wall time (s) of `repeat` run() calls and the last SimDrive; the best CPU time
    of this process over the call is appended to `cpu` where given."""
    best = float("inf")
    best_cpu = float("inf")
    result = None
    for _ in range(repeat):
        v = veh.copy()
        v.set_save_interval(save_interval)
        sd = fsim.SimDrive(v, cyc.copy(), params)
        c = time.process_time()
        t = time.perf_counter()
        sd.run()
        best = min(best, time.perf_counter() - t)
        best_cpu = min(best_cpu, time.process_time() - c)
        result = sd
    if cpu is not None:
        cpu.append(best_cpu)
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


def repeated_cycle(path, n):
    """The schedule at `path` driven `n` times back to back (1 Hz, each copy 1 s after the last
    point of the one before), resampled to 10 Hz like the others."""
    with open(path, newline="") as f:
        rows = list(csv.DictReader(f))
    t = [float(r["cycSecs"]) for r in rows]
    v = [float(r["cycMps"]) for r in rows]
    g = [float(r.get("cycGrade", 0.0) or 0.0) for r in rows]
    span = t[-1] + 1.0
    return fsim.Cycle.from_dict(
        {
            "time_seconds": [x + k * span for k in range(n) for x in t],
            "speed_meters_per_second": v * n,
            "grade": g * n,
        }
    ).resample(0.1)


def time_process(argv, runs):
    """The best wall time (s) of `runs` runs of `argv`, and its user + system CPU time (s)."""
    best_wall = best_cpu = float("inf")
    for _ in range(runs):
        before = resource.getrusage(resource.RUSAGE_CHILDREN)
        t = time.perf_counter()
        subprocess.run(argv, check=True, stdout=subprocess.DEVNULL)
        wall = time.perf_counter() - t
        after = resource.getrusage(resource.RUSAGE_CHILDREN)
        cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
        best_wall = min(best_wall, wall)
        best_cpu = min(best_cpu, cpu)
    return best_wall, best_cpu


def load_average():
    try:
        return os.getloadavg()
    except OSError:
        return (float("nan"),) * 3


def whole_process(a, veh, params):
    """FASTSim's run() and the whole `fueltwin replay` process on the same long trace."""
    cyc = repeated_cycle(os.path.join(a.cycles, "udds.csv"), a.whole_repeats)
    steps = cyc.len()
    load_before = load_average()
    fs_cpu = []
    fs_best, _ = time_fastsim(veh, cyc, params, None, a.repeat, fs_cpu)
    path = os.path.join(a.work, f"udds{a.whole_repeats}_10hz.csv")
    write_canonical(cyc, path)
    out = os.path.join(a.work, "whole.est.csv")
    base = [a.fueltwin, "-q", "replay", path, "--vehicle", a.vehicle]
    ft_wall, ft_cpu = time_process(base, a.whole_runs)
    # One thread (`-j 1`): a file is otherwise read on a thread beside the model's.
    ft1_wall, ft1_cpu = time_process(base + ["-j", "1"], a.whole_runs)
    ft_out_wall, ft_out_cpu = time_process(base + ["--out", out], a.whole_runs)
    r = {
        "trace": f"UDDS x{a.whole_repeats} at 10 Hz",
        "steps": steps,
        "csv_bytes": os.path.getsize(path),
        "fastsim_run_s": fs_best,
        "fastsim_run_cpu_s": fs_cpu[0],
        "ratio_cpu": fs_cpu[0] / ft_cpu,
        "fueltwin_process_s": ft_wall,
        "fueltwin_process_cpu_s": ft_cpu,
        "fueltwin_process_with_out_s": ft_out_wall,
        "fueltwin_process_with_out_cpu_s": ft_out_cpu,
        "ratio": fs_best / ft_wall,
        "fueltwin_process_one_thread_s": ft1_wall,
        "fueltwin_process_one_thread_cpu_s": ft1_cpu,
        "ratio_one_thread": fs_best / ft1_wall,
        "ratio_one_thread_cpu": fs_cpu[0] / ft1_cpu,
        "ratio_with_out": fs_best / ft_out_wall,
        "load_average_before": load_before,
        "load_average_after": load_average(),
    }
    if a.candump:
        with open(a.candump, "rb") as f:
            frames = sum(1 for line in f if line.strip())
        wall, cpu = time_process([a.fueltwin, "-q", "replay", a.candump], a.whole_runs)
        r.update(
            {
                "candump_log": a.candump,
                "candump_frames": frames,
                "candump_process_s": wall,
                "candump_process_cpu_s": cpu,
                "candump_frames_per_s": frames / wall,
            }
        )
    return r


def mpgge(fuel_j, dist_m):
    if fuel_j <= 0:
        return float("nan")
    return (dist_m / METRES_PER_MILE) / (fuel_j / 3.6e6 / KWH_PER_GALLON)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cycles", required=True, help="folder with udds.csv, hwfet.csv, us06.csv")
    ap.add_argument("--work", required=True, help="folder for the 10 Hz CSV files")
    ap.add_argument("--helper", help="the bench-fastsim-helper binary (absent: no per-cycle part)")
    ap.add_argument("--vehicle", default="ford-fusion-2011", help="fueltwin vehicle")
    ap.add_argument("--lhv-j-per-kg", type=float, default=42.6e6, help="fueltwin vehicle's LHV")
    ap.add_argument("--repeat", type=int, default=7, help="FASTSim runs per cycle (best counts)")
    ap.add_argument("--json", help="write the summary here")
    ap.add_argument("--fueltwin", help="the fueltwin binary: also time the whole process")
    ap.add_argument("--whole-repeats", type=int, default=10, help="UDDS copies in the long trace")
    ap.add_argument("--whole-runs", type=int, default=7, help="runs of each process (best counts)")
    ap.add_argument("--candump", help="a candump log to time `fueltwin replay` on as well")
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

    ft = []
    if a.helper:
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
    for r in rows if ft else []:
        print(
            f"{r['cycle']:<6} {r['steps']:>6} {r['fastsim_steps_per_s']:>16,.0f} "
            f"{r['fastsim_steps_per_s_with_history']:>13,.0f} {r['fueltwin_steps_per_s']:>17,.0f} "
            f"{r['ratio']:>5.1f}x   {r['fastsim_mpgge']:>13.1f} {r['fueltwin_mpgge']:>14.1f} "
            f"{r['fueltwin_mpg']:>6.1f}"
        )
    whole = whole_process(a, veh, params) if a.fueltwin else None
    if whole:
        w = whole
        print(
            f"\nWhole process, {w['trace']} ({w['steps']:,} steps, {w['csv_bytes']:,} bytes of CSV), "
            f"load average {w['load_average_before'][0]:.2f} before, {w['load_average_after'][0]:.2f} after:"
        )
        print(
            f"  FASTSim SimDrive.run()                   {w['fastsim_run_s'] * 1e3:9.1f} ms"
            f"  (CPU {w['fastsim_run_cpu_s'] * 1e3:.0f} ms)"
        )
        print(
            f"  fueltwin replay FILE (process, wall)     {w['fueltwin_process_s'] * 1e3:9.1f} ms"
            f"  (CPU {w['fueltwin_process_cpu_s'] * 1e3:.0f} ms)   {w['ratio']:6.1f}x"
            f"  (by CPU time {w['ratio_cpu']:.1f}x)"
        )
        print(
            f"  fueltwin replay FILE -j 1 (one thread)   {w['fueltwin_process_one_thread_s'] * 1e3:9.1f} ms"
            f"  (CPU {w['fueltwin_process_one_thread_cpu_s'] * 1e3:.0f} ms)   {w['ratio_one_thread']:6.1f}x"
            f"  (by CPU time {w['ratio_one_thread_cpu']:.1f}x)"
        )
        print(
            f"  fueltwin replay FILE --out est.csv       {w['fueltwin_process_with_out_s'] * 1e3:9.1f} ms"
            f"  (CPU {w['fueltwin_process_with_out_cpu_s'] * 1e3:.0f} ms)   {w['ratio_with_out']:6.1f}x"
        )
        if "candump_frames" in w:
            print(
                f"  fueltwin replay LOG ({w['candump_frames']:,} frames)  {w['candump_process_s'] * 1e3:9.1f} ms"
                f"  (CPU {w['candump_process_cpu_s'] * 1e3:.0f} ms)   {w['candump_frames_per_s'] / 1e6:.2f} M frames/s"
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
        "whole_process": whole,
    }
    if a.json:
        with open(a.json, "w") as f:
            json.dump(summary, f, indent=2)
            f.write("\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
