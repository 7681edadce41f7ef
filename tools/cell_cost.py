#!/usr/bin/env python3
"""What several cells cost (issue #13): study A's channel with 0, 1, 2, 4 and 8
cells in a train (evenly over the period), a short run by each method, the
loop's wall time per step against the run without cells. Eight of study A's
upright cells do not fit beside its throat, so by default the channel is
study A's without the stenosis (45 um long, 9.8 um high, everything else
study A's); --channel stenosis keeps the throat (up to 4 cells).

    tools/cell_cost.py RBCFLOW OUTDIR [--end 0.02ms] [--counts 0,1,2,4,8] [--methods sph,ib]
                       [--channel straight|stenosis] [--repeat 1] [--perf [--by-function N]] [--set KEY=VALUE ...]

The cells' own cost is (time per step with n cells − without) / (with n
cells), and beyond the first cell (with n − with one) / (with n): the membrane forces, the coupling (SPH: node particles, membrane
repulsion, r-RESPA substeps; IB: spreading, interpolation, Jacobian, the
rank-one terms) and the contact between cells. Prints a table (markdown).

Wall times on a shared or virtual machine scatter by 10-20 % from run to run,
more than a few cells cost; --perf (needs `perf`, Debian's linux-perf)
records each SPH run's time loop (from its setup time on, as the loop times
above count) with its call stacks and splits its samples within the run,
which no such scatter touches: the cells' own code (membrane forces and
substeps, the membrane-fluid repulsion, the contact, the markers' constraint
and preconditioner, the cells' checks and bookkeeping, and whatever library
code they call) against the fluid's passes. Code the compiler inlined into a
fluid function (the membrane blocks' assembly into the velocity system) is
counted as the fluid's. --by-function N then lists, for each SPH run with
cells, the N cell functions its cells' samples were charged to (a sample to
the innermost cell function of its stack), as shares of all its samples."""

import argparse
import collections
import json
import os
import re
import shutil
import subprocess
import sys

# Functions of the SPH program by what they serve. A sample is the cells' when
# the innermost frame of its call stack that names one of these is the cells'
# (CELL_SYMBOLS), so that what the cells' code calls (Eigen's kernels,
# malloc) counts as theirs; the fluid's own work done inside a cell function
# (FLUID_SYMBOLS: each particle's 2 × 2 diagonal block, which the marker
# preconditioner applies and inverts for every particle, as the
# preconditioner without cells does) stays the fluid's.
CELL_SYMBOLS = [r"membrane_repulsion", r"CellCoupling", r"rbc::membrane::", r"atan2", r"update_owners",
                r"map_particles", r"add_contacts", r"nearest_cell_distances",
                # the immersed coupling (sph.membrane_coupling = "immersed"): the markers' constraint,
                # its Woodbury preconditioner and the banded membrane block
                r"ReducedMarkerSchur", r"BandedBlock", r"VelocitySystem::expand", r"VelocitySystem::gather",
                r"VelocitySystem::followed", r"gather_particles", r"scatter_add", r"constraint", r"BandLu",
                # the velocity operator's terms beyond the fluid's matrix: the membrane blocks' products (in
                # the straight channel the cells' alone: no sample without cells; with --channel stenosis
                # also the curved walls' terms)
                r"add_extra",
                # the cells' sparse factorisations (both couplings; the pressure uses LDLT, not these)
                r"SparseLU", r"MappedSuperNodal", r"sparselu_gemm"]
FLUID_SYMBOLS = [r"apply_pairs", r"scalar_diagonal_pairs", r"invert_pair"]
STARTUP_S = 0.1  # the process's start before its setup clock (loading, reading the case), s, with room


OPERATOR = re.compile(r"operator(<<=|>>=|<=>|<<|>>|<=|>=|->|\(\)|<|>)")
OPERATOR_WORDS = {"<": "lt", ">": "gt", "=": "eq", "-": "minus", "(": "call", ")": ""}


