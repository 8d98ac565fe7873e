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
from pathlib import Path

from toystar import environment
from toystar.analysis.report import run_printout
from toystar.errors import ToystarError
from toystar.io.streams import open_closed_standard_streams, stdout_gone
from toystar.version import __version__

log = logging.getLogger("toystar")

EXAMPLES = {
    "run": "examples:\n  toystar run params.toml\n  toystar run harmonic -o out-harmonic\n"
           "  toystar run --resume output\n  toystar run params.toml --overwrite   # replace the run in output/\n"
           "  toystar run params.toml --set initial.N=4000 --set effects.pressure.h=adaptive --regenerate -o n4000\n"
           "  toystar run params.toml --threads 2",
    "scenes": "examples:\n  toystar scenes\n  toystar scenes --show harmonic",
    "init": "examples:\n  toystar init                   # the exercise's scene, as params.toml\n"
            "  toystar init breathing         # breathing.toml, to edit and run\n"
            "  toystar init harmonic -o my.toml",
    "mkini": "examples:\n  toystar mkini -N 1000 --seed 42 --plot\n"
             "  toystar mkini --distribution lattice -o equilibrium.dat",
    "plot": "examples:\n  toystar plot output/snapshot_0005.hdf5     # writes "
            "output/snapshot_0005_radial_density.png\n"
            "  toystar plot output                        # redraws radial_density.png, diagnostics.png",
    "animate": "examples:\n  toystar animate output                     # output/animation.gif "
               "(and .mp4 with ffmpeg)\n  toystar animate output -o star.mp4 --fps 10",
    "view": "examples:\n  toystar view output                        # output/view.html: open it in a browser\n"
            "  toystar view output --field pressure -o pressure.html --max-points 5000",
    "bundle": "example:\n  toystar bundle output                      # output/toystar_submission.zip, "
              "ready to email",
    "study": "examples:\n  toystar study                 # the built-in study (docs/accuracy.md: how long it takes)\n"
             "  toystar study --quick -o quick\n  toystar study my-study.toml -j 2\n"
             "  toystar study --quick --set study.seed=7 --set relax.nu=1.0",
    "relax": "example:\n  toystar relax quadrupole -o relaxed.dat     # then [initial] file = \"relaxed.dat\"",
    "bench": "examples:\n  toystar bench                  # every figure (a few minutes)\n"
             "  toystar bench --quick          # a smoke test in seconds\n"
             "  toystar bench --long --plot docs/performance_scaling.png\n"
             "  toystar bench --quick -o quick-bench.json",
}


class _OneLineFormatter(logging.Formatter):
    """A log record as its first line, without the traceback or stack it may carry."""

    def format(self, record):
        record = logging.makeLogRecord({**record.__dict__, "exc_info": None, "exc_text": None,
                                        "stack_info": None})
        return super().format(record).splitlines()[0]


def cmd_run(args):
    from toystar.simulation.driver import resume_run, run_scene
    from toystar.simulation.progress import ProgressBar
    from toystar.simulation.runtime import announce_compiles, numba_threads
    progress = ProgressBar.for_terminal(quiet=args.quiet)
    if args.resume:
        given = [name for name, value in (("a scene", args.scene != "params.toml"), ("-o", args.output),
                                          ("--overwrite", args.overwrite), ("--set", args.set),
                                          ("--regenerate", args.regenerate)) if value]
        if given:  # a resume's scene, folder and files are the run's own (--set is in its scene.toml)
            raise ToystarError(f"--resume {args.resume} takes no {given[0]}: it continues the run in that folder "
                               f"with its own scene.toml")
        with numba_threads(args.threads), announce_compiles():
            result = resume_run(args.resume, progress=progress)
    else:
        with numba_threads(args.threads), announce_compiles():
            result = run_scene(args.scene, outdir=args.output, progress=progress, overwrite=args.overwrite,
                               overrides=args.set, regenerate=args.regenerate)
    if not args.quiet:
        print(run_printout(result.summary, result.outdir))
    return 0


def cmd_scenes(args):
    from toystar.simulation.scene import builtin_scenes, load_scene
    if args.show is not None:
        print(_builtin_scene_path(args.show).read_text(), end="")
        return 0
    for name, path in builtin_scenes().items():
        scene = load_scene(path)
        print(f"{name:18s} {scene.description}")
    return 0


def _builtin_scene_path(name):
    from toystar.simulation.scene import builtin_scenes
    scenes = builtin_scenes()
    if name not in scenes:
        from toystar.schema import did_you_mean
        raise ToystarError(f"{name}: no built-in scene of that name{did_you_mean(name, scenes)} "
                           f"(built-in: {', '.join(scenes)})")
    return scenes[name]


