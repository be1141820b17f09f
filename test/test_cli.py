"""The ``ascurve`` command line, run as a subprocess: paper numbers, figures, usage errors."""

import json
import math
from pathlib import Path
import re
import signal
import subprocess
import sys
import textwrap

import numpy as np
import pytest

SCRIPT = Path(sys.executable).parent / 'ascurve'
#: The console script, or what it runs (its entry point) where it is installed elsewhere.
BASE = [str(SCRIPT)] if SCRIPT.exists() else [
    sys.executable, '-c', 'import sys; from ascurve_ros.cli.entry import main; sys.exit(main())']
PAPER = ['--vmax', '0.14', '--amax', '1.4']


def ascurve(*args, env=None, timeout=60):
    """Run the CLI with ``args`` and return the completed process."""
    return subprocess.run(BASE + [str(a) for a in args], capture_output=True, text=True,
                          timeout=timeout, env=env)


def ascurve_json(*args):
    """Run the CLI with ``--json``, check it succeeded, and return the parsed output."""
    proc = ascurve(*args, '--json')
    assert proc.returncode == 0, proc.stderr
    assert proc.stderr == ''
    return json.loads(proc.stdout)


def assert_png(path, min_bytes=20000):
    """Check ``path`` is a PNG with real content (many distinct colours, not blank)."""
    import matplotlib.image as mpimg
    data = Path(path).read_bytes()
    assert data[:8] == b'\x89PNG\r\n\x1a\n'
    assert len(data) > min_bytes
    img = mpimg.imread(path)
    assert img.shape[0] > 400 and img.shape[1] > 600
    rgb = img[..., :3].reshape(-1, 3)
    assert rgb.std() > 0.05
    assert len(np.unique(np.round(rgb, 2), axis=0)) > 50


def test_tune_crater_reproduces_paper():
    # fn tau_m = 15.87 Hz * 0.1 s = 1.587: smallest m >= 1.587 is 2, gamma = 2 / 1.587,
    # beta = 1 / m.
    out = ascurve_json('tune', '--fn', 15.87, *PAPER)
    assert out['mode'] == 'crater'
    assert out['beta'] == pytest.approx(0.5, abs=1e-12)
    assert out['gamma'] == pytest.approx(1.26, abs=5e-4)
    assert out['gamma'] == pytest.approx(2 / 1.587, rel=1e-12)
    assert (out['k'], out['m']) == (1, 2)
    assert out['tau_m'] == pytest.approx(0.1, rel=1e-12)
    assert out['fn_tau'] == pytest.approx(1.587, rel=1e-12)
    assert out['a_star'] < 1e-12
    chasm = ascurve_json('tune', '--fn', 15.87, *PAPER, '--mode', 'chasm')
    assert chasm['beta'] == 0.75 and chasm['m'] == 2 and chasm['k'] is None
    assert chasm['gamma'] == pytest.approx(out['gamma'], rel=1e-12)
    ratio = out['insensitivity']['width'] / chasm['insensitivity']['width']
    assert 2.8 < ratio < 3.3  # "about three times as robust"
    assert out['insensitivity']['low'] < 1 < out['insensitivity']['high']


def test_tune_robust_meets_the_target_and_reports_the_crater_beside_it():
    # The command line: paper plant, jerk <= 28, fn uncertain by +-10 %.
    out = ascurve_json('tune', '--mode', 'robust', '--fn', 15.87, '--band', 0.1, *PAPER,
                       '--distance', 0.27, '--zeta', 0.015, '--jmax', 28, '--tol', 0.1)
    assert out['mode'] == 'robust' and out['fallback'] is None
    assert out['gamma'] >= 1.0 and 1.4 / (out['beta'] * 0.1) <= 28.0 + 1e-9
    assert out['worst_settled_at_s'] <= 2.11
    assert out['crater_worst_settled_at_s'] == pytest.approx(2.549, abs=0.005)
    # Any mode given the move reports its exact worst case over the band.
    crater = ascurve_json('tune', '--fn', 15.87, *PAPER, '--distance', 0.27, '--jmax', 28)
    assert crater['worst_settled_at_s'] == pytest.approx(out['crater_worst_settled_at_s'])


