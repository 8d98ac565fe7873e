"""The study as a program of its own (issue 28, items 3, 4, 7, 11-16), and the API's
values (items 19, 20), as fault families: whatever is done to it, the study ends its
workers, keeps the finished rows, prints one line and exits; it removes nothing it did
not record, and never replaces a user's file. Every server here is on 127.0.0.1, every
wait bounded."""

import http.server
import json
import os
import signal
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest

# a study of 42 short runs (a few ms each): long enough to be stopped in the middle
MANY = ('[study]\nrepeats = 1\n[relax]\nt_end = 0.2\n[[density]]\nname = "many"\n'
        'N = [' + ", ".join(str(n) for n in range(100, 121)) + ']\nh = 0.3\nt_end = [0.3, 0.4]\n')
TWO = '[study]\nrepeats = 1\n[relax]\nt_end = 0.1\n[[density]]\nname = "two"\nN = [100, 120]\nh = 0.3\n'


def study(tmp_path, text, *extra, timeout=300):
    (tmp_path / "st.toml").write_text(text)
    return subprocess.run([sys.executable, "-m", "toystar", "study", str(tmp_path / "st.toml"), "-o",
                           str(tmp_path / "sout"), "-j", "1", *extra], capture_output=True, text=True,
                          timeout=timeout)


def error_lines(stderr):
    return [line for line in stderr.strip().splitlines() if line.startswith("toystar: error:")]


# -- the user's files (items 3, 4) ----------------------------------------------------

def test_fresh_removes_only_the_rows_the_study_recorded(tmp_path):
    """--fresh runs everything again; a user's file or folder under runs/ (and in a run's
    own folder) stays, as do the runs of another study in the same folder (it used to
    rmtree runs/)."""
    first = study(tmp_path, TWO)
    assert first.returncode == 0, first.stderr
    runs = tmp_path / "sout" / "runs"
    names = sorted(p.name for p in runs.iterdir())
    assert len(names) == 2
    (runs / "notes.txt").write_text("x\n")
    (runs / "mine").mkdir()
    (runs / "mine" / "data.txt").write_text("d\n")
    (runs / names[0] / "mine.txt").write_text("m\n")
    again = study(tmp_path, TWO, "--fresh")
    assert again.returncode == 0, again.stderr
    assert "runs reused" not in again.stderr and "[2/2]" in again.stderr  # both ran again
    assert (runs / "notes.txt").read_text() == "x\n" and (runs / "mine" / "data.txt").read_text() == "d\n"
    assert (runs / names[0] / "mine.txt").read_text() == "m\n"
    assert all((runs / name / "row.json").is_file() for name in names)


def test_a_users_study_toml_is_never_replaced(tmp_path):
    """sout/study.toml that the study did not write: one line, exit 2, the file as it
    was and nothing else written; the copy the study wrote itself it may replace."""
    out = tmp_path / "sout"
    out.mkdir()
    (out / "study.toml").write_text("# mine\n")
    done = study(tmp_path, TWO)
    assert done.returncode == 2 and len(done.stderr.strip().splitlines()) == 1, done.stderr
    assert "study.toml: a file the study did not write" in done.stderr
    assert (out / "study.toml").read_text() == "# mine\n" and sorted(p.name for p in out.iterdir()) == ["study.toml"]
    (out / "study.toml").unlink()
    assert study(tmp_path, TWO).returncode == 0
    assert (out / "study.toml").read_text() == TWO
    assert study(tmp_path, TWO.replace("N = [100, 120]", "N = [100]")).returncode == 0  # its own copy: replaced
    assert "N = [100]\n" in (out / "study.toml").read_text()


# -- signals (items 7, 12) ---------------------------------------------------------------

def _group_alive(pgid):
    """The processes of group pgid still running (zombies aside)."""
    alive = []
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            fields = (entry / "stat").read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        if int(fields[2]) == pgid and fields[0] != "Z":
            alive.append(int(entry.name))
    return alive


def _default_sigint():
    signal.signal(signal.SIGINT, signal.SIG_DFL)


@pytest.mark.slow
@pytest.mark.parametrize("signum, rows_first", [(signal.SIGINT, 0), (signal.SIGINT, 1), (signal.SIGINT, 2),
                                                (signal.SIGINT, 3), (signal.SIGTERM, 1), (signal.SIGTERM, 2)],
                         ids=["SIGINT-0", "SIGINT-1", "SIGINT-2", "SIGINT-3", "SIGTERM-1", "SIGTERM-2"])
