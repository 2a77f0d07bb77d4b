#!/usr/bin/env python3
"""Plot a run of one of the shipped seed models for the README gallery.

    blocksim run models/truck14.toml --csv /tmp/truck14.csv
    python3 tools/plot_model.py truck14 /tmp/truck14.csv docs/truck14.png

    python3 tools/plot_model.py MODEL_NAME CSV [CSV2] OUT.png
    python3 tools/plot_model.py --list

MODEL_NAME is a key of MODELS below (a model path such as models/truck14.toml works too:
its file stem is used). CSV is what `blocksim run MODEL --csv CSV` writes (header
`name [unit]`, `#` lines are comments); CSV2, where a model takes one, is a second run of
the same model (dct_self_energizing: `--set energizing=0`). tools/gallery.sh runs every
model and writes all of docs/*.png.

Each model is one function that picks its panels from the run (`Panel`s of named
`Series`); `render` draws them. Needs matplotlib (pip install matplotlib).
"""
import bisect
import csv
import math
import os
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))

# Unit conversions (multiply the CSV's SI value).
RPM = 60 / (2 * math.pi)  # rad/s -> rpm
BAR = 1e-5  # Pa -> bar
MM = 1e3  # m -> mm
MPH = 1 / 0.44704  # m/s -> mph

# ------------------------------------------------------------------ data


def read(path):
    """Columns of a blocksim CSV (or any CSV with a `time` column), by signal name."""
    with open(path, newline="") as f:
        rows = [r for r in csv.reader(f) if r and not r[0].startswith("#")]
    names = [c.split(" [")[0].strip() for c in rows[0]]
    cols = {n: [] for n in names}
    for r in rows[1:]:
        for n, x in zip(names, r):
            cols[n].append(float(x))
    cols["__file__"] = path
    return cols


def column(d, name):
    if name not in d:
        sys.exit(
            f"plot_model: {d['__file__']} has no signal `{name}` (is it in the model's "
            "[simulation.output] signals?)"
        )
    return d[name]


def transitions(d, mode, value):
    """Times at which the signal `mode` becomes `value` (entered) and leaves it."""
    t, m = column(d, "time"), column(d, mode)
    on, off = [], []
    for k in range(1, len(m)):
        if m[k] == value and m[k - 1] != value:
            on.append(t[k])
        elif m[k] != value and m[k - 1] == value:
            off.append(t[k])
    return on, off


def intervals(d, signal, pred):
    """(t0, t1) intervals over which pred(signal) holds, to the sample."""
    t, x = column(d, "time"), column(d, signal)
    out, start = [], None
    for k in range(len(t)):
        if pred(x[k]) and start is None:
            start = t[k]
        elif not pred(x[k]) and start is not None:
            out.append((start, t[k]))
            start = None
    if start is not None:
        out.append((start, t[-1]))
    return out


def mean_over(d, signal, t0, t1):
    xs = [x for t, x in zip(column(d, "time"), column(d, signal)) if t0 <= t <= t1]
    return sum(xs) / len(xs)


def first_time(d, signal, pred, after=-math.inf):
    for t, x in zip(column(d, "time"), column(d, signal)):
        if t > after and pred(x):
            return t
    return None


# ------------------------------------------------------------------ figure description


class Series:
    """One line: `signal` of run `run` (0: CSV, 1: CSV2, or a named extra data set),
    times `scale` plus `offset`. `step` draws a staircase; other keywords go to matplotlib."""

    def __init__(self, signal, label, scale=1.0, offset=0.0, run=0, step=False, **style):
        self.signal, self.label, self.scale, self.offset = signal, label, scale, offset
        self.run, self.step, self.style = run, step, style


class Panel:
    """One axes: its series, y label and decorations.

    right: a Panel drawn on a twin y axis (its series, ylabel and legend).
    hlines: (y, label, style dict) reference levels; vlines: (t, label, style dict) instants;
    spans: (t0, t1, label, style dict) shaded intervals; label None leaves it off the legend.
    marks: (t, text) instants named at the top of the axes (the line itself is a vline).
    yticks / yticklabels, ylim, legend (loc or None), text (x, y, string in axes
    coordinates, fontsize 8).
    """

    def __init__(self, ylabel, series, legend="upper right", right=None, hlines=(), vlines=(),
                 spans=(), marks=(), yticks=None, yticklabels=None, ylim=None, text=None, ncol=1):
        self.ylabel, self.series, self.legend, self.right = ylabel, series, legend, right
        self.hlines, self.vlines, self.spans, self.marks = hlines, vlines, spans, marks
        self.yticks, self.yticklabels, self.ylim, self.text, self.ncol = yticks, yticklabels, ylim, text, ncol