def test_tune_robust_thorough_search_finds_the_narrow_pocket():
    # Plant 30 of the held-out seed 29 (rounded): the fast search ends 4.6 % above the brute
    # force's 4.7934 s; the thorough search's scan of a fine grid reaches it.
    plant = ['--mode', 'robust', '--fn', 4.939, '--band', 0.1828, '--zeta', 0.0167, '--vmax',
             4.065, '--amax', 4.732, '--distance', 9.226, '--tol', 0.0992, '--jmax', 15.01]
    fast = ascurve_json('tune', *plant)
    thorough = ascurve_json('tune', *plant, '--search', 'thorough')
    assert (fast['search'], thorough['search']) == ('fast', 'thorough')
    assert fast['worst_settled_at_s'] > 4.85
    assert thorough['worst_settled_at_s'] == pytest.approx(4.7934, abs=0.002)
    proc = ascurve('tune', '--fn', 15.87, *PAPER, '--search', 'thorough')
    assert proc.returncode == 2
    assert '--search is the search of --mode robust; --mode crater has none' in proc.stderr


def test_tune_robust_says_when_the_crater_breaks_the_jerk_limit():
    # jerk <= 20 needs beta >= 0.7 on the paper's limits; the crater's beta is 0.5.
    args = ['tune', '--mode', 'robust', '--fn', 15.87, *PAPER, '--distance', 0.27, '--jmax', 20]
    out = ascurve_json(*args)
    assert out['crater_exceeds_jerk'] is True and out['beta'] >= 0.7 - 1e-12
    proc = ascurve(*args)
    assert proc.returncode == 0, proc.stderr
    assert 's (same move and band; it breaks --jmax, so it was not a candidate)' in proc.stdout
    assert ascurve_json(*args[:-1], 28)['crater_exceeds_jerk'] is False


def test_tune_text_output_names_the_numbers():
    proc = ascurve('tune', '--fn', 15.87, *PAPER)
    assert proc.returncode == 0, proc.stderr
    lines = dict(line.split(None, 1) for line in proc.stdout.splitlines()
                 if line.startswith(('mode', 'beta', 'gamma')))
    assert lines == {'mode': 'crater', 'beta': '0.5', 'gamma': '1.26024'}
    assert 'insensitivity  0.144847 (a* < 0.05 for ratios 0.930315 .. 1.07516)' in proc.stdout
    # The S-curve's a* is 0.47 at the model frequency: no band, and the text says so.
    proc = ascurve('tune', '--fn', 15.87, *PAPER, '--mode', 'manual', '--beta', 0.5,
                   '--gamma', 1)
    assert 'insensitivity  0 (a* >= 0.05 at the model frequency itself)' in proc.stdout


def test_plan_paper_move_with_crater_tuning():
    out = ascurve_json('plan', '--distance', 0.27, *PAPER, '--fn', 15.87)
    assert out['case'] == 'long' and out['tuning']['mode'] == 'crater'
    g = 2 / 1.587
    d_l = 1.5 * (1 + g) * 0.1 * 0.14 / 2
    t_v = (0.27 - d_l) / 0.14
    np.testing.assert_allclose(out['durations'],
                               [0.05, 0.05, 0.05, t_v, 0.05 * g, 0.05 * g, 0.05 * g],
                               rtol=1e-12)
    assert out['duration'] == pytest.approx(0.15 + t_v + 0.15 * g, rel=1e-12)
    assert out['jerk_accel'] == pytest.approx(28.0, rel=1e-12)
    assert out['jerk_decel'] == pytest.approx(28.0 / g ** 2, rel=1e-12)
    assert out['peak_velocity'] == 0.14 and out['peak_decel'] == pytest.approx(1.4 / g)


