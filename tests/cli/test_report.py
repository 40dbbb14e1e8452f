"""``armcli report`` draws its figures in a forked worker beside the tests: the same files as drawing them
in turn, and a failed worker falls back to drawing them in the report's own process."""

from __future__ import annotations

import subprocess
import sys

import pytest
from helpers import ROOT

from armcli.analysis.analyse import Columns, analyse, prepare_table
from armcli.analysis.figures import figure_data, figure_files
from armcli.study.report import FigureWorker
from armcli.study.spec import load_study
from armcli.study.table import load_study_trials

linux_only = pytest.mark.skipif(not sys.platform.startswith("linux"), reason="the worker is forked on Linux only")


@pytest.fixture(scope="module")
def pilot_table():
    spec = load_study(ROOT / "studies" / "pilot")
    return prepare_table(load_study_trials(spec).trials, Columns(), "pilot"), list(spec.interfaces)


@linux_only
def test_the_worker_draws_the_files_the_whole_analysis_gives(pilot_table):
    table, interfaces = pilot_table
    worker = FigureWorker()
    whole = analyse(table, Columns(), "pilot", condition_order=interfaces, described=worker.draw)
    drawn = worker.result()
    here = figure_files(whole)
    assert drawn is not None and drawn.keys() == here.keys()
    for name in here:
        assert drawn[name] == here[name], name


@linux_only
def test_a_failing_worker_leaves_the_drawing_to_the_report(pilot_table, monkeypatch):
    import armcli.analysis.figures as figures

    def broken(_):
        raise RuntimeError("no figures today")

    monkeypatch.setattr(figures, "draw_figures", broken)  # the forked worker inherits the broken function
    table, interfaces = pilot_table
    worker = FigureWorker()
    analyse(table, Columns(), "pilot", condition_order=interfaces, described=worker.draw)
    assert worker.result() is None


@linux_only
def test_a_worker_let_go_before_its_figures_ends_quietly(pilot_table, capfd):
    """An error in the data after the worker has started: it is stopped, and says nothing."""
    table, interfaces = pilot_table
    worker = FigureWorker()
    analyse(table, Columns(), "pilot", condition_order=interfaces, described=worker.draw)
    worker.close()  # while it draws
    idle = FigureWorker()
    idle.close()  # while it loads matplotlib, before any table
    assert capfd.readouterr().err == ""


@linux_only
def test_a_worker_whose_report_is_gone_ends_by_itself():
    """Were the report killed outright (no close, no kill of its worker), the worker sees its pipe close and
    ends: it holds no copy of the report's end of the pipe."""
    worker = FigureWorker()
    process, pipe = worker._process, worker._pipe
    assert process is not None and pipe is not None
    pipe.close()  # all a killed report leaves behind
    process.join(timeout=60)
    assert process.exitcode is not None
    worker._pipe = None
    worker.close()


def test_the_figures_are_drawn_without_pandas(pilot_table):
    """What the worker is sent is plain numpy arrays and text: a process that cannot import pandas (nor the
    statistics) unpickles and draws it, and gets the files the analysis gives."""
    import pickle

    table, interfaces = pilot_table
    whole = analyse(table, Columns(), "pilot", condition_order=interfaces)
    data = pickle.dumps(figure_data(whole))
    code = (
        "import pickle, sys\n"
        "sys.modules.update(dict.fromkeys(('pandas', 'scipy', 'armcli.analysis.analyse', 'armcli.analysis.stats')))\n"
        "from armcli.analysis.figures import draw_figures\n"
        "files = draw_figures(pickle.loads(sys.stdin.buffer.read()))\n"
        "sys.stdout.buffer.write(pickle.dumps(files))\n"
    )
    done = subprocess.run([sys.executable, "-c", code], input=data, capture_output=True, check=True)
    assert pickle.loads(done.stdout) == figure_files(whole)