def cmd_init(args):
    """Write a built-in scene as an editable file: the exercise's as params.toml, another as NAME.toml."""

    from toystar.io.output_names import check_file_to_write
    from toystar.io.particles import atomic_write
    text = _builtin_scene_path(args.scene).read_text()
    out = Path(args.output or ("params.toml" if args.scene == "toystar" else f"{args.scene}.toml"))
    check_file_to_write(args.output or out, "-o")  # (-o sub/: a folder, not the file "sub")
    if out.exists() or out.is_symlink():
        raise ToystarError(f"{out}: already exists; give another name with -o, or remove it first")
    with atomic_write(out) as tmp:
        tmp.write_text(text)
    if not args.quiet:
        print(f"wrote {out} (the built-in scene {args.scene}): edit it, then run it with: toystar run {out}")
    return 0


def cmd_mkini(args):
    from toystar.tools.mkini import make_initial_file
    lines = make_initial_file(args)
    if not args.quiet:
        print("\n".join(lines))
    return 0


def _threads(text):
    from toystar.simulation.runtime import check_threads
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a whole number, got {text!r}") from None
    try:
        return check_threads(value, name="")
    except ToystarError as exc:
        raise argparse.ArgumentTypeError(str(exc).lstrip()) from None


def cmd_plot(args):

    from toystar.figures.plots import snapshot_radial_plot
    from toystar.simulation.run_folder import check_tool_output, redraw_run_figures, snapshot_deformation
    target = Path(args.path)
    if target.is_dir():
        written = redraw_run_figures(target)
    else:
        out = args.output or target.with_name(f"{target.stem}_radial_density.png")
        check_tool_output(out, products=("radial_density.png",), inputs=(target,))
        written = [snapshot_radial_plot(target, out, snapshot_deformation(target))]
    for path in written:
        if not args.quiet:
            print(f"wrote {path}")
    return 0


def cmd_animate(args):
    from toystar.tools.animation import animate
    for path in animate(args.outdir, [args.output] if args.output else None, fps=args.fps, partial=args.partial):
        if not args.quiet:
            print(f"wrote {path}")
    return 0


def cmd_view(args):
    from toystar.tools.view import view
    path = view(args.outdir, args.output, field=args.field, max_points=args.max_points)
    if not args.quiet:
        print(f"wrote {path}: open it in a browser (it needs no network)")
    return 0


def cmd_bundle(args):
    from toystar.tools.bundle import make_bundle
    path, size = make_bundle(args.outdir, args.output, args.allow_changed_source)
    if not args.quiet:
        print(f"wrote {path} ({size / 1e6:.2f} MB): attach it to your email")
    return 0


