"""Initial conditions for the toy star, in the format of the course's mk_ini.py:
N particles uniform in a ball of radius R, each of mass M/N, at rest, written as
``random_distribution.dat`` (7 columns x y z vx vy vz m, numpy's %.18e).

    toystar mkini                         # N = 1000, R = 0.75, M = 2, seed 42
    toystar mkini -N 100 --seed 7 --plot -o debug.dat
    toystar mkini --distribution lattice -o equilibrium.dat   # already on rho(r)
    toystar mkini --distribution profile --stretch 1.15       # the breathing mode

(``python mk_ini.py`` with the same options, in a clone of the repository.)

``--distribution profile`` draws the particles at random from the analytic profile
rho ~ (1 - r^2/R^2)^n instead; ``lattice`` places them on a stretch-mapped fcc
lattice on it (toystar/physics/sampling.py), as ``[initial] distribution`` does.
``--stretch`` multiplies every position.

The file's first line, a comment the course's readers and numpy's loadtxt skip,
records what made it (N, seed, R, M, distribution, stretch); a run whose scene asks
for other particles stops instead of running with this file. The particles are
drawn as a run draws them for a missing [initial] file (simulation.initial), so
``toystar mkini -N 500`` writes the file that ``[initial] N = 500`` would.

Unlike the course script the seed is fixed by default, so runs are reproducible, and
``toystar mkini`` replaces an existing file (the particles, the --plot figure) only with
``--overwrite``; ``python mk_ini.py`` replaces it, as the course's script does.
"""

import argparse
import sys

from toystar.errors import ConfigError, ToystarError
from toystar.io.output_names import check_file_to_write
from toystar.physics.polytrope import linear_gravity_constant
from toystar.simulation.initial import write_star_particles
from toystar.simulation.scene import parse_scene

EXAMPLE = "example:\n  toystar mkini -N 1000 --seed 42 --plot"


def add_arguments(p, overwrite_option=False):
    """The options of ``toystar mkini`` and ``mk_ini.py`` (which has no --overwrite: it
    replaces its files, as the course's script does)."""
    p.add_argument("-N", type=int, default=1000, help="number of particles (100 for debugging, "
                   "1000 for the production run; default 1000)")
    p.add_argument("-R", type=float, default=0.75, help="radius of the ball (default 0.75)")
    p.add_argument("-M", type=float, default=2.0, help="total mass (default 2.0)")
    p.add_argument("-n", type=float, default=1.0, help="polytropic index, for lambda (default 1.0)")
    p.add_argument("-K", type=float, default=0.1, help="polytropic constant, for lambda; use the "
                   "same in the simulation (default 0.1)")
    p.add_argument("--seed", type=int, default=42, help="random seed (default 42)")
    p.add_argument("--distribution", choices=("ball", "profile", "lattice"), default="ball",
                   help="ball: uniform (the course's script, default); profile: a random sample of "
                   "the analytic rho(r); lattice: a stretch-mapped fcc lattice on it (deterministic)")
    p.add_argument("--stretch", type=float, default=1.0, help="factor on every position (default 1)")
    p.add_argument("-o", "--output", default="random_distribution.dat", help="output file "
                   "(default random_distribution.dat)")
    p.add_argument("--plot", nargs="?", const="random_distribution.png", metavar="PNG",
                   help="also save the x-y, x-z, y-z projections (default file random_distribution.png)")
    if overwrite_option:
        p.add_argument("--overwrite", action="store_true", help="replace the -o file (and the --plot figure) "
                       "where it exists; without it an existing file is refused (mk_ini.py replaces it)")
    return p


def make_initial_file(args):
    """Write the particle file of the options `args` (and its projections with --plot);
    return the lines to print. A value out of range is a one-line ConfigError."""
    for name in ("N", "R", "M", "n", "K", "stretch"):
        if getattr(args, name) <= 0:
            dash = "--" if len(name) > 1 else "-"
            raise ConfigError(f"{dash}{name} must be > 0, got {getattr(args, name)}")
    if args.seed < 0:
        raise ConfigError(f"--seed must be >= 0, got {args.seed}")
    overwrite = getattr(args, "overwrite", True)  # (mk_ini.py's: the course's script replaces its file)
    check_file_to_write(args.output, "-o", overwrite=overwrite)
    if args.plot:
        check_file_to_write(args.plot, "--plot", inputs=(args.output,), overwrite=overwrite)
    # the toy star under linear gravity: the scene a run would draw the same file from
    scene = parse_scene({"star": {"R": args.R, "M": args.M, "n": args.n, "K": args.K},
                         "initial": {"N": args.N, "seed": args.seed, "distribution": args.distribution,
                                     "stretch": args.stretch},
                         "effects": {"linear_gravity": {}}}, "toystar mkini")
    try:
        x = write_star_particles(args.output, scene)[0]
    except OSError as exc:
        raise ConfigError(f"{args.output}: cannot write ({exc.strerror})") from None
    lines = [f"wrote {args.N} particles to {args.output} ({args.distribution}, R = {args.R}, M = {args.M}, "
             f"seed {args.seed}{f', stretch {args.stretch:g}' if args.stretch != 1.0 else ''})",
             f"lambda = {linear_gravity_constant(args.M, args.R, args.K, args.n):.14f}"]
    if args.plot:
        plot_projections(args.plot, x)
        lines.append(f"saved projections to {args.plot}")
    return lines


def main(argv=None, prog="mk_ini.py"):
    """mk_ini.py's command line: errors as ``mk_ini.py: error: ...``, exit 2."""
    p = add_arguments(argparse.ArgumentParser(prog=prog, description=__doc__.split("\n\n")[0],
                                              formatter_class=argparse.RawDescriptionHelpFormatter,
                                              epilog=EXAMPLE.replace("toystar mkini", f"python {prog}")))
    args = p.parse_args(argv)
    try:
        lines = make_initial_file(args)
    except ToystarError as exc:
        print(f"{prog}: error: {exc}", file=sys.stderr)
        return 2
    print("\n".join(lines))
    return 0


def plot_projections(path, x):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, axes = plt.subplots(1, 3, figsize=(12, 4), dpi=100)
    for ax, (a, b, la, lb) in zip(axes, ((0, 1, "x", "y"), (0, 2, "x", "z"), (1, 2, "y", "z"))):
        ax.scatter(x[:, a], x[:, b], s=2)
        ax.set_xlim(-1, 1)
        ax.set_ylim(-1, 1)
        ax.set_aspect("equal")
        ax.set_xlabel(la)
        ax.set_ylabel(lb)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
