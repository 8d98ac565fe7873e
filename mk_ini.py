#!/usr/bin/env python3
"""Initial conditions for the toy star, in the format of the course's mk_ini.py:
N particles uniform in a ball of radius R, each of mass M/N, at rest, written as
``random_distribution.dat`` (7 columns x y z vx vy vz m, numpy's %.18e, no header).

    python mk_ini.py                      # N = 1000, R = 0.75, M = 2, seed 42
    python mk_ini.py -N 100 --seed 7 --plot -o debug.dat
    python mk_ini.py --distribution lattice -o equilibrium.dat   # already on rho(r)
    python mk_ini.py --distribution profile --stretch 1.15       # the breathing mode

``--distribution profile`` draws the particles at random from the analytic profile
rho ~ (1 - r^2/R^2)^n instead; ``lattice`` places them on a stretch-mapped fcc
lattice on it (toystar/physics/sampling.py), as ``[initial] distribution`` does.
``--stretch`` multiplies every position.

Unlike the course script the seed is fixed by default, so runs are reproducible.
"""

import argparse
import sys

from toystar.io.particles import write_particles
from toystar.physics.polytrope import ToyStarProfile, linear_gravity_constant, sample_ball
from toystar.physics.sampling import lattice_profile, sample_profile


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                formatter_class=argparse.RawDescriptionHelpFormatter,
                                epilog="example:\n  python mk_ini.py -N 1000 --seed 42 --plot")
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
    args = p.parse_args(argv)
    for name in ("N", "R", "M", "n", "K", "stretch"):
        if getattr(args, name) <= 0:
            dash = "--" if len(name) > 1 else "-"
            print(f"mk_ini.py: error: {dash}{name} must be > 0, got {getattr(args, name)}", file=sys.stderr)
            return 2
    lam = linear_gravity_constant(args.M, args.R, args.K, args.n)
    if args.distribution == "ball":
        x, v, m = sample_ball(args.N, args.R, args.M, args.seed)
    else:
        profile = ToyStarProfile({"n": args.n, "K": args.K, "R": args.R, "M": args.M}, lam)
        x, v, m = (sample_profile(args.N, profile, args.M, args.seed) if args.distribution == "profile"
                   else lattice_profile(args.N, profile, args.M))
    x *= args.stretch
    try:
        write_particles(args.output, x, v, m)
    except OSError as exc:
        print(f"mk_ini.py: error: {args.output}: cannot write ({exc.strerror})", file=sys.stderr)
        return 2
    print(f"wrote {args.N} particles to {args.output} ({args.distribution}, R = {args.R}, M = {args.M}, "
          f"seed {args.seed}{f', stretch {args.stretch:g}' if args.stretch != 1.0 else ''})")
    print(f"lambda = {lam:.14f}")
    if args.plot:
        plot_projections(args.plot, x)
        print(f"saved projections to {args.plot}")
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


if __name__ == "__main__":
    sys.exit(main())
