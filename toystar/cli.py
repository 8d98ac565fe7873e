"""The command line: ``toystar run``, ``toystar scenes``, ``toystar bench`` ...

Errors in the user's input are printed as one line (``toystar: error: ...``) with
exit code 2; no traceback.
"""

import argparse
import atexit
import logging
import os
import sys
import threading

from toystar.analysis.report import density_error_line, energy_line, lambda_line
from toystar.errors import ToystarError
from toystar.version import __version__

log = logging.getLogger("toystar")

EXAMPLES = {
    "run": "examples:\n  toystar run params.toml\n  toystar run harmonic -o out-harmonic\n"
           "  toystar run --resume output\n  toystar run params.toml --overwrite   # replace the run in output/",
    "scenes": "example:\n  toystar scenes",
    "plot": "examples:\n  toystar plot output/snapshot_0005.hdf5     # writes "
            "output/snapshot_0005_radial_density.png\n"
            "  toystar plot output                        # redraws radial_density.png, diagnostics.png",
    "animate": "examples:\n  toystar animate output                     # output/animation.gif "
               "(and .mp4 with ffmpeg)\n  toystar animate output -o star.mp4 --fps 10",
    "bundle": "example:\n  toystar bundle output                      # output/toystar_submission.zip, "
              "ready to email",
    "study": "examples:\n  toystar study                 # the built-in study (docs/accuracy.md: how long it takes)\n"
             "  toystar study --quick -o quick\n  toystar study my-study.toml -j 2",
    "bench": "examples:\n  toystar bench                  # every figure (a few minutes)\n"
             "  toystar bench --quick          # a smoke test in seconds\n"
             "  toystar bench --long --plot docs/performance_scaling.png",
}


class _OneLineFormatter(logging.Formatter):
    """A log record as its first line, without the traceback or stack it may carry."""

    def format(self, record):
        record = logging.makeLogRecord({**record.__dict__, "exc_info": None, "exc_text": None,
                                        "stack_info": None})
        return super().format(record).splitlines()[0]


def _print_summary(summary, outdir):
    lines = [f"scene {summary['scene']}: N = {summary['N']}, {summary['steps']} steps to "
             f"t = {summary['t']:g} with {summary['integrator']} (dt = {summary['dt']}"
             + (f", mean step used {summary['dt_used']:.4g}" if summary.get("dt_used") is not None
                and summary["dt_used"] != summary["dt"] else "") + ")",
             f"  effects: {', '.join(summary['effects']) or 'none'}",
             f"  wall time (time loop): {summary['compute_seconds']:.3f} s"]
    if summary.get("time_split"):
        lines.append("    of which " + ", ".join(f"{what} {seconds:.3f} s"
                                               for what, seconds in summary["time_split"].items()))
    if "set_up_seconds" in summary and "final_outputs_seconds" in summary:
        after = summary["final_outputs_seconds"]
        lines.append(f"  before the loop {summary['set_up_seconds']:.3f} s (the initial state and its first force, "
                     f"which loads the compiled loops, or compiles them on a first run)")
        lines.append(f"  final outputs {sum(after.values()):.3f} s: "
                     + ", ".join(f"{what} {seconds:.3f} s" for what, seconds in after.items())
                     + (" (the first figure imports matplotlib)" if len(after) > 1 else ""))
    lines += [f"  {line}" for line in (lambda_line(summary), density_error_line(summary), energy_line(summary))
              if line is not None]
    lines.append(f"  outputs in {outdir}/")
    print("\n".join(lines))


def cmd_run(args):
    from toystar.simulation.driver import resume_run, run_scene
    from toystar.simulation.progress import ProgressBar
    progress = ProgressBar.for_terminal(quiet=args.quiet)
    if args.resume:
        given = [name for name, value in (("a scene", args.scene != "params.toml"), ("-o", args.output),
                                          ("--overwrite", args.overwrite)) if value]
        if given:  # a resume's scene, folder and files are the run's own
            raise ToystarError(f"--resume {args.resume} takes no {given[0]}: it continues the run in that folder "
                               f"with its own scene.toml")
        result = resume_run(args.resume, progress=progress)
    else:
        result = run_scene(args.scene, outdir=args.output, progress=progress, overwrite=args.overwrite)
    if not args.quiet:
        _print_summary(result.summary, result.outdir)
    return 0