def bare_name(sym):
    """A symbol without its template arguments and parameter lists: a solver
    templated on the cells' preconditioner (bicgstab<..., ReducedMarkerSchur>)
    is the fluid's iteration, not the cells' code."""
    # An operator's name holds the brackets the scan below takes for template
    # arguments or parameters: kept whole, it is neither.
    sym = OPERATOR.sub(lambda m: "operator" + "".join(OPERATOR_WORDS[c] for c in m.group(1)), sym)
    out, depth = [], 0
    for ch in sym:
        if ch in "<(":
            depth += 1
        elif ch in ">)":
            depth = max(0, depth - 1)
        elif depth == 0:
            out.append(ch)
    return "".join(out)


def names_one_of(sym, patterns):
    """Whether a function perf names (its bare name) matches one of the patterns."""
    name = bare_name(sym)
    return any(re.search(p, name) for p in patterns)


def is_cells_code(sym):
    """Whether a function perf names is the cells' own code (CELL_SYMBOLS)."""
    return names_one_of(sym, CELL_SYMBOLS)


def innermost_cells_function(stack):
    """The cells' function a sample is charged to: the bare name of the first
    cell function its call stack (innermost frame first) meets before any
    function of FLUID_SYMBOLS, or None (a fluid's sample)."""
    for sym in stack:
        if names_one_of(sym, FLUID_SYMBOLS):
            return None
        if is_cells_code(sym):
            return bare_name(sym)
    return None


def is_cells_sample(stack):
    """Whether a sample is the cells' (innermost_cells_function finds one)."""
    return innermost_cells_function(stack) is not None


FRAME = re.compile(r"\s+[0-9a-f]+ (.*?)(\+0x[0-9a-f]+)? \(")


def stacks(script_text):
    """Each sample's call stack, innermost frame first, from `perf script`'s text."""
    frames = None
    for line in script_text.splitlines() + [""]:
        if not line.strip():
            if frames is not None:
                yield frames
            frames = None
        elif not line[0].isspace():
            frames = []
        elif frames is not None:
            m = FRAME.match(line)
            frames.append(m.group(1) if m else "[unknown]")


PERF_RECORD = ["perf", "record", "-q", "--call-graph", "dwarf,32768", "-F", "1000"]


def split_samples(script_text):
    """(cells' own, all, the cells' samples counted by innermost cell function)
    of `perf script`'s text."""
    by_function = collections.Counter()
    total = 0
    for stack in stacks(script_text):
        total += 1
        name = innermost_cells_function(stack)
        if name is not None:
            by_function[name] += 1
    return sum(by_function.values()), total, by_function


def perf_shares(data):
    """Samples of a perf.data file recorded with call stacks: (cells' own, all,
    the cells' by function)."""
    out = subprocess.run(["perf", "script", "-i", data], capture_output=True, text=True, check=True).stdout
    return split_samples(out)


STRAIGHT = """[geometry]
shape = "straight"
length = "45 um"
height_inlet = "9.8 um"
height_outlet = "9.8 um"
l1 = "4.9 um"

"""