class Figure:
    def __init__(self, title, panels, figsize=(9, 7), dpi=100, xlabel="time (s)", legend_fontsize=8,
                 heights=None):
        self.title, self.panels, self.figsize, self.dpi, self.xlabel = title, panels, figsize, dpi, xlabel
        self.legend_fontsize, self.heights = legend_fontsize, heights  # heights: relative panel heights


def draw_series(ax, runs, s):
    d = runs[s.run]
    t = column(d, "time")
    y = [x * s.scale + s.offset for x in column(d, s.signal)]
    if s.step:
        return ax.step(t, y, where="post", label=s.label, **s.style)
    return ax.plot(t, y, label=s.label, **s.style)


def draw_panel(ax, runs, p):
    for t0, t1, label, style in p.spans:
        ax.axvspan(t0, t1, label=label, **{"color": "0.9", "lw": 0, **style})
    for s in p.series:
        draw_series(ax, runs, s)
    for y, label, style in p.hlines:
        ax.axhline(y, label=label, **{"color": "0.4", "ls": ":", "lw": 1, **style})
    for t, label, style in p.vlines:
        ax.axvline(t, label=label, **{"color": "0.5", "ls": "--", "lw": 0.8, **style})
    ax.set_ylabel(p.ylabel)
    if p.yticks is not None:
        ax.set_yticks(p.yticks)
    if p.yticklabels is not None:
        ax.set_yticklabels(p.yticklabels)
    if p.ylim is not None:
        ax.set_ylim(*p.ylim)
    for t, s in p.marks:
        ax.annotate(s, (t, 1), xycoords=("data", "axes fraction"), xytext=(2, -2), textcoords="offset points",
                    ha="left", va="top", fontsize=7, color="0.35")
    if p.text is not None:
        x, y, s = p.text
        ax.text(x, y, s, transform=ax.transAxes, ha="right" if x > 0.5 else "left", fontsize=8)


def render(fig_spec, runs, dst):
    n = len(fig_spec.panels)
    fig, axes = plt.subplots(n, 1, figsize=fig_spec.figsize, sharex=True, squeeze=False,
                             gridspec_kw={"height_ratios": fig_spec.heights} if fig_spec.heights else None)
    axes = [a[0] for a in axes]
    for ax, p in zip(axes, fig_spec.panels):
        draw_panel(ax, runs, p)
        handles, labels = ax.get_legend_handles_labels()
        if p.right is not None:
            ax2 = ax.twinx()  # give its series a colour: its colour cycle starts again at C0
            draw_panel(ax2, runs, p.right)
            h2, l2 = ax2.get_legend_handles_labels()
            handles, labels = handles + h2, labels + l2
        if p.legend and handles:
            ax.legend(handles, labels, loc=p.legend, fontsize=fig_spec.legend_fontsize, ncol=p.ncol)
    axes[-1].set_xlabel(fig_spec.xlabel)
    fig.suptitle(fig_spec.title)
    fig.tight_layout()
    fig.savefig(dst, dpi=fig_spec.dpi)
    plt.close(fig)
    print(f"wrote {dst}")


# ------------------------------------------------------------------ models


def amt4(runs):
    return Figure(
        "blocksim: seed 000 four-speed AMT, shifts 1-2-3 (models/amt4.toml)",
        [
            Panel("speed (rpm)", [
                Series("engine.speed", "engine $\\omega_e$", RPM),
                Series("input_speed.w", "clutch $\\omega_c$", RPM, ls="--"),
            ]),
            Panel("torque (N m)", [
                Series("clutch.torque", "clutch torque $T_c$"),
                Series("clutch.capacity", "capacity $n\\mu R F_N$", ls=":"),
                Series("engine.torque", "engine torque $T_e$", alpha=0.7),
            ]),
            Panel("pressure (bar abs)", [
                Series("actuation/actuator.p", "chamber $p_p$", BAR),
                Series("actuation/logic.p_ref", "reference", BAR, ls="--"),
                Series("actuation/pid.out", "supply command $p_s$", BAR, alpha=0.5),
            ]),
            Panel("phase / gear", [
                Series("phases.phase", "controller phase", step=True),
                Series("gear_command.out", "gear command", step=True, ls="--"),
            ], legend="upper left", yticks=[0, 1, 2, 3, 4],
                text=(0.99, 0.05, "phase 1 opening, 2 synchronising, 3 closing, 4 engaged")),
        ],
        figsize=(9, 9), dpi=110, legend_fontsize=None,
    )