def cmd_scenes(args):
    from toystar.simulation.scene import builtin_scenes, load_scene
    for name, path in builtin_scenes().items():
        scene = load_scene(path)
        print(f"{name:18s} {scene.description}")
    return 0


def cmd_plot(args):
    from pathlib import Path

    from toystar.figures.plots import snapshot_radial_plot
    from toystar.simulation.folder import redraw_run_figures
    target = Path(args.path)
    if target.is_dir():
        written = redraw_run_figures(target)
    else:
        out = args.output or target.with_name(f"{target.stem}_radial_density.png")
        written = [snapshot_radial_plot(target, out)]
    for path in written:
        if not args.quiet:
            print(f"wrote {path}")
    return 0


def cmd_animate(args):
    from toystar.tools.animation import animate
    for path in animate(args.outdir, [args.output] if args.output else None, fps=args.fps):
        if not args.quiet:
            print(f"wrote {path}")
    return 0


def cmd_bundle(args):
    from toystar.tools.bundle import make_bundle
    path, size = make_bundle(args.outdir, args.output, args.allow_changed_source)
    if not args.quiet:
        print(f"wrote {path} ({size / 1e6:.2f} MB): attach it to your email")
    return 0


def cmd_study(args):
    from toystar.tools.study import load_study, run_study
    result = run_study(load_study(args.study), outdir=args.output, quick=args.quick, jobs=args.jobs,
                       scheduler=args.scheduler, fresh=args.fresh)
    if not args.quiet:
        print(result.text, end="")
        print(f"tables, findings and figures in {result.outdir}/")
    return 0


def _positive_int(text, most=10_000):
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a whole number, got {text!r}") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be at least 1, got {value}")
    if value > most:  # (--fps 1e20 overflowed inside the movie writer)
        raise argparse.ArgumentTypeError(f"must be at most {most}, got {value}")
    return value
def cmd_bench(args):
    from toystar.tools.bench import run_bench
    return run_bench(args)


def build_parser():
    parser = argparse.ArgumentParser(
        prog="toystar", description="SPH simulation of a polytropic toy star.",
        formatter_class=argparse.RawDescriptionHelpFormatter,
        epilog="examples:\n  toystar run params.toml      # the exercise sheet's production run\n"
               "  toystar bundle output        # the zip to email\n"
               "  toystar COMMAND --help       # each command's options and an example")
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
    p.add_argument("--resume", metavar="OUTDIR", help="continue the run in OUTDIR from its last snapshot "
                   "(or complete its final outputs)")
    p.add_argument("--overwrite", action="store_true",
                   help="replace the run already in the output folder: its files (as its manifest.json lists "
                        "them) are removed first; other files stay")
    add("scenes", "list the built-in scenes", cmd_scenes)
    p = add("plot", "redraw the radial density plot from a snapshot, or a run's figures from its folder",
            cmd_plot)
    p.add_argument("path", metavar="SNAPSHOT|OUTDIR", help="an HDF5 snapshot, or a run's output folder")
    p.add_argument("-o", "--output", help="PNG to write for a snapshot (default: beside it, "
                   "NAME_radial_density.png)")
    p = add("animate", "movie of a run from its snapshots: GIF, and MP4 when ffmpeg is on PATH",
            cmd_animate)
    p.add_argument("outdir", metavar="OUTDIR", help="the run's output folder")
    p.add_argument("-o", "--output", help="movie file to write, .gif or .mp4 (default: "
                   "OUTDIR/animation.gif, and OUTDIR/animation.mp4 with ffmpeg)")
    p.add_argument("--fps", type=_positive_int, help="frames (snapshots) per second (default: about 8 s of movie)")
    p = add("bundle", "zip a run for the email submission: source, parameters, results, plots, summary",
            cmd_bundle)
    p.add_argument("outdir", metavar="OUTDIR", help="the run's output folder")
    p.add_argument("-o", "--output", help="zip file to write (default: OUTDIR/toystar_submission.zip)")
    p.add_argument("--allow-changed-source", action="store_true",
                   help="pack the installed source even if it changed since the run (marked in SUMMARY.txt)")
    p = add("study", "the accuracy-cost study: sweep resolution, time step, integrator and kernel; "
            "write tables, findings and figures", cmd_study)
    p.add_argument("study", nargs="?", default=None,
                   help="study file (default: the built-in study, toystar/studies/default.toml)")
    p.add_argument("--quick", action="store_true", help="run each series' quick subset (under a minute)")
    p.add_argument("-o", "--output", help="output folder (default: the study's [output] dir)")
    p.add_argument("-j", "--jobs", type=_positive_int, default=None,
                   help="runs at a time, each in its own process (default: one per CPU core)")
    p.add_argument("--scheduler", metavar="ADDRESS",
                   help="send the runs to the Dask distributed scheduler at ADDRESS (tcp://host:8786); "
                        "needs dask.distributed: pip install 'toystar[cluster]'")
    p.add_argument("--fresh", action="store_true",
                   help="run every run again, even those finished earlier into the same folder")
    from toystar.tools.bench import add_arguments as add_bench_arguments
    add_bench_arguments(add("bench", "measure speed: production run, O(N^2) reference, scaling to "
                                     "N = 1e6, whole-process time, memory", cmd_bench))
    return parser