def test_plan_manual_short_negative_trapezoid():
    out = ascurve_json('plan', '--distance', '-1e-3', '--start', 0.5, *PAPER,
                       '--beta', 0, '--gamma', 1)
    assert out['case'] == 'short_velocity' and out['direction'] == -1
    assert out['target'] == pytest.approx(0.499, abs=1e-15)
    assert out['jerk_accel'] == 'inf' and out['tuning'] is None
    # Triangle: 1 mm = V^2 / amax, so V = sqrt(0.0014) and the move lasts 2 V / amax.
    assert out['peak_velocity'] == pytest.approx(math.sqrt(0.0014), rel=1e-12)
    assert out['duration'] == pytest.approx(2 * math.sqrt(0.0014) / 1.4, rel=1e-12)


def test_residual_matches_eq_12():
    b, g, x = 0.75, 1.26, 1.587
    sines = math.sin(math.pi * b * g * x) * math.sin(math.pi * g * x)
    expected = 2 / (math.pi * b * g ** 2 * x) * abs(sines)
    out = ascurve_json('residual', '--beta', b, '--gamma', g, '--fn-tau', x)
    assert out['a_star'] == pytest.approx(expected, rel=1e-12)
    assert out['label'] == 'AS-curve chasm (m=2)'
    assert (out['c1'], out['c2'], out['k'], out['m']) == (False, True, None, 2)
    # The paper's typed crater meets C1 and C2 to 0.02 %: named so, and so in the JSON.
    crater = ascurve_json('residual', '--beta', 0.5, '--gamma', g, '--fn-tau', x)
    assert crater['label'] == 'AS-curve crater (k=1, m=2)'
    assert (crater['c1'], crater['c2'], crater['k'], crater['m']) == (True, True, 1, 2)
    s_curve = ascurve_json('residual', '--beta', 0.5, '--gamma', 1, '--fn-tau', x)
    assert s_curve['label'] == 'S-curve' and s_curve['a_star'] > 0.4


def test_sensitivity_table_and_figure(tmp_path):
    png = tmp_path / 'sens.png'
    out = ascurve_json('sensitivity', '--fn-tau', 1.587, '--png', png)
    labels = [p['label'] for p in out['profiles']]
    assert labels == ['AS-curve crater (k=1, m=2)', 'AS-curve chasm (m=2)', 'S-curve',
                      'trapezoid']
    crater, chasm, s_curve, trap = out['profiles']
    assert crater['beta'] == 0.5 and chasm['beta'] == 0.75
    assert 2.8 < crater['insensitivity'] / chasm['insensitivity'] < 3.3
    assert crater['low'] < 1 < crater['high']
    assert s_curve['insensitivity'] == 0 and trap['insensitivity'] == 0
    assert s_curve['low'] is None  # empty band: NaN edges become null
    assert_png(png)


def test_sensitivity_text_is_a_markdown_table():
    proc = ascurve('sensitivity', '--fn-tau', 1.587, '--beta', 0.5, '--gamma', 1.26,
                   '--beta', 0.75, '--gamma', 1.26)
    assert proc.returncode == 0, proc.stderr
    rows = [line for line in proc.stdout.splitlines() if line.startswith('|')]
    assert rows[0].split('|')[1].strip() == 'profile'
    assert len(rows) == 4  # header, rule, two profiles
    assert 'crater (k=1, m=2)' in rows[2] and 'chasm (m=2)' in rows[3]


def test_map_writes_figure_and_marks_points(tmp_path):
    png = tmp_path / 'map.png'
    out = ascurve_json('map', '--fn-tau', 1.587, '--png', png, '--resolution', 201)
    assert out['crater']['beta'] == 0.5 and out['crater']['m'] == 2
    assert out['chasm']['beta'] == 0.75
    assert out['a_star_min'] < 0.01 < 1.0 < out['a_star_max']
    # Craters in view for gamma in [0.5, 2.5]: m = 1 (k = 1), m = 3 (k = 1, 2, 3), m = 2
    # with k = 2 (beta = 1); the marked one is m = 2, k = 1.
    assert sorted((c['m'], c['k']) for c in out['other_craters']) == [
        (1, 1), (2, 2), (3, 1), (3, 2), (3, 3)]
    assert_png(png)
    # Conditions too dense to draw (millions of C1 curves): the map is drawn without them.
    dense = ascurve_json('map', '--fn-tau', 1e6, '--png', tmp_path / 'dense.png',
                         '--resolution', 20)
    assert dense['conditions_drawn'] is False and dense['other_craters'] is None
    assert dense['crater']['m'] == 1000000