def amt4_us06(runs):
    return Figure(
        "blocksim: seed 000 AMT on the US06 cycle (models/amt4_us06.toml)",
        [
            Panel("speed (mph)", [
                Series("cycle.speed_mph", "US06 target", MPH, color="0.3", ls="--"),
                Series("vehicle.speed", "vehicle", MPH, color="C0"),
            ], legend="upper left"),
            Panel("gear", [Series("gear_command.out", "gear command", step=True, color="C1")],
                  legend="upper left", yticks=[0, 1, 2, 3, 4]),
            Panel("engine speed (rpm)", [Series("engine.speed", "engine", RPM, color="C2")], legend="upper left"),
        ],
    )


TRUCK_GEARS = ["1R", "2R", "3R", "4R", "5R", "6R", "7R", "7N"]


def truck14(runs):
    d = runs[0]
    # The gear changes: clutch opening and fork travel (phases 1 and 2), shaded in every panel.
    shifts = intervals(d, "phases.phase", lambda p: 0.5 < p < 2.5)
    spans = [(t0, t1, "gear change (clutch open, forks moving)" if k == 0 else None, {})
             for k, (t0, t1) in enumerate(shifts)]
    quiet = [(t0, t1, None, st) for t0, t1, _, st in spans]
    return Figure(
        "blocksim: seed 004 14-speed truck box, 30 s upshift sequence 1R..7N (models/truck14.toml)",
        [
            Panel("speed (rpm)", [
                Series("engine.speed", "engine", RPM),
                Series("input_shaft.w", "clutch disc / input shaft", RPM, ls="--"),
                Series("output_shaft.w", "output shaft", RPM),
            ], legend="lower right", spans=spans, hlines=[(1950, "upshift at 1950 rpm", {})]),
            Panel("torque (N m)", [
                Series("engine.torque", "engine", alpha=0.8),
                Series("clutch.torque", "clutch", ls="--"),
            ], legend="upper right", ncol=2, spans=quiet),
            Panel("gear", [Series("logic.gear", "gear", step=True, color="C3")], legend=None, spans=quiet,
                  yticks=range(1, 9), yticklabels=TRUCK_GEARS, ylim=(0.5, 8.5)),
            Panel("sleeve position (mm)", [
                Series("u12/sync.position", "1st | 2nd", MM),
                Series("u34/sync.position", "3rd | 4th", MM),
                Series("u5r/sync.position", "5th | reverse", MM),
                Series("range/sync.position", "range low | high", MM, ls="--"),
                Series("red/sync.position", "reduction | normal", MM, ls=":", lw=2),
            ], legend="upper right", ncol=3, spans=quiet, yticks=[-10, 0, 10],
                yticklabels=["left -10", "0", "right +10"], ylim=(-13, 23)),
        ],
        figsize=(9, 8.5), heights=[3, 2.2, 1.6, 2.6],
    )


def truck14_dyno(runs):
    d = runs[0]
    i_total = 8451 / (2104 * 0.922)  # 3rd reduction, from the model's i_red definition
    return Figure(
        "blocksim: seed 004 dynamometer check, 3rd reduction at 1100 rpm (models/truck14_dyno.toml)",
        [
            Panel("output torque (N m)", [
                Series("dyno.load_torque", "dynamometer (output) torque"),
            ], legend="lower right",
                hlines=[(8451, "seed: $M_{out} = M_e\\, i\\, \\eta_g$ = 8451 N m", {"color": "k", "ls": "--"})],
                text=(0.99, 0.45, f"mean over 2-3 s: {mean_over(d, 'dyno.load_torque', 2, 3):.1f} N m (engine "
                                  f"{mean_over(d, 'engine.torque', 2, 3):.1f} N m at "
                                  f"{mean_over(d, 'engine.speed', 2, 3) * RPM:.1f} rpm)")),
            Panel("torque (N m)", [
                Series("engine.torque", "engine"),
                Series("clutch.torque", "clutch", ls="--"),
            ], right=Panel("throttle", [Series("throttle.out", "throttle", color="0.6", lw=0.8)], ylim=(-0.05, 1.2)),
                legend="lower right", hlines=[(2104, "2104 N m (engine maximum)", {"color": "k", "ls": "--"})]),
            Panel("engine speed (rpm)", [Series("engine.speed", "engine", RPM)],
                  right=Panel("output speed (rpm)", [Series("output_shaft.w", f"output shaft (right axis, x {i_total:.3f} = engine)",
                                                            RPM, ls="--", color="C3")]),
                  legend="upper right", hlines=[(1100, "set point 1100 rpm", {"color": "k", "ls": "--"})]),
        ],
    )