def _one_line(message):
    """A message as one line, whatever a library put in it."""
    return " ".join(str(message).split())


def main(argv=None):
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.command is None:
        parser.print_help()
        return 2
    level = logging.DEBUG if args.verbose else logging.WARNING if args.quiet else logging.INFO
    # toystar's own messages at the chosen level; other libraries' (matplotlib, yt, dask) only
    # warnings, each one line: a library's traceback (dask logs a lost connection with one)
    # is not the user's to read, and toystar's own error line says what happened
    root = logging.getLogger()
    if not root.handlers:  # as logging.basicConfig: a host that set up logging keeps its own
        handler = logging.StreamHandler(sys.stderr)
        handler.setFormatter(_OneLineFormatter("toystar: %(message)s"))
        handler.addFilter(lambda record: bool(str(record.getMessage()).strip()))
        root.addHandler(handler)
        root.setLevel(logging.WARNING)
        logging.captureWarnings(True)  # a library's warning as one line too, without its source line
    log.setLevel(level)
    try:
        return args.func(args)
    except ToystarError as exc:
        print(f"toystar: error: {_one_line(exc)}", file=sys.stderr)
        return exc.exit_code
    except KeyboardInterrupt:  # before the time loop's own handler is installed, or after it
        print("toystar: interrupted", file=sys.stderr)
        return 130
    except OSError as exc:  # the disk, not the input: a full disk, a folder removed mid-run
        where = f"{exc.filename}: " if exc.filename else ""
        print(f"toystar: error: {where}{_one_line(exc.strerror or exc)}", file=sys.stderr)
        return 1


def entry():
    """The `toystar` program (the console script and ``python -m toystar``): main(),
    then the exit without the interpreter's teardown.

    Freeing the modules numba and matplotlib load takes Python 0.25-0.35 s after a run
    (measured on the 2-core VM; libc's exit, which skips only that teardown, is as
    fast as os._exit), and writes nothing: every output is complete and closed by
    then. What an exit does for the world outside still happens: the atexit handlers
    (logging's flush, weakref finalizers), then the standard streams flushed. While
    another thread still runs (a Dask client's), the exit is the usual one, which
    joins it."""
    code = main()
    if threading.active_count() == 1:
        atexit._run_exitfuncs()
        for stream in (sys.stdout, sys.stderr):
            try:
                stream.flush()
            except (OSError, ValueError):  # a closed pipe: nothing more reaches it anyway
                pass
        os._exit(0 if code is None else code if isinstance(code, int) else 1)
    return code


if __name__ == "__main__":
    sys.exit(entry())