def test_help_lists_every_command():
    proc = ascurve('--help')
    assert proc.returncode == 0
    for name in ('tune', 'plan', 'residual', 'sensitivity', 'map', 'demo', 'analyze'):
        assert name in proc.stdout


#: Bad mode lists for ``tune --mode dual`` and the value each error must name.
BAD_MODES = [
    (['--modes', ''], 'empty list'),
    (['--modes', '15.87,-3'], 'got -3.0'),
    (['--modes', '15.87,nan'], 'got nan'),
    (['--modes', '15.87,12.5', '--band', 1.0], 'band must be in [0, 1), got 1.0'),
    (['--modes', '15.87,15.87'], 'got 15.87 Hz twice'),
    (['--modes', '40,1'], 'needs beta = 2.5 > 1'),
    (['--fn', 15.87], '--mode dual needs --modes'),
    (['--modes', '15.87'], 'two mode frequencies), got 1: 15.87'),
]

BAD = [
    ['tune', '--fn', -1, *PAPER],
    ['tune', '--fn', 'nan', *PAPER],
    ['tune', '--fn', 15.87, '--vmax', 0, '--amax', 1.4],
    ['tune', '--fn', 'fast', *PAPER],
    ['tune', '--fn', 15.87, *PAPER, '--mode', 'nope'],
    ['tune', '--fn', 15.87, *PAPER, '--mode', 'manual'],
    ['tune', *PAPER],
    ['tune', '--fn', 15.87, *PAPER, '--mode', 'robust'],  # robust needs the move's distance
    ['tune', '--fn', 15.87, *PAPER, '--mode', 'robust', '--distance', 0.27, '--jmax', 5],
    ['tune', '--fn', 15.87, *PAPER, '--mode', 'robust', '--distance', 0.27, '--band', 1.0],
    *[['tune', *PAPER, '--mode', 'dual', '--distance', 0.27] + extra for extra, _ in BAD_MODES],
    ['plan', '--distance', 0.27, *PAPER],
    ['plan', '--distance', 0.27, *PAPER, '--beta', 1.5, '--gamma', 1],
    ['plan', '--distance', 0.27, *PAPER, '--beta', 0.5, '--gamma', 0],
    ['plan', '--distance', 0.27, *PAPER, '--beta', 0.5, '--gamma', 0.5],  # decelerates > amax
    ['plan', '--distance', 0.27, *PAPER, '--beta', 0.5, '--gamma', 1e300],
    ['tune', '--fn', 15.87, *PAPER, '--mode', 'manual', '--beta', 0.5, '--gamma', 0.7],
    ['plan', '--distance', 'inf', *PAPER, '--beta', 0.5, '--gamma', 1],
    ['plan', '--distance', 0.27, *PAPER, '--beta', 0.5, '--gamma', 1, '--mode', 'crater'],
    ['residual', '--beta', 0.5, '--gamma', -1, '--fn-tau', 1.587],
    ['sensitivity', '--fn-tau', 1.587, '--beta', 0.5],
    ['sensitivity', '--fn', 1.587],
    ['sensitivity', '--fn-tau', 1.587, '--range', 1.2, 0.8],
    ['map', '--fn-tau', 0, '--png', 'x.png'],
    ['map', '--fn-tau', 1.587],
    ['map', '--fn-tau', 1.587, '--png', 'map.txt'],  # matplotlib writes no .txt
    ['map', '--fn-tau', 1.587, '--png', '.'],  # a directory
    ['sensitivity', '--fn-tau', 1.587, '--png', 'curves'],  # it would write curves.png
    ['tune', '--fn', 1e308, '--vmax', 1e10, '--amax', 1e-10],  # fn tau_m overflows
    ['residual', '--beta', 0.5, '--gamma', 1e300, '--fn-tau', 1e300],
    ['frobnicate'],
    [],
]