DCT_PHASES = [(0.5, "launch"), (5.0, "upshift"), (8.0, "engine braking"), (10.0, "downshift")]


def dct_self_energizing(runs):
    se_ne = 1 in runs  # CSV2: the non-energizing reference run (--set energizing=0)
    vlines = [(t, None, {"color": "0.7", "lw": 0.7}) for t, _ in DCT_PHASES]

    def total(i, run):
        return f"{column(runs[run], f'energy{i}.out')[-1]:.0f} J"

    energy = [
        Series("energy1.out", f"actuator 1, self-energizing ({total(1, 0)})", color="C0"),
        Series("energy2.out", f"actuator 2, self-energizing ({total(2, 0)})", color="C1"),
    ]
    if se_ne:
        energy += [
            Series("energy1.out", f"actuator 1, non-energizing ({total(1, 1)})", run=1, color="C0", ls="--"),
            Series("energy2.out", f"actuator 2, non-energizing ({total(2, 1)})", run=1, color="C1", ls="--"),
        ]
    return Figure(
        "blocksim: seed 003 DCT with self-energizing clutch actuators (models/dct_self_energizing.toml)",
        [
            Panel("speed (rpm)", [
                Series("engine.speed", "engine (clutch drum)", RPM, color="k", lw=1),
                Series("input1.w", "input shaft 1 (1st)", RPM, color="C0"),
                Series("input2.w", "input shaft 2 (2nd)", RPM, color="C1"),
            ], legend="lower right", vlines=vlines, marks=DCT_PHASES, ylim=(-100, 2900)),
            Panel("clutch torque (N m)", [
                Series("clutch1.torque", "clutch 1", color="C0"),
                Series("clutch2.torque", "clutch 2", color="C1"),
            ], legend="lower left", vlines=vlines),
            Panel("motor angle (rad)", [
                Series("motor1.angle", "actuator 1", color="C0"),
                Series("ref1.out", "reference 1", color="C0", ls=":", lw=1.5),
                Series("motor2.angle", "actuator 2", color="C1"),
                Series("ref2.out", "reference 2", color="C1", ls=":", lw=1.5),
            ], legend="upper left", ncol=2, vlines=vlines, ylim=(6.5, 21.5)),
            Panel("motor energy $\\int u_m i_m\\,dt$ (J)", energy, legend="upper left", ncol=2 if se_ne else 1,
                  vlines=vlines),
        ],
        figsize=(9, 8.5),
    )


