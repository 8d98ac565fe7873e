"""The command line: ``toystar run``, ``toystar scenes``, ``toystar bench`` ...

Errors in the user's input are printed as one line (``toystar: error: ...``) with
exit code 2; no traceback.
"""

import argparse
import logging
import sys

from toystar import __version__
from toystar.errors import ToystarError

log = logging.getLogger("toystar")

EXAMPLES = {
    "run": "examples:\n  toystar run params.toml\n  toystar run harmonic -o out-harmonic\n"
           "  toystar run --resume output",
    "scenes": "example:\n  toystar scenes",
    "bench": "examples:\n  toystar bench                  # every figure (a few minutes)\n"
             "  toystar bench --quick          # a smoke test in seconds\n"
             "  toystar bench --long --plot docs/performance_scaling.png",
}


def _print_summary(summary, outdir):
    lines = [f"scene {summary['scene']}: N = {summary['N']}, {summary['steps']} steps to "
             f"t = {summary['t']:g} with {summary['integrator']} (dt = {summary['dt']})",
             f"  effects: {', '.join(summary['effects']) or 'none'}",
             f"  wall time (time loop): {summary['compute_seconds']:.3f} s"]
    if summary.get("lambda") is not None:
        lines.append(f"  lambda = {summary['lambda']:.14g}")
    if "density_rms_error" in summary:
        lines.append(f"  interior density error (r < {summary['density_error_radius']:g}): "
                     f"rms {100 * summary['density_rms_error']:.2f} %, "
                     f"max {100 * summary['density_max_error']:.2f} % of the analytic central density")
    e = summary["energy"]
    lines.append(f"  energy: total {e['total']:.6g} (kinetic {e['kinetic']:.4g}, internal "
                 f"{e['internal']:.4g}, potential {e['potential']:.4g})")
    lines.append(f"  outputs in {outdir}/")
    print("\n".join(lines))


def cmd_run(args):
    from toystar.driver import resume_run, run_scene
    if args.resume:
        result = resume_run(args.resume)
    else:
        result = run_scene(args.scene, outdir=args.output)
    if not args.quiet:
        _print_summary(result.summary, result.outdir)
    return 0


def cmd_scenes(args):
    from toystar.config import builtin_scenes, load_scene
    for name, path in builtin_scenes().items():
        scene = load_scene(path)
        print(f"{name:18s} {scene.description}")
    return 0


def cmd_bench(args):
    from toystar.bench import run_bench
    return run_bench(args)


def build_parser():
    parser = argparse.ArgumentParser(
        prog="toystar", description="SPH simulation of a polytropic toy star.",
        formatter_class=argparse.RawDescriptionHelpFormatter,
        epilog="example:\n  toystar run params.toml      # the exercise sheet's production run")
    parser.add_argument("--version", action="version", version=f"toystar {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")

    def add(name, help_text, func):
        p = sub.add_parser(name, help=help_text, description=help_text, epilog=EXAMPLES.get(name),
                           formatter_class=argparse.RawDescriptionHelpFormatter)
        p.add_argument("-q", "--quiet", action="store_true", help="print only warnings and errors")
        p.add_argument("-v", "--verbose", action="store_true", help="debug logging")
        p.set_defaults(func=func)
        return p

    p = add("run", "run a scene: a scene file such as params.toml, or a built-in scene's name", cmd_run)
    p.add_argument("scene", nargs="?", default="params.toml",
                   help="scene file or built-in scene name (default: params.toml)")
    p.add_argument("-o", "--output", help="output folder (default: the scene's [output] dir)")
    p.add_argument("--resume", metavar="OUTDIR", help="continue the run in OUTDIR from its last snapshot")
    add("scenes", "list the built-in scenes", cmd_scenes)
    from toystar.bench import add_arguments as add_bench_arguments
    add_bench_arguments(add("bench", "measure speed: production run, O(N^2) reference, scaling to "
                                     "N = 1e6, whole-process time, memory", cmd_bench))
    return parser


def main(argv=None):
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.command is None:
        parser.print_help()
        return 2
    level = logging.DEBUG if args.verbose else logging.WARNING if args.quiet else logging.INFO
    logging.basicConfig(level=level, format="toystar: %(message)s", stream=sys.stderr)
    try:
        return args.func(args)
    except ToystarError as exc:
        print(f"toystar: error: {exc}", file=sys.stderr)
        return exc.exit_code


if __name__ == "__main__":
    sys.exit(main())