def check_one_line_exit_2(proc):
    """Check a usage error: exit 2, nothing on stdout, one ``ascurve: error:`` line."""
    assert proc.returncode == 2, (proc.stdout, proc.stderr)
    assert proc.stdout == ''
    lines = proc.stderr.splitlines()
    assert len(lines) == 1, proc.stderr
    assert lines[0].startswith('ascurve: error: ')
    assert 'Traceback' not in proc.stderr


@pytest.mark.parametrize('args', [BAD[0], BAD[3], BAD[7], BAD[-2]],
                         ids=['value', 'argparse', 'usage', 'command'])
def test_bad_arguments_give_one_line_and_exit_2(args, tmp_path):
    proc = subprocess.run(BASE + [str(a) for a in args], capture_output=True, text=True,
                          timeout=60, cwd=tmp_path)
    check_one_line_exit_2(proc)
    assert not list(tmp_path.iterdir())  # nothing written


def test_every_bad_argument_list_in_one_process(tmp_path):
    # The whole list, each through cli.main() in a fresh child process, one run per list
    # entry; the child reports exit code and stderr of each, or the traceback if one escaped.
    script = textwrap.dedent("""
        import contextlib, io, json, sys, traceback
        from ascurve_ros.cli import main as cli
        results = []
        for argv in json.loads(sys.argv[1]):
            out, err = io.StringIO(), io.StringIO()
            try:
                with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
                    rc = cli.main(argv)
            except BaseException:
                rc, err = -1, io.StringIO(traceback.format_exc())
            results.append([rc, out.getvalue(), err.getvalue()])
        print(json.dumps(results))
    """)
    argvs = [[str(a) for a in args] for args in BAD]
    proc = subprocess.run([sys.executable, '-c', script, json.dumps(argvs)],
                          capture_output=True, text=True, timeout=120, cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    for argv, (rc, out, err) in zip(argvs, json.loads(proc.stdout)):
        check_one_line_exit_2(subprocess.CompletedProcess(argv, rc, out, err))
    assert not list(tmp_path.iterdir())


def test_unwritable_png_is_one_line(tmp_path):
    proc = ascurve('map', '--fn-tau', 1.587, '--resolution', 20, '--png',
                   tmp_path / 'missing' / 'map.png')
    assert proc.returncode == 1
    assert len(proc.stderr.splitlines()) == 1 and 'Traceback' not in proc.stderr


def test_command_table_extension_and_missing_module(tmp_path):
    # A command is a module with an add/run pair listed in COMMANDS; a listed module that is
    # not installed fails only when invoked, in one line.
    (tmp_path / 'extra_cmd.py').write_text(textwrap.dedent("""
        def add(parser):
            parser.add_argument('--name', required=True)

        def run(args):
            print('hello ' + args.name)
            return 3
    """))
    script = textwrap.dedent("""
        import sys
        from ascurve_ros.cli import main as cli
        cli.COMMANDS.append(cli.Command('hello', 'greet', 'extra_cmd', 'add', 'run'))
        cli.COMMANDS.append(cli.Command('ghost', 'missing', 'no_such_module_xyz', 'a', 'r'))
        sys.exit(cli.main(sys.argv[1:]))
    """)
    env = {'PYTHONPATH': str(tmp_path), 'PATH': '/usr/bin:/bin'}

    def run(*args):
        return subprocess.run([sys.executable, '-c', script, *args], capture_output=True,
                              text=True, timeout=60, env=env)

    ok = run('hello', '--name', 'beam')
    assert (ok.returncode, ok.stdout.strip()) == (3, 'hello beam'), ok.stderr
    other = run('tune', '--fn', '15.87', *PAPER, '--json')  # unaffected by the broken entry
    assert other.returncode == 0 and json.loads(other.stdout)['m'] == 2
    ghost = run('ghost')
    assert ghost.returncode == 1 and ghost.stdout == ''
    assert ghost.stderr.splitlines() == [
        "ascurve: error: ghost is not available (No module named 'no_such_module_xyz')"]
    usage = run('hello')
    assert usage.returncode == 2
    assert usage.stderr.strip() == ('ascurve: error: the following arguments are required: '
                                    '--name')


def test_python_m_runs_the_console_script():
    # The console script's module run with python -m is the same command.
    args = ['residual', '--beta', '0.5', '--gamma', '1.26', '--fn-tau', '1.587', '--json']
    proc = subprocess.run([sys.executable, '-m', 'ascurve_ros.cli.entry', *args],
                          capture_output=True, text=True, timeout=60)
    assert proc.returncode == 0, proc.stderr
    assert json.loads(proc.stdout) == ascurve_json(*args[:-1])


def test_prepare_loads_the_kernels_of_this_install():
    # scripts/setup compiled them, so here they only load (a compile is about 20 s).
    import ascurve_ros.core.kernels as kernels
    proc = ascurve('prepare', '--json', timeout=240)
    assert proc.returncode == 0, proc.stderr
    got = json.loads(proc.stdout)
    assert got['source'] == kernels.__file__ and 0.0 < got['seconds'] < 240.0
    text = ascurve('prepare', timeout=240)
    assert text.returncode == 0, text.stderr
    assert re.fullmatch(r'compiled kernels of the robust tuner ready in [0-9.]+ s \(%s\)\n'
                        % re.escape(kernels.__file__), text.stdout), text.stdout


def test_closed_pipe_is_not_an_error_message():
    # `ascurve ... | head -0`: the reader is gone before the command writes anything.
    proc = subprocess.Popen(BASE + ['sensitivity', '--fn-tau', '1.587'],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    proc.stdout.close()
    err = proc.stderr.read().decode()
    proc.wait(timeout=60)
    proc.stderr.close()
    assert 'Traceback' not in err and 'Broken pipe' not in err, err


def test_ctrl_c_during_the_imports_is_one_line_and_exit_130(tmp_path):
    # Ctrl-C just after typing the command: it is still importing numpy and scipy.  Python's
    # default handler printed a KeyboardInterrupt traceback from inside an import.  The
    # command computes for seconds after its imports (a fine map), so it cannot have ended
    # before the signal, which lands in the imports or soon after them: both must end so.
    from ros_harness import wait_until_importing_numpy
    # As from a terminal: SIGINT at its default.  A suite started in the background inherits
    # it ignored, and Python then keeps ignoring it (as a background job should).
    proc = subprocess.Popen(BASE + ['map', '--fn-tau', '1.587', '--resolution', '3000',
                                    '--png', str(tmp_path / 'map.png')],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    try:
        assert wait_until_importing_numpy(proc), 'the command never imported numpy'
        proc.send_signal(signal.SIGINT)
        out, err = proc.communicate(timeout=60)
    finally:
        proc.kill()
    assert (proc.returncode, out, err) == (130, '', 'ascurve: interrupted\n')


@pytest.mark.parametrize('extra, named', BAD_MODES, ids=[n for _, n in BAD_MODES])
def test_bad_modes_name_the_value(extra, named):
    proc = ascurve('tune', *PAPER, '--mode', 'dual', '--distance', 0.27, *extra)
    check_one_line_exit_2(proc)
    assert named in proc.stderr


def test_tune_dual_and_robust_over_two_modes():
    args = ['--modes', '15.87,12.5', '--zetas', '0.015,0.01', '--band', 0.05, *PAPER,
            '--distance', 0.27, '--jmax', 28]
    dual = ascurve_json('tune', '--mode', 'dual', *args)
    assert dual['mode'] == 'dual' and dual['k'] >= 1 and dual['m'] >= 1
    assert dual['modes'] == [[15.87, 0.015, 0.05], [12.5, 0.01, 0.05]]
    # C2 on one mode, C1 on the other, exactly.
    c2 = [dual['gamma'] * f * 0.1 for f in (15.87, 12.5)]
    c1 = [dual['beta'] * dual['gamma'] * f * 0.1 for f in (15.87, 12.5)]
    assert min(abs(x - dual['m']) for x in c2) < 1e-9
    assert min(abs(x - dual['k']) for x in c1) < 1e-9
    robust = ascurve_json('tune', '--mode', 'robust', *args)
    assert robust['worst_settled_at_s'] <= dual['worst_settled_at_s'] + 1e-9
    assert dual['worst_settled_at_s'] < dual['crater_worst_settled_at_s']


@pytest.mark.parametrize('args, message', [
    # Each was accepted and silently replaced or dropped.
    (['tune', '--fn', 15.87, *PAPER, '--beta', 0.3],
     '--mode crater sets beta itself: --beta is only for --mode chasm and manual'),
    (['tune', '--fn', 15.87, *PAPER, '--mode', 'chasm', '--gamma', 2],
     '--mode chasm sets gamma itself: --gamma is only for --mode manual'),
    (['plan', '--distance', 0.27, '--fn', 15.87, *PAPER, '--beta', 0.3, '--gamma', 2],
     '--mode crater sets beta and gamma itself: --beta is only for --mode chasm and manual, '
     '--gamma is only for --mode manual'),
    (['tune', '--fn', 15.87, *PAPER, '--jmax', 10, '--tol', 0.2],
     '--jmax, --tol apply to the move: give its --distance too (without it nothing uses '
     'them)'),
    (['tune', '--fn', 15.87, *PAPER, '--distance', 0.27, '--jmax', 10],
     '--mode crater (beta 0.5, gamma 1.26024) moves with jerk 28 m/s^3, above --jmax 10; '
     '--mode robust keeps the jerk limit'),
    (['tune', '--fn', 12, '--modes', '15.87,12.5', '--mode', 'robust', *PAPER, '--distance',
      0.27], '--mode robust tunes over --modes (first 15.87 Hz); --fn 12 would be ignored: '
     'leave it out'),
    (['tune', '--fn', 15.87, *PAPER, '--distance', 0.27, '--jmax', -1],
     '--jmax must be finite and >= 0 (0 = no limit), got -1.0'),
    (['tune', '--fn', 15.87, '--modes', '15.87,12.5', *PAPER],
     '--modes applies to the move: give its --distance too (without it nothing uses it)'),
    (['map', '--fn-tau', 1.587, '--png', 'x.png', '--gamma-range', 2, 1],
     '--gamma-range must be increasing, got 2.0 1.0'),
    (['plan', '--distance', 0.27, '--fn', 15.87, *PAPER, '--mode', 'robust'],
     "argument --mode: invalid choice: 'robust' (choose from 'chasm', 'crater', 'manual')"),
    (['tune', '--fn', 15.87, *PAPER, '--distance', 0.27, '--zetas', 0.01],
     "--zetas gives the damping ratio of each of --modes: without --modes, give the beam's "
     'with --zeta'),
])
def test_options_a_command_would_not_use_are_refused(args, message):
    proc = ascurve(*args)
    check_one_line_exit_2(proc)
    assert proc.stderr == 'ascurve: error: %s\n' % message


def test_options_that_do_apply_still_work():
    assert ascurve_json('tune', '--fn', 15.87, *PAPER, '--distance', 0.27,
                        '--jmax', 28)['mode'] == 'crater'
    # --jmax 0 is no jerk limit, as the server's jerk_max: the crater (56 m/s^3) is kept.
    free = ascurve_json('tune', '--fn', 15.87, *PAPER, '--distance', 0.27, '--jmax', 0)
    assert (free['mode'], free['beta'], free['jmax']) == ('crater', 0.5, None)
    assert ascurve('tune', '--fn', 15.87, *PAPER, '--distance', 0.27, '--jmax', 28.0,
                   '--mode', 'chasm', '--beta', 0.1).returncode == 2
    manual = ascurve_json('tune', '--fn', 15.87, *PAPER, '--mode', 'manual', '--beta', 0.6,
                          '--gamma', 1.3)
    assert (manual['beta'], manual['gamma']) == (0.6, 1.3)
    # The crater on the second of two modes, judged over both: --fn and --modes together.
    crater = ascurve_json('tune', '--fn', 12.5, '--modes', '15.87,12.5', *PAPER,
                          '--distance', 0.27)
    assert crater['gamma'] == pytest.approx(2 / 1.25, rel=1e-12)
    assert crater['modes'] == [[15.87, 0.015, 0.1], [12.5, 0.015, 0.1]]