def dct_hydraulic(runs):
    d = runs[0]
    t_s, t_tq = 0.5, 0.2  # the model's torque phase (t_s, t_tq)
    t_lock = first_time(d, "clutch2.mode", lambda m: m == 2, after=t_s)
    spans = [(t_s, t_s + t_tq, "torque phase", {"color": "#dde8f5"})]
    if t_lock is not None:
        spans.append((t_s + t_tq, t_lock, "inertia phase", {"color": "#f8e3cf"}))
    spans_nolabel = [(a, b, None, s) for a, b, _, s in spans]
    # The torque hole as tests/evals/dct.rs measures it: mean output torque over the 0.1 s
    # before the torque phase against its minimum from the torque phase to lock-up.
    hole = None
    if t_lock is not None:
        before = mean_over(d, "driveshaft.torque", t_s - 0.1, t_s)
        low = min(x for t, x in zip(column(d, "time"), column(d, "driveshaft.torque")) if t_s <= t <= t_lock)
        hole = (0.99, 0.06, f"torque hole: {before:.0f} N m before the shift, minimum {low:.0f} N m "
                            f"({100 * low / before:.0f} %); clutch 2 locks at {t_lock:.3f} s")
    return Figure(
        "blocksim: seed 002 hydraulic DCT, power-on upshift 1 -> 2 (models/dct_hydraulic.toml)",
        [
            Panel("pressure (bar gauge)", [
                Series("cl1/chamber.p", "clutch 1 chamber", BAR, -1.0, color="C0"),
                Series("p_cmd1.out", "clutch 1 command", BAR, color="C0", ls=":"),
                Series("cl2/chamber.p", "clutch 2 chamber", BAR, -1.0, color="C1"),
                Series("p_cmd2.out", "clutch 2 command", BAR, color="C1", ls=":"),
            ], legend="upper right", ncol=3, spans=spans, ylim=(-0.8, 21)),
            Panel("torque (N m)", [
                Series("clutch1.torque", "clutch 1", color="C0"),
                Series("clutch2.torque", "clutch 2", color="C1"),
                Series("engine_torque.out", "engine", color="k", lw=1),
            ], legend="upper left", ncol=3, spans=spans_nolabel),
            Panel("output torque (N m)", [
                Series("driveshaft.torque", "driveshaft (output) torque", color="C2"),
            ], legend="upper left", spans=spans_nolabel, text=hole),
            Panel("speed (rpm)", [
                Series("engine.w", "engine (clutch drum)", RPM, color="k", lw=1),
                Series("input1.w", "input shaft 1", RPM, color="C0", ls="--"),
                Series("input2.w", "input shaft 2", RPM, color="C1", ls="--"),
            ], legend="upper left", ncol=3, spans=spans_nolabel),
        ],
        figsize=(9, 8.5),
    )


def clutch_lockup(runs):
    d = runs[0]
    lock, unlock = transitions(d, "clutch.mode", 2)
    opened, _ = transitions(d, "clutch.mode", 0)
    vlines = [(t, f"lock-up {t:.3f} s", {"color": "C2"}) for t in lock]
    vlines += [(t, f"breakaway {t:.3f} s", {"color": "C3"}) for t in unlock]
    vlines += [(t, f"open {t:.3f} s", {"color": "0.5", "ls": ":"}) for t in opened]
    return Figure(
        "blocksim: two inertias and a dry clutch (models/validation/clutch_lockup.toml)",
        [
            Panel("speed (rad/s)", [
                Series("engine.w", "inertia 1 ($J_1$ = 0.2, +50 N m)"),
                Series("load.w", "inertia 2 ($J_2$ = 1.5, -20 N m)", ls="--"),
            ], legend="upper center", vlines=vlines),
            Panel("torque (N m)", [
                Series("clutch.torque", "clutch torque"),
                Series("clutch.capacity", "static capacity $n \\mu_s R F$", ls=":"),
            ], legend="upper right", vlines=[(t, None, s) for t, _, s in vlines],
                text=(0.99, 0.2, "normal force F = 2000 N, from 0.6 s ramped\n"
                                 "down at 5000 N/s; slipping torque $n \\mu_k R F$,\n"
                                 "locked: the torque the two inertias need")),
        ],
        figsize=(9, 6),
    )


def interp(d, signal, t):
    """Linear interpolation of `signal` at t (the last of repeated event rows counts)."""
    ts, xs = column(d, "time"), column(d, signal)
    k = bisect.bisect_right(ts, t)
    if k <= 0:
        return xs[0]
    if k >= len(ts):
        return xs[-1]
    t0, t1 = ts[k - 1], ts[k]
    return xs[k - 1] if t1 == t0 else xs[k - 1] + (xs[k] - xs[k - 1]) * (t - t0) / (t1 - t0)


def coupled_clutches(runs):
    d = runs[0]
    events = []
    for i in (1, 2, 3):
        lock, unlock = transitions(d, f"clutch{i}.mode", 2)
        opened = [t for t in transitions(d, f"clutch{i}.mode", 0)[0] if t > 0]
        events += lock + unlock + opened
    vlines = [(t, "lock-up, breakaway and opening events" if k == 0 else None, {"color": "0.7", "lw": 0.7})
              for k, t in enumerate(sorted(events))]
    quiet = [(t, None, st) for t, _, st in vlines]
    speeds = [Series(f"J{i}.w", f"J{i}", color=f"C{i - 1}") for i in (1, 2, 3, 4)]
    if "ref" in runs:
        ref = runs["ref"]
        err = max(abs(interp(d, f"J{i}.w", t) - x) for i in (1, 2, 3, 4)
                  for t, x in zip(column(ref, "time"), column(ref, f"J{i}.w")))
        speeds += [Series(f"J{i}.w", f"FMI cross-check reference (max difference {err:.1e} rad/s)" if i == 1 else None,
                          run="ref", color=f"C{i - 1}", ls="none", marker="o", mfc="none", ms=5) for i in (1, 2, 3, 4)]
    return Figure(
        "blocksim: Modelica CoupledClutches (models/validation/coupled_clutches.toml)",
        [
            Panel("speed (rad/s)", speeds, legend="upper right", ncol=2, vlines=vlines),
            Panel("clutch torque (N m)", [Series(f"clutch{i}.torque", f"clutch {i}", color=f"C{i + 3}") for i in (1, 2, 3)],
                  legend="lower left", ncol=3, vlines=quiet),
        ],
        figsize=(9, 6.5),
    )