def test_a_signalled_study_ends_its_workers_keeps_its_rows_and_exits(tmp_path, signum, rows_first):
    """Ctrl-C (SIGINT to the process group, as a terminal sends it) or `kill -TERM` (to
    the study alone) after `rows_first` runs: one line, exit 130 / 143, every finished
    run's row kept, and no process of the group left (workers, resource tracker). The
    hang was intermittent (half the Ctrl-Cs): six stops, at different moments."""
    (tmp_path / "st.toml").write_text(MANY)
    out = tmp_path / "sout"
    process = subprocess.Popen([sys.executable, "-m", "toystar", "study", "-q", str(tmp_path / "st.toml"), "-o",
                                str(out), "-j", "2"], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                               start_new_session=True, preexec_fn=_default_sigint)
    try:
        t0 = time.monotonic()
        while (len(list(out.glob("runs/*/row.json"))) < rows_first if rows_first else
               not (out / ".toystar-study.json").exists()) and time.monotonic() - t0 < 120:
            assert process.poll() is None, process.communicate()
            time.sleep(0.01)
        if signum == signal.SIGINT:
            os.killpg(process.pid, signum)
        else:
            process.send_signal(signum)
        _, err = process.communicate(timeout=60)
        t1 = time.monotonic()
        while _group_alive(process.pid) and time.monotonic() - t1 < 20:
            time.sleep(0.05)
        assert not _group_alive(process.pid)
    finally:
        if process.poll() is None or _group_alive(process.pid):
            os.killpg(process.pid, signal.SIGKILL)
            process.communicate()
    assert process.returncode == 128 + signum, err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in err, err
    assert lines[0] in ("toystar: interrupted",) or lines[0].startswith(
        f"toystar: error: study stopped by {signal.Signals(signum).name} after ")
    rows = [json.loads(p.read_text()) for p in out.glob("runs/*/row.json")]
    assert len(rows) >= rows_first and all(r["row"]["kind"] == "density" for r in rows)
    assert not (out / "results.csv").exists()


# -- addresses that are not a Dask scheduler (items 11, 14, 15) --------------------------

class _Silent(http.server.BaseHTTPRequestHandler):
    def log_message(self, *args):
        pass


@pytest.fixture
def http_port():
    """An HTTP server on 127.0.0.1 (as the Dask dashboard's port): it waits for a request
    line that Dask's bytes never complete."""
    server = http.server.HTTPServer(("127.0.0.1", 0), _Silent)
    thread = threading.Thread(target=server.serve_forever, daemon=True)
    thread.start()
    yield server.server_address[1]
    server.shutdown()
    server.server_close()


@pytest.fixture
def junk_port():
    """A server on 127.0.0.1 that answers every connection with bytes that are not Dask's
    (read as frame lengths, they asked numpy for 3.07 EiB), then closes; at most 8."""
    listener = socket.socket()
    listener.bind(("127.0.0.1", 0))
    listener.listen(8)
    listener.settimeout(60)

    def answer():
        for _ in range(8):
            try:
                conn, _ = listener.accept()
            except OSError:
                return
            with conn:
                conn.sendall(b"\xff" * 64 + b"HTTP/1.0 400 Bad request\r\n\r\n")
    threading.Thread(target=answer, daemon=True).start()
    yield listener.getsockname()[1]
    listener.close()


@pytest.mark.parametrize("server", ["http", "junk", "not an address"])
def test_an_address_that_is_not_a_scheduler_is_one_line(tmp_path, server, request):
    """An HTTP server (it hung for good), one answering junk (a MemoryError traceback),
    and an address that does not parse (the right line, then 20 s later Client.__del__'s
    TimeoutError): one line, exit 2, within the connect timeout, nothing more after it."""
    pytest.importorskip("distributed")
    address = {"http": lambda: f"tcp://127.0.0.1:{request.getfixturevalue('http_port')}",
               "junk": lambda: f"tcp://127.0.0.1:{request.getfixturevalue('junk_port')}",
               "not an address": lambda: "not an address"}[server]()
    t0 = time.monotonic()
    done = study(tmp_path, TWO, "--scheduler", address, timeout=120)
    assert time.monotonic() - t0 < 60
    lines = done.stderr.strip().splitlines()
    assert done.returncode == 2 and len(lines) == 1, done.stderr
    assert lines[0].startswith(f"toystar: error: --scheduler {address}: cannot reach a Dask scheduler there")
    assert not list((tmp_path / "sout").glob("results*"))