def cmd_study(args):
    from toystar.tools.study import load_study, run_study
    result = run_study(load_study(args.study, args.set), outdir=args.output, quick=args.quick, jobs=args.jobs,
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
def cmd_relax(args):
    from toystar.tools.relax import relax
    path, summary = relax(args.scene, args.output, args.time, args.nu, args.overwrite)
    if not args.quiet:
        print(f"wrote {path}: N = {summary['N']}, relaxed with nu = {args.nu:g} to t = {summary['t']:g}, at rest")
    return 0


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
        p.add_argument("-v", "--verbose", action="store_true",
                       help="debug logging (for run: what each phase does: the scene, the initial state, "
                            "the kernels, the loop, each final output)")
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
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                   help="change one of the scene's values for this run (repeatable), a dotted key and a TOML "
                        "value: --set initial.N=4000 --set effects.pressure.h=adaptive; checked as the file's "
                        "values are, and kept in the run's scene.toml (so --resume and the bundle use it)")
    p.add_argument("--regenerate", action="store_true",
                   help="draw the [initial] file anew from the scene's [initial] and [star], even where it "
                        "exists (it is replaced); without it, a file made with other values stops the run")
    p.add_argument("--threads", type=_threads, metavar="N",
                   help="numba threads for the parallel loops, 1 to the number of cores (default: all, and "
                        "one while other processes keep the cores busy; recorded in summary.json)")
    p = add("scenes", "list the built-in scenes, or print one", cmd_scenes)
    p.add_argument("--show", metavar="NAME", help="print the built-in scene NAME (its TOML, with comments)")
    p = add("init", "write a built-in scene to a file to edit (default: the exercise's, as params.toml)",
            cmd_init)
    p.add_argument("scene", nargs="?", default="toystar",
                   help="the built-in scene to copy (default: toystar, the exercise; 'toystar scenes' lists them)")
    p.add_argument("-o", "--output", help="file to write (default: params.toml for toystar, else NAME.toml); "
                   "an existing file is never replaced, and a folder or a name with a control character is "
                   "refused")
    from toystar.tools.mkini import add_arguments as add_mkini_arguments
    add_mkini_arguments(add("mkini", "write an initial particle file, as the course's mk_ini.py does "
                                     "(the same options, and --overwrite)", cmd_mkini), overwrite_option=True)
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
    p.add_argument("--fps", type=_positive_int, help="frames (snapshots) per second, 1 to 50 (default: about 8 s "
                   "of movie)")
    p.add_argument("--partial", action="store_true", help="a movie of the snapshots so far of a run that has not "
                   "finished (killed or stopped), instead of the refusal")
    p = add("view", "a run in 3D in the browser: one HTML page, with a time slider and the radial profile, that "
            "needs no network (needs plotly: pip install 'toystar[view]')", cmd_view)
    p.add_argument("outdir", metavar="OUTDIR", help="the run's output folder")
    p.add_argument("-o", "--output", help="HTML file to write (default: OUTDIR/view.html)")
    p.add_argument("--field", help="what colours the particles: density (default; speed without SPH), pressure, "
                   "smoothing_length, sound_speed, internal_energy, speed, ...")
    p.add_argument("--max-points", type=lambda text: _positive_int(text, most=10 ** 7), default=20_000,
                   metavar="N", help="the most particles drawn; a larger run is shown as a fixed random subset "
                   "(default 20000)")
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
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                   help="change one of the study file's values (repeatable): --set study.seed=7 "
                        "--set relax.nu=1.0 --set undamped.t_end=2; kept in the output's study.toml")
    p = add("relax", "relax a scene's star into SPH's own equilibrium (damped, without its deform) and write it "
            "as a particle file, at rest", cmd_relax)
    p.add_argument("scene", help="scene file or built-in scene name")
    p.add_argument("-o", "--output", required=True, help="particle file to write (x y z vx vy vz m); never the "
                   "scene or its [initial] file")
    p.add_argument("--overwrite", action="store_true", help="replace the -o file where it exists (without it, an "
                   "existing file is refused before the relaxation runs)")
    p.add_argument("--time", type=float, default=10.0, help="how long to relax (default 10)")
    p.add_argument("--nu", type=float, default=2.0, help="the damping a = -nu v while relaxing (default 2)")
    from toystar.tools.bench_verb import add_bench_arguments, cmd_bench

    add_bench_arguments(add("bench", "measure speed: production run, O(N^2) reference, scaling to "
                                     "N = 1e6, whole-process time, memory", cmd_bench))
    return parser


def _one_line(message):
    """A message as one line, whatever a library put in it."""
    return " ".join(str(message).split())


# the backends matplotlib has built in (matplotlib.rcsetup's list, 3.5 to 3.10): toystar
# checks MPLBACKEND against it without importing matplotlib, which an unknown value breaks
MATPLOTLIB_BACKENDS = {"gtk3agg", "gtk3cairo", "gtk4agg", "gtk4cairo", "macosx", "nbagg", "notebook", "qtagg",
                       "qtcairo", "qt5agg", "qt5cairo", "tkagg", "tkcairo", "webagg", "wx", "wxagg", "wxcairo",
                       "agg", "cairo", "pdf", "pgf", "ps", "svg", "template"}


def _ignore_unknown_backend():
    """An MPLBACKEND that matplotlib does not know makes its import raise, in every
    command that draws. toystar draws only into files, always with Agg, so the
    variable has no effect on what it writes: an unknown value is dropped (for this
    process) with one warning line instead of refusing the command."""
    value = os.environ.get("MPLBACKEND")
    if value is None or value.lower() in MATPLOTLIB_BACKENDS or value.startswith("module://"):
        return
    del os.environ["MPLBACKEND"]
    log.warning("warning: MPLBACKEND=%s is not a matplotlib backend; ignored (toystar draws its figures into files "
                "with Agg)", _one_line(value)[:80])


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
    _ignore_unknown_backend()
    try:
        environment.check()  # as the options are: before the command writes anything
        return args.func(args)
    except ToystarError as exc:
        print(f"toystar: error: {_one_line(exc)}", file=sys.stderr)
        return exc.exit_code
    except KeyboardInterrupt:  # before the time loop's own handler is installed, or after it
        print("toystar: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError as exc:
        if stdout_gone():  # `toystar scenes | head -1`: the reader has what it wanted
            return 141  # (128 + SIGPIPE, as a shell reports a tool that the signal ended)
        print(f"toystar: error: {_one_line(exc.strerror or exc)}", file=sys.stderr)
        return 1
    except MemoryError as exc:  # the machine's limit (ulimit -v, a cgroup), not the input: one line too
        print(f"toystar: error: out of memory ({_one_line(exc) or 'MemoryError'}): the run needs more memory than "
              f"this process may use; try fewer particles, or more memory", file=sys.stderr)
        return 1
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
    open_closed_standard_streams()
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
