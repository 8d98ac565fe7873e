"""The ``toystar bench`` verb: its options and the loader of the bench itself, which is
developer tooling in the source repository's benchmarks/ (not installed with the
package; benchmarks/bench.py takes the same options when run as a script)."""

import importlib.util
import sys
from pathlib import Path

from toystar.errors import ToystarError

# the bench is developer tooling: it lives in the source repository's benchmarks/, beside
# the package, and is not installed with it
BENCHMARKS = Path(__file__).resolve().parents[2] / "benchmarks"


def cmd_bench(args):
    """The bench of the checkout this package runs from (benchmarks/bench.py), loaded by
    its path: the package imports nothing of it."""
    script = BENCHMARKS / "bench.py"
    if not script.is_file():
        raise ToystarError("the bench is not installed with the package: it lives in the source repository's "
                           "benchmarks/; in a checkout of it, run 'python benchmarks/bench.py --quick' (or "
                           "'toystar bench --quick' with toystar installed from that checkout)")
    if str(BENCHMARKS) not in sys.path:  # its modules import each other by name, as a script's do
        sys.path.insert(0, str(BENCHMARKS))
    spec = importlib.util.spec_from_file_location("bench", script)
    bench = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(bench)
    return bench.run_bench(args)


def add_bench_arguments(p):
    """The bench's options: toystar bench's, and benchmarks/bench.py's when run as a script."""
    p.add_argument("--quick", action="store_true",
                   help="a smoke test in seconds (N = 1e3 and 1e4, few steps): not the real figures")
    p.add_argument("-o", "--out", default="bench.json", help="JSON file for every raw figure (default bench.json)")
    p.add_argument("--plot", metavar="PNG", help="also draw the time per step against N (log-log)")
    p.add_argument("--repeats", type=int, default=5, help="repeats of the production run (default 5)")
    p.add_argument("--steps", type=int, default=5, help="timed steps at each N (default 5)")
    p.add_argument("--sizes", help="comma-separated N (default 1e3,1e4,1e5,1e6)")
    p.add_argument("--long", action="store_true", help="also a full N = 1e5 run to t = 20 (about a minute)")
    p.add_argument("--no-process", action="store_true", help="skip the cold/warm `toystar run` timings")
    p.add_argument("--no-memory", action="store_true", help="skip the peak-memory child at N = 1e6")
    p.add_argument("--json-only", action="store_true", help="print nothing; write only the JSON")
    p.add_argument("--peer-python", metavar="PYTHON",
                   help="a Python with PySPH for the peer row (default: this one, where PySPH is installed)")
    p.add_argument("--phantom-src", metavar="DIR",
                   help="a Phantom source tree for the Phantom row (built once with gfortran into a private "
                        "cache, benchmarks/phantom_build.py; the tree itself is never changed)")