# -- runaway and degenerate studies (items 13, 16) ----------------------------------------

def test_a_study_of_a_million_runs_is_refused_at_once(tmp_path):
    """1000 N x 1000 dt: refused in one line naming the series and the count, before
    anything is expanded or written (it spent 30 s in silence and went on)."""
    text = ('[[energy]]\nname = "huge"\nN = [' + ", ".join(str(n) for n in range(100, 1100)) + ']\ndt = ['
            + ", ".join(f"{0.001 * (k + 1):g}" for k in range(1000)) + ']\n')
    t0 = time.monotonic()
    done = study(tmp_path, text, timeout=120)
    assert time.monotonic() - t0 < 30
    assert done.returncode == 2 and len(done.stderr.strip().splitlines()) == 1, done.stderr
    assert "[[energy]] 'huge' asks for 1000000 runs (1000 N x 1000 dt), more than the 10000" in done.stderr
    assert not (tmp_path / "sout").exists()


def test_a_density_series_of_one_particle_is_recorded_and_drawn(tmp_path):
    """N = 1 has no particle inside r < 0.8 R, so no density error: the run is recorded
    as unscored and left off the Pareto figure (its NaN made the axis limits fail)."""
    done = study(tmp_path, '[study]\nrepeats = 1\n[relax]\nt_end = 0.1\n[[density]]\nname = "one"\nN = 1\n'
                 'h = 0.5\n')
    assert done.returncode == 0, done.stderr
    rows = json.loads((tmp_path / "sout" / "results.json").read_text())
    assert [r["status"] for r in rows] == ["unscored"] and "no particle inside" in rows[0]["note"]
    assert (tmp_path / "sout" / "pareto.png").stat().st_size > 1000


# -- the API's values (items 19, 20) ------------------------------------------------------

SMALL = {"initial": {"N": 60, "seed": 1}, "time": {"t_end": 0.02, "dt": 0.01},
         "output": {"snapshot_interval": 0.0, "plot": False}}


@pytest.mark.parametrize("change", [
    {"initial": {"N": np.int64(60)}}, {"initial": {"N": np.int32(60), "seed": np.uint8(3)}},
    {"time": {"t_end": np.float32(0.02), "dt": np.float64(0.01)}}, {"time": {"t_end": np.array(0.02)}},
    {"time": {"t_end": None}}, {"time": {"dt": None, "integrator": np.str_("euler")}},
    {"output": {"plot": np.bool_(False), "snapshot_interval": None}}, {"title": "a\nb"}, {"title": "q\"\\"},
    {"star": {"R R": 1.0}}, {"initial.N": 5}, {"": 1}, {"star": {"R": np.array([0.75, 1.0])}},
    {"star": {"R": np.nan}}, {"star": {"R": [None]}}, {"title": b"bytes"}, {"title": "\udcff"},
    {"initial": {"N": np.zeros((2, 2))}}, {"effects": {"pressure": {"h": np.float16(0.3)}, "linear_gravity": {}}},
    {"initial": {"bodies": [{"N": np.int64(30), "R": 0.5, "M": 1.0, "offset": np.array([0.1, 0.0, 0.0])}]}},
    {"initial": {"bodies": [{"N": None, "R": 0.5, "M": 1.0}]}}, {"time": {"t_end": 1j}}, {7: {}}])
def test_api_values_give_a_result_or_a_toystar_error(in_tmp, change):
    """Each value a notebook may put in toystar.run's dict: a run (with the value as the
    number it holds, or the default for None) or a one-line ToystarError; never a
    TypeError or a TOMLDecodeError, and a refusal writes nothing."""
    import toystar
    from toystar.errors import ToystarError

    scene = {k: dict(v) for k, v in SMALL.items()}
    for key, value in change.items():
        if isinstance(value, dict) and isinstance(scene.get(key), dict):
            scene[key].update(value)
        else:
            scene[key] = value
    if scene["time"].get("t_end", 0.02) is None:
        scene["time"]["dt"] = 5.0  # the default t_end (20) in four steps
    try:
        result = toystar.run(scene, outdir="out")
    except ToystarError as exc:
        assert "\n" not in str(exc).strip() or "title" in str(exc)
        assert exc.exit_code != 2 or not (in_tmp / "out").exists()
    else:
        assert result.state.n > 0 and result.summary["t"] > 0