def run(rbcflow, method, count, end, out, channel, perf=False, sets=(), delay_ms=0):
    """Runs study A's channel with `count` cells; returns (loop seconds, steps, setup seconds).
    With perf, records after delay_ms (the process's start and the setup left out)."""
    case = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "cases", "stenosis_45um.toml")
    with open(case) as f:
        text = f.read()
    if channel == "straight":
        start = text.index("[geometry]")
        text = text[:start] + STRAIGHT + text[text.index("\n[", start + 1) + 1:]
    if count == 0:
        # The same channel without its cell: the case file less its [membrane] table.
        start = text.index("[membrane]")
        text = text[:start] + text[text.index("[", start + 1):]
    elif count > 1:
        for key in ('x0 = "4.9 um"         # centroid at t = 0\n', 'y0 = "0 um"\n'):
            text = text.replace(key, "")
        text += f'\n[cell_layout]\narrangement = "train"\ncount = {count}\nx0 = "3 um"\n'
    os.makedirs(out, exist_ok=True)
    case_file = os.path.join(out, "case.toml")
    with open(case_file, "w") as f:
        f.write(text)
    args = [rbcflow, "run", case_file, "--method", method, "--out", out, "--quiet", "--no-plots", "--force",
            "--set", f"time.end={end}", "--set", "output.shape_times=[0]", "--set", f"output.profile_time={end}",
            "--set", "output.fields=false", "--set", "sph.threads=1", "--set", "output.checkpoint_interval=0",
            "--set", f"time.sample_interval={end}"]
    for kv in sets:
        args += ["--set", kv]
    env = dict(os.environ, OMP_NUM_THREADS="1", OMPI_ALLOW_RUN_AS_ROOT="1", OMPI_ALLOW_RUN_AS_ROOT_CONFIRM="1")
    if perf:
        args = PERF_RECORD + ["-D", str(delay_ms), "-o", os.path.join(out, "perf.data")] + args
    subprocess.run(args, check=True, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL if perf else None)
    with open(os.path.join(out, "summary.json")) as f:
        j = json.load(f)
    return j["wall_time_s"] - j["setup_time_s"], j["steps"], j["setup_time_s"]


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("rbcflow")
    ap.add_argument("out")
    ap.add_argument("--end", default="0.02ms")
    ap.add_argument("--counts", default="0,1,2,4,8")
    ap.add_argument("--methods", default="sph,ib")
    ap.add_argument("--channel", choices=["straight", "stenosis"], default="straight")
    ap.add_argument("--repeat", type=int, default=1, help="runs of each point; the fastest counts (timing noise)")
    ap.add_argument("--perf", action="store_true", help="SPH: also the cells' own share of each run's samples")
    ap.add_argument("--by-function", type=int, default=0, metavar="N",
                    help="with --perf: after the table, each SPH run's N largest cell functions "
                         "(the innermost cell function of a sample's stack) as shares of its samples")
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                    help="a case key for every run (repeatable), e.g. sph.membrane_coupling=immersed")
    a = ap.parse_args()
    if a.by_function > 0 and not a.perf:
        ap.error("--by-function splits the samples --perf records: give --perf too")
    if a.perf and shutil.which("perf") is None:
        sys.exit("--perf needs perf (apt-get install linux-perf)")
    counts = [int(c) for c in a.counts.split(",")]
    own = " cells' own code (perf) |" if a.perf else ""
    print("| method | cells | steps | loop (s) | per step (ms) | share beyond no cell | share beyond one cell |" + own)
    print("|---|---|---|---|---|---|---|" + ("---|" if a.perf else ""))
    splits = []  # (number of cells, samples, the cells' samples by function) of each SPH run with cells
    for method in a.methods.split(","):
        base = one = None
        for n in counts:
            folder = os.path.join(a.out, f"{method}_{n}")
            runs = [run(a.rbcflow, method, n, a.end, folder, a.channel, sets=a.set) for _ in range(a.repeat)]
            loop, steps, setup = min(runs)
            col = ""
            if a.perf:
                col = " — |"
                if method == "sph":
                    # Recording starts once the time loop has: the loop is what the
                    # table's times measure (the setup, the rest shapes' relaxation
                    # among it, runs once per run, not per step).
                    delay = int(1000 * (setup + STARTUP_S))
                    run(a.rbcflow, method, n, a.end, folder, a.channel, perf=True, sets=a.set, delay_ms=delay)
                    cells, total, by_function = perf_shares(os.path.join(folder, "perf.data"))
                    col = f" {100 * cells / max(1, total):.1f} % of {total} |"
                    if n > 0:
                        splits.append((n, total, by_function))
            per = loop / steps
            if n == 0:
                base = per
            if n == 1:
                one = per
            share = "—" if base is None or n == 0 else f"{100 * (per - base) / per:.1f} %"
            beyond = "—" if one is None or n <= 1 else f"{100 * (per - one) / per:.1f} %"
            print(f"| {method} | {n} | {steps} | {loop:.2f} | {1e3 * per:.3f} | {share} | {beyond} |" + col, flush=True)
    if a.by_function > 0:
        for n, total, by_function in splits:
            print(f"\nsph, {n} cells: the cells' own code by function ({total} samples)\n")
            print("| function | share of the samples | samples |")
            print("|---|---|---|")
            for name, count in by_function.most_common(a.by_function):
                print(f"| `{name}` | {100 * count / max(1, total):.2f} % | {count} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