def at6(runs):
    d = runs[0]
    shifts = [(2.0, "1-2"), (4.0, "2-3"), (6.0, "3-4")]
    spans = [(t, t + 0.3, "shift" if k == 0 else None, {}) for k, (t, _) in enumerate(shifts)]
    lock_up = transitions(d, "lock_up.mode", 2)[0]
    vlines = [(t, f"lock-up {t:.2f} s", {"color": "C6"}) for t in lock_up]
    quiet = [(t0, t1, None, st) for t0, t1, _, st in spans]
    elements = [("clutch_A", "A"), ("clutch_B", "B"), ("clutch_C", "C"), ("brake_D", "D"), ("brake_E", "E")]
    return Figure(
        "blocksim: six-speed planetary automatic, launch and upshifts 1-2-3-4 (models/at6.toml)",
        [
            Panel("speed (rad/s)", [
                Series("engine.w", "engine (impeller)"),
                Series("turbine.w", "turbine (gearbox input)", ls="--"),
                Series("output.w", "gearbox output"),
            ], legend="upper left", spans=spans, vlines=vlines, marks=[(t, s) for t, s in shifts]),
            Panel("element torque (N m)", [Series(f"{e}.torque", name) for e, name in elements]
                  + [Series("lock_up.torque", "lock-up", ls=":")], legend="upper right", ncol=3, spans=quiet),
            Panel("piston pressure (bar)", [Series(f"shift_pressures.{name}", name, scale=1e-5) for _, name in elements],
                  legend="upper right", ncol=5, spans=quiet),
            Panel("pack temperature rise (K)", [Series(f"pack_{name}.T", name, offset=-293.15)
                                                for _, name in elements], legend="upper left", ncol=5, spans=quiet),
        ],
        figsize=(9, 9),
    )


# Model name -> (function of the runs giving its Figure, how many CSVs it takes at most,
# further data sets: run name -> repository-relative CSV).
MODELS = {
    "amt4": (amt4, 1, {}),
    "amt4_us06": (amt4_us06, 1, {}),
    "truck14": (truck14, 1, {}),
    "truck14_dyno": (truck14_dyno, 1, {}),
    "dct_self_energizing": (dct_self_energizing, 2, {}),  # CSV2: the run with --set energizing=0
    "dct_hydraulic": (dct_hydraulic, 1, {}),
    "clutch_lockup": (clutch_lockup, 1, {}),
    "coupled_clutches": (coupled_clutches, 1, {"ref": "tests/data/coupled_clutches_reference.csv"}),
    "at6": (at6, 1, {}),
}


def main(argv):
    if len(argv) == 1 and argv[0] == "--list":
        print("\n".join(MODELS))
        return
    if len(argv) < 3 or argv[0] in ("-h", "--help"):
        sys.exit(__doc__)
    name = os.path.splitext(os.path.basename(argv[0]))[0]
    if name not in MODELS:
        sys.exit(f"plot_model: no plot for model `{name}`; known: {', '.join(MODELS)}")
    build, most, extra = MODELS[name]
    csvs, dst = argv[1:-1], argv[-1]
    if not 1 <= len(csvs) <= most:
        sys.exit(f"plot_model: {name} takes {'1 or 2 CSV files' if most > 1 else '1 CSV file'}, got {len(csvs)}")
    if not dst.endswith(".png"):
        sys.exit(f"plot_model: the last argument is the output .png, got `{dst}`")
    runs = {i: read(p) for i, p in enumerate(csvs)}
    runs.update({key: read(os.path.join(REPO, rel)) for key, rel in extra.items()})
    render(build(runs), runs, dst)


if __name__ == "__main__":
    main(sys.argv[1:])