def test_reading_and_describing_a_table_imports_no_heavy_statistics():
    """The figures worker starts from here: scipy.stats (0.4 s) and statsmodels are the tests' to import."""
    code = (
        "import sys\n"
        "import pandas as pd\n"
        "from armcli.analysis.analyse import Columns, describe, prepare_table\n"
        "from armcli.analysis.documents import write_report\n"
        "rows = [dict(participant=f'S{p}', interface=i, task=t, trial=k, task_time_s=3.0 + p + k, success=True)\n"
        "        for p in range(4) for i in ('keyboard', 'depth') for t in (1, 2) for k in (1, 2, 3)]\n"
        "cols = Columns.plain(subject='participant', condition='interface', task='task', time='task_time_s',\n"
        "                     success='success', trial='trial')\n"
        "describe(prepare_table(pd.DataFrame(rows), cols, 'x'), cols, 'x')\n"
        "print(sorted(m for m in ('scipy.stats', 'statsmodels', 'matplotlib') if m in sys.modules))\n"
    )
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert done.stdout.strip() == "[]"


def write_small_csv(path) -> None:
    """A trials CSV of 4 participants x 2 interfaces x 2 tasks x 3 trials, all successful."""
    rows = ["participant,interface,task,trial,task_time_s,success"] + [
        f"S{p},{i},{t},{k},{3.0 + p + k + (i == 'depth')},True"
        for p in range(4)
        for i in ("keyboard", "depth")
        for t in (1, 2)
        for k in (1, 2, 3)
    ]
    path.write_text("\n".join(rows) + "\n")


def test_a_short_report_imports_no_heavy_statistics_nor_the_session_machinery(tmp_path):
    """The whole ``armcli report`` of a small CSV, in a fresh process: its start-up is its imports, so
    scipy.stats, statsmodels (1.2 s together, measured) and the study room's session machinery (the runner,
    the session builder, the simulation and pymunk: 0.2 s) stay out of it; the report pipeline itself lives
    in the study room (armcli.study.report)."""
    csv = tmp_path / "small.csv"
    write_small_csv(csv)
    code = (
        "import sys\n"
        "from armcli.cli.app import app\n"
        f"sys.argv = ['armcli', 'report', {str(csv)!r}]\n"
        "try:\n"
        "    app(prog_name='armcli')\n"
        "except SystemExit as stop:\n"
        "    assert not stop.code, stop.code\n"
        "heavy = ('scipy.stats', 'statsmodels', 'armcli.study.runner', 'armcli.study.build', 'armcli.sim', 'pymunk')\n"
        "print(sorted(m for m in heavy if m in sys.modules), file=sys.stderr)\n"
    )
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert done.stderr.strip().splitlines()[-1] == "[]", done.stderr
    assert (tmp_path / "small-report" / "report.html").exists()


def test_a_path_that_looks_like_markup_prints_as_typed(tmp_path, capsys):
    """rich reads ``[bold]`` as a style and stops on an unmatched ``[/]``; the CLI's console reads neither in
    what it prints, so a CSV in a folder named ``x[`` (the path holds ``[/]``) is reported, and named as it is."""
    from armcli.cli.app import invoke

    folder = tmp_path / "x["
    folder.mkdir()
    csv = folder / "]y [bold]:cat:.csv"
    write_small_csv(csv)
    assert invoke(["report", str(csv)]) == 0
    out = " ".join(capsys.readouterr().out.split())  # as words: the console wraps a long path
    assert f"from {csv}." in out and "Trials from ]y [bold]:cat:.csv" in out
    assert (folder / "]y [bold]:cat:-report" / "report.html").exists()


def test_the_command_skips_teardown_yet_says_everything(tmp_path):
    """``armcli report`` ends its process without Python's teardown (:data:`armcli.cli.app.QUICK_EXIT`):
    all it printed still reaches a pipe, the files are whole, and a failure keeps its exit code and line."""
    csv = tmp_path / "small.csv"
    write_small_csv(csv)
    done = subprocess.run([sys.executable, "-m", "armcli", "report", str(csv)], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    words = "".join(done.stdout.split())  # the console wraps long paths
    assert words.endswith(f"Reportwrittento{tmp_path / 'small-report' / 'report.html'}")
    assert done.stderr == ""
    assert (tmp_path / "small-report" / "report.html").read_text().rstrip().endswith("</html>")
    missing = subprocess.run(
        [sys.executable, "-m", "armcli", "report", str(tmp_path / "no.csv")], capture_output=True, text=True
    )
    assert missing.returncode == 2
    assert missing.stderr.strip().splitlines() == [f"Error: {tmp_path / 'no.csv'}: no such file or study folder"]
