"""
The design commands of ``ascurve``: tune, plan, residual, sensitivity (Fig. 9), map (Fig. 5).

Each ``add_*_arguments(parser)`` declares a command's options and ``run_*(args)`` prints its
result (human-readable, or one JSON document with ``--json``) and returns the exit code 0; bad
values raise ``AscurveValueError`` or :class:`~ascurve_ros.cli.main.UsageError`, which
:func:`ascurve_ros.cli.main.main` reports in one line with exit code 2.
"""

import math

from ascurve_ros.core.tuning import SEARCHES
from ascurve_ros.core.validation import AscurveValueError

from .main import UsageError
from .output import emit, fmt, markdown_table, text_table

#: Most C1 curves or C2 lines ``ascurve map`` draws; denser ones would fill the picture.
MAX_CONDITION_LINES = 60

#: Relative tolerance used to name a (beta, gamma) pair a crater or a chasm in tables and plots
#: (typed values such as gamma = 1.26 meet C2 at fn tau_m = 1.587 only to 0.02 %).
LABEL_TOL = 1e-3


def profile_label(beta, gamma, fn_tau, tol=LABEL_TOL):
    """
    Name a (beta, gamma) pair: trapezoid / S-curve / AS-curve, and crater / chasm on the model.

    Parameters
    ----------
    beta, gamma : float
        Profile shape.
    fn_tau : float
        Model natural frequency times ``tau_m``.
    tol : float
        Relative tolerance of the free-vibration conditions.

    Returns
    -------
    str
        E.g. ``'AS-curve crater (k=1, m=2)'``, ``'S-curve'``, ``'trapezoid chasm (m=2)'``.

    """
    from ascurve_ros.core.tuning import free_vibration_conditions
    if beta == 0.0 and gamma == 1.0:
        kind = 'trapezoid'
    elif gamma == 1.0:
        kind = 'S-curve'
    else:
        kind = 'AS-curve'
    cond = free_vibration_conditions(beta, gamma, fn_tau, tol=tol)
    if cond['c1'] and cond['c2']:
        return '%s crater (k=%d, m=%d)' % (kind, cond['k'], cond['m'])
    if cond['c1']:
        return '%s chasm (k=%d)' % (kind, cond['k'])
    if cond['c2']:
        return '%s chasm (m=%d)' % (kind, cond['m'])
    return kind


def _add_json(parser):
    """Add the ``--json`` flag every command has."""
    parser.add_argument('--json', action='store_true', help='print one JSON document')


def _add_limits(parser):
    """Add ``--vmax`` and ``--amax``."""
    parser.add_argument('--vmax', type=float, required=True, metavar='V',
                        help='velocity limit [m/s] (paper: 0.14)')
    parser.add_argument('--amax', type=float, required=True, metavar='A',
                        help='acceleration limit [m/s^2] (paper: 1.4)')


def _tuning_modes():
    """Return the names of the registered tuning modes."""
    from ascurve_ros.core.tuning import TUNERS
    return sorted(TUNERS)


def check_output(path):
    """
    Fail early, before any work, when a figure cannot be written where ``path`` says.

    Parameters
    ----------
    path : str
        The output file; its extension names the format (``.png``, ``.pdf``, ``.svg``, ...).

    Raises
    ------
    UsageError
        If it names a directory, or has no extension matplotlib writes (it would add
        ``.png`` and write another file than the one named).
    FileNotFoundError
        If its directory is missing.

    """
    import os
    from matplotlib.backend_bases import FigureCanvasBase
    if os.path.isdir(path):
        raise UsageError('--png %s is a directory: give a file name such as %s'
                         % (path, os.path.join(path, 'figure.png')))
    formats = FigureCanvasBase.get_supported_filetypes()
    extension = os.path.splitext(path)[1][1:].lower()
    if extension not in formats:
        raise UsageError('--png %r must end in a figure format: .%s'
                         % (path, ', .'.join(sorted(formats))))
    directory = os.path.dirname(os.path.abspath(path))
    if not os.path.isdir(directory):
        raise FileNotFoundError('cannot write %s: no directory %s' % (path, directory))


def add_tune_arguments(parser):
    """Declare the arguments of ``ascurve tune``."""
    parser.add_argument('--fn', type=float, metavar='HZ',
                        help='model natural frequency [Hz] (paper: 15.87; default: the first '
                        'of --modes)')
    _add_limits(parser)
    parser.add_argument('--mode', choices=_tuning_modes(), default='crater',
                        help='tuning mode (default: crater, paper S1-S3; robust: minimise the '
                        'worst settling instant over the frequency band of every mode, needs '
                        '--distance; dual: C2 on one of two --modes, C1 on the other)')
    parser.add_argument('--beta', type=float, metavar='B',
                        help='smoothness for chasm (default 0.75) and manual tuning')
    parser.add_argument('--gamma', type=float, metavar='G', help='asymmetry for manual tuning')
    parser.add_argument('--search', choices=SEARCHES,
                        help='search of --mode robust (default fast; thorough goes on from '
                        'its result, scans the whole fine beta x gamma grid, not only its '
                        'edges, and walks down thin valleys in more directions, about 1.6 '
                        'times the time)')
    parser.add_argument('--a-star-tol', type=float, default=0.05, metavar='X',
                        help='a* tolerance of the insensitivity band (default 0.05)')
    move = parser.add_argument_group(
        'the move (needed by --mode robust; with any mode, adds the exact worst-case settling '
        'instant over the band)')
    move.add_argument('--distance', type=float, metavar='D', help='length of the move [m]')
    move.add_argument('--band', type=float, metavar='B',
                      help='relative half-width of the uncertainty of fn (default 0.1 = +-10 %%)')
    move.add_argument('--zeta', type=float, metavar='Z',
                      help='damping ratio of the beam (default 0.015)')
    move.add_argument('--jmax', type=float, metavar='J',
                      help="jerk limit [m/s^3] (default, or 0: none, as the server's jerk_max)")
    move.add_argument('--tol', type=float, metavar='T',
                      help='settling tolerance on the tip acceleration [m/s^2] (default 0.1)')
    move.add_argument('--modes', metavar='F1,F2', help='model frequencies of several modes [Hz], '
                      'comma-separated (robust covers all, dual needs two); each gets --band')
    move.add_argument('--zetas', metavar='Z1,Z2',
                      help='damping ratio of each of --modes (default: --zeta for all)')
    _add_json(parser)


def _float_list(option, text):
    """Parse a comma-separated list of numbers, or say which item is not one."""
    items = [x.strip() for x in str(text).split(',')]
    if not any(items):
        raise AscurveValueError('%s must list at least one value, got an empty list' % option)
    out = []
    for x in items:
        try:
            out.append(float(x))
        except ValueError:
            raise AscurveValueError('%s must be comma-separated numbers, got %r' % (option, x)) \
                from None
    return out


def _modes(args):
    """Return the validated modes of ``--modes`` / ``--zetas`` / ``--band``."""
    from ascurve_ros.core.robust import check_modes
    freqs = _float_list('--modes', args.modes)
    zetas = _float_list('--zetas', args.zetas) if args.zetas else [args.zeta]
    if len(zetas) == 1:
        zetas = zetas * len(freqs)
    if len(zetas) != len(freqs):
        raise AscurveValueError('--zetas must give one damping ratio or one per mode (%d), got %d'
                                % (len(freqs), len(zetas)))
    return check_modes([(f, z, args.band) for f, z in zip(freqs, zetas)])


#: Defaults of the options of the move (given explicitly, they need --distance).
MOVE_DEFAULTS = {'band': 0.1, 'zeta': 0.015, 'tol': 0.1}
#: Which of --beta / --gamma each built-in tuning mode takes (the others set them itself; a
#: tuner registered by a user may take both).
SHAPE_OPTIONS = {'crater': (), 'chasm': ('beta',), 'manual': ('beta', 'gamma'), 'robust': (),
                 'dual': ()}


def check_shape_options(mode, args):
    """Refuse --beta / --gamma where ``mode`` sets them itself (they were silently replaced)."""
    takes = SHAPE_OPTIONS.get(mode, ('beta', 'gamma'))
    extra = [opt for opt in ('beta', 'gamma') if getattr(args, opt) is not None
             and opt not in takes]
    if extra:
        raise UsageError('--mode %s sets %s itself: %s' % (
            mode, ' and '.join(extra),
            ', '.join('--%s is only for --mode %s' % (o, ' and '.join(
                m for m, takes in SHAPE_OPTIONS.items() if o in takes)) for o in extra)))


def _move_options(args):
    """Refuse move options given without --distance; fill in the defaults of the others."""
    given = ['--' + name for name in ('band', 'zeta', 'jmax', 'tol', 'zetas')
             if getattr(args, name) is not None]
    if args.fn is not None and args.modes is not None:
        given.append('--modes')  # beside --fn, only the move's worst case uses them
    if args.zetas is not None and args.modes is None:
        raise UsageError('--zetas gives the damping ratio of each of --modes: without --modes, '
                         "give the beam's with --zeta")
    if args.distance is None and given:
        raise UsageError('%s %s to the move: give its --distance too (without it nothing '
                         'uses %s)' % (', '.join(given), 'applies' if len(given) == 1 else 'apply',
                                       'it' if len(given) == 1 else 'them'))
    for name, value in MOVE_DEFAULTS.items():
        if getattr(args, name) is None:
            setattr(args, name, value)
    if args.jmax is not None and not (math.isfinite(args.jmax) and args.jmax >= 0.0):
        raise AscurveValueError('--jmax must be finite and >= 0 (0 = no limit), got %r'
                                % args.jmax)
    if args.jmax == 0.0:
        args.jmax = None  # no jerk limit, as the server's jerk_max 0


def _check_jerk(t, args):
    """Refuse a crater, chasm or manual shape whose move exceeds --jmax (robust keeps it)."""
    from ascurve_ros.core.profile import plan_move
    prof = plan_move(0.0, args.distance, vmax=args.vmax, amax=args.amax, beta=t.beta,
                     gamma=t.gamma)
    jerk = max(prof.jerk_accel, prof.jerk_decel)
    if jerk > args.jmax * (1.0 + 1e-9):
        raise AscurveValueError('--mode %s (beta %.6g, gamma %.6g) moves with jerk %.6g m/s^3, '
                                'above --jmax %g; --mode robust keeps the jerk limit'
                                % (t.mode, t.beta, t.gamma, jerk, args.jmax))


def run_tune(args):
    """Tune beta and gamma and report the free-vibration conditions and eq. (12)."""
    import time

    from ascurve_ros.core import analysis, robust, tuning
    from ascurve_ros.core.profile import plan_move
    _move_options(args)
    check_shape_options(args.mode, args)
    modes = _modes(args) if args.modes is not None else None
    fn = args.fn if args.fn is not None else (modes[0].frequency_hz if modes else None)
    if fn is None:
        raise AscurveValueError('tune needs --fn or --modes (the model frequency)')
    if args.mode in ('robust', 'dual') and modes and fn != modes[0].frequency_hz:
        raise UsageError('--mode %s tunes over --modes (first %g Hz); --fn %g would be '
                         'ignored: leave it out' % (args.mode, modes[0].frequency_hz, fn))
    if args.mode == 'dual' and (modes is None or len(modes) != 2):
        raise AscurveValueError('--mode dual needs --modes F1,F2 (two mode frequencies)%s'
                                % ('' if modes is None else ', got %d: %s' % (
                                    len(modes), args.modes)))
    if args.search is not None and args.mode != 'robust':
        raise UsageError('--search is the search of --mode robust; --mode %s has none'
                         % args.mode)
    context = None
    if args.distance is not None:
        context = tuning.MoveContext(distance=args.distance, band=args.band,
                                     damping_ratio=args.zeta, jmax=args.jmax, tol=args.tol,
                                     modes=modes, search=args.search or 'fast')
    elif args.mode in ('robust', 'dual'):
        raise AscurveValueError('--mode %s needs --distance (the length of the move)'
                                % args.mode)
    if args.mode in ('robust', 'dual'):
        # Load the compiled kernels first (about a second), so that the tuning time is the
        # tuner's, as a node's goals see it once the node has started.
        robust.prepare()
    started = time.perf_counter()
    t = tuning.tune(args.mode, fn, args.vmax, args.amax, beta=args.beta, gamma=args.gamma,
                    context=context)
    elapsed = time.perf_counter() - started
    if args.jmax is not None and args.mode not in ('robust', 'dual'):
        _check_jerk(t, args)
    band = analysis.insensitivity(t.beta, t.gamma, t.fn_tau, tol=args.a_star_tol)
    data = dict(t.as_dict(), fn=fn, vmax=args.vmax, amax=args.amax,
                tau_m=tuning.tau_m(args.vmax, args.amax), tune_time_s=elapsed,
                insensitivity={'width': band.width, 'low': band.low, 'high': band.high,
                               'tol': band.tol})
    rows = [
        ('mode', t.mode), ('beta', t.beta), ('gamma', t.gamma),
        ('k (C1)', t.k), ('m (C2)', t.m), ('tau_m', data['tau_m'], 's'),
        ('fn tau_m', t.fn_tau), ('a* (eq. 12)', t.a_star),
        ('insensitivity', band.width, '(a* < %g for ratios %s .. %s)'
         % (band.tol, fmt(band.low), fmt(band.high)) if band.width > 0 else
         '(a* >= %g at the model frequency itself)' % band.tol),
    ]
    if context is not None:
        prof = plan_move(0.0, args.distance, vmax=args.vmax, amax=args.amax, beta=t.beta,
                         gamma=t.gamma)
        worst, worst_f = robust.worst_case(prof, fn, args.band, args.zeta, args.tol,
                                           modes=modes)
        data.update(distance=args.distance, band=args.band, zeta=args.zeta, jmax=args.jmax,
                    tol=args.tol, move_duration_s=prof.duration, worst_settled_at_s=worst,
                    worst_frequency_hz=worst_f,
                    modes=None if modes is None else [[m.frequency_hz, m.damping_ratio, m.band]
                                                      for m in modes])
        rows += [('move duration', prof.duration, 's'),
                 ('worst settled at', worst, 's from the start, over %s x (1 +- %g), at %s Hz'
                  % ('fn' if modes is None else 'each of ' + ', '.join(
                      fmt(m.frequency_hz) for m in modes) + ' Hz', args.band, fmt(worst_f)))]
        if t.mode in ('robust', 'dual'):
            if t.mode == 'robust':
                rows.append(('search', t.search))
            rows += [('crater worst', t.crater_worst_settled_at_s, 's (same move and band%s)'
                      % ('; it breaks --jmax, so it was not a candidate'
                         if t.crater_exceeds_jerk else '')),
                     ('fallback', t.fallback or 'none'),
                     ('tuning time', elapsed * 1e3, 'ms (%d candidates)' % t.candidates)]
    emit(args, data, text_table(rows))
    return 0


def add_plan_arguments(parser):
    """Declare the arguments of ``ascurve plan``."""
    parser.add_argument('--distance', type=float, required=True, metavar='D',
                        help='signed move distance [m] (paper: 0.27)')
    parser.add_argument('--start', type=float, default=0.0, metavar='P',
                        help='start position [m] (default 0)')
    _add_limits(parser)
    parser.add_argument('--beta', type=float, metavar='B', help='smoothness in [0, 1]')
    parser.add_argument('--gamma', type=float, metavar='G',
                        help='asymmetry in [1, 64] (below 1 the deceleration exceeds --amax)')
    parser.add_argument('--fn', type=float, metavar='HZ',
                        help='model natural frequency [Hz]: tune beta and gamma with --mode')
    parser.add_argument('--mode', choices=[m for m in _tuning_modes()
                                           if m not in ('robust', 'dual')],
                        help='tuning mode with --fn (default: crater; for robust or dual, '
                        'tune with `ascurve tune --mode robust --distance D ...` and plan its '
                        '--beta and --gamma)')
    _add_json(parser)


def run_plan(args):
    """Plan a move and report its segments, peaks and distance case."""
    from ascurve_ros.core import tuning
    from ascurve_ros.core.profile import plan_move
    t = None
    if args.fn is not None:
        check_shape_options(args.mode or 'crater', args)
        t = tuning.tune(args.mode or 'crater', args.fn, args.vmax, args.amax,
                        beta=args.beta, gamma=args.gamma)
        beta, gamma = t.beta, t.gamma
    elif args.mode is not None:
        raise UsageError('--mode needs --fn')
    elif args.beta is None or args.gamma is None:
        raise UsageError('give --beta and --gamma, or --fn (with --mode)')
    else:
        beta, gamma = args.beta, tuning.check_move_gamma(args.gamma, '--gamma')
    m = plan_move(args.start, args.start + args.distance, vmax=args.vmax, amax=args.amax,
                  beta=beta, gamma=gamma)
    data = m.summary()
    data['tuning'] = None if t is None else t.as_dict()
    rows = [('case', m.case), ('beta', m.beta), ('gamma', m.gamma)]
    if t is not None:
        rows.append(('tuning', '%s (k=%s, m=%s, fn tau_m=%s)'
                     % (t.mode, fmt(t.k), fmt(t.m), fmt(t.fn_tau))))
    rows += [(name, d, 's') for name, d in zip(data['segments'], m.durations)]
    rows += [('duration', m.duration, 's'), ('peak velocity', m.peak_velocity, 'm/s'),
             ('peak accel', m.peak_accel, 'm/s^2'), ('peak decel', m.peak_decel, 'm/s^2'),
             ('jerk accel', m.jerk_accel, 'm/s^3'), ('jerk decel', m.jerk_decel, 'm/s^3')]
    emit(args, data, text_table(rows))
    return 0


def add_residual_arguments(parser):
    """Declare the arguments of ``ascurve residual``."""
    parser.add_argument('--beta', type=float, required=True, metavar='B',
                        help='smoothness in [0, 1]')
    parser.add_argument('--gamma', type=float, required=True, metavar='G', help='asymmetry > 0')
    parser.add_argument('--fn-tau', type=float, required=True, metavar='X',
                        help='natural frequency times tau_m (paper: 1.587)')
    _add_json(parser)


def run_residual(args):
    """Report eq. (12) and the free-vibration conditions for one (beta, gamma)."""
    from ascurve_ros.core import tuning
    a = tuning.a_star(args.beta, args.gamma, args.fn_tau)
    # The conditions to the tolerance the label is named with, so that the two agree.
    cond = tuning.free_vibration_conditions(args.beta, args.gamma, args.fn_tau, tol=LABEL_TOL)
    data = {'beta': args.beta, 'gamma': args.gamma, 'fn_tau': args.fn_tau, 'a_star': a,
            'c1': cond['c1'], 'c2': cond['c2'], 'k': cond['k'], 'm': cond['m'],
            'condition_tolerance': LABEL_TOL,
            'label': profile_label(args.beta, args.gamma, args.fn_tau)}
    text = text_table([('a* (eq. 12)', a), ('profile', data['label']),
                       ('beta gamma fn tau_m', args.beta * args.gamma * args.fn_tau,
                        '(C1: integer k)'),
                       ('gamma fn tau_m', args.gamma * args.fn_tau, '(C2: integer m)')])
    emit(args, data, text)
    return 0


def add_sensitivity_arguments(parser):
    """Declare the arguments of ``ascurve sensitivity``."""
    parser.add_argument('--beta', type=float, action='append', metavar='B',
                        help='smoothness; repeat with --gamma to compare several profiles')
    parser.add_argument('--gamma', type=float, action='append', metavar='G',
                        help='asymmetry, one per --beta')
    parser.add_argument('--fn-tau', type=float, required=True, metavar='X',
                        help='model natural frequency times tau_m (paper: 1.587)')
    parser.add_argument('--tol', type=float, default=0.05,
                        help='a* tolerance of the insensitivity band (default 0.05)')
    parser.add_argument('--range', type=float, nargs=2, default=(0.7, 1.3),
                        metavar=('LO', 'HI'),
                        help='frequency-ratio span of the plot (default 0.7 1.3)')
    parser.add_argument('--png', metavar='FILE', help='write the sensitivity curves (Fig. 9)')
    _add_json(parser)
    parser.epilog = ('Without --beta/--gamma: crater and chasm (beta 0.75) tuned for --fn-tau, '
                     'the S-curve (0.5, 1) and the trapezoid (0, 1).')


def reference_profiles(fn_tau):
    """
    Return the paper's comparison set for a model ``fn tau_m``.

    Parameters
    ----------
    fn_tau : float
        Model natural frequency times ``tau_m``.

    Returns
    -------
    list of tuple
        ``(beta, gamma)`` of the crater and the chasm (beta 0.75) tuned by S1-S3, the S-curve
        (0.5, 1) and the trapezoid (0, 1).

    """
    from ascurve_ros.core import tuning
    crater = tuning.tune_crater(fn_tau, 1.0, 1.0)  # tau_m = 1: fn is fn_tau
    chasm = tuning.tune_chasm(fn_tau, 1.0, 1.0, beta=0.75)
    return [(crater.beta, crater.gamma), (chasm.beta, chasm.gamma), (0.5, 1.0), (0.0, 1.0)]


def run_sensitivity(args):
    """Report the insensitivity band of each profile and optionally plot Fig. 9."""
    from ascurve_ros.core import analysis, tuning
    from ascurve_ros.core.validation import check_positive
    betas, gammas = args.beta or [], args.gamma or []
    if len(betas) != len(gammas):
        raise UsageError('give --beta and --gamma the same number of times, got %d and %d'
                         % (len(betas), len(gammas)))
    fn_tau = check_positive('fn_tau', args.fn_tau)
    pairs = list(zip(betas, gammas)) or reference_profiles(fn_tau)
    lo = check_positive('range low', args.range[0])
    hi = check_positive('range high', args.range[1])
    if not lo < hi:
        raise UsageError('--range must be increasing, got %g %g' % (lo, hi))
    if args.png:
        check_output(args.png)
    rows, results, curves = [], [], []
    for beta, gamma in pairs:
        band = analysis.insensitivity(beta, gamma, fn_tau, tol=args.tol)
        a1 = tuning.a_star(beta, gamma, fn_tau)
        label = profile_label(beta, gamma, fn_tau)
        results.append({'label': label, 'beta': beta, 'gamma': gamma, 'a_star': a1,
                        'insensitivity': band.width, 'low': band.low, 'high': band.high})
        rows.append([label, beta, gamma, a1, band.width,
                     '-' if band.width == 0 else '%s .. %s' % (fmt(band.low), fmt(band.high))])
        if args.png:
            ratios, curve = analysis.sensitivity_curve(beta, gamma, fn_tau,
                                                       ratios=_linspace(lo, hi, 1201))
            curves.append((label, beta, gamma, ratios, curve, band))
    if args.png:
        from ascurve_ros.plots import figures as plots
        fig = plots.sensitivity_figure(
            [plots.SensitivityCurve('%s: beta %.3g, gamma %.3g' % (lab, b, g), r, c,
                                    band.low, band.high)
             for lab, b, g, r, c, band in curves],
            tol=args.tol, title='Sensitivity of a* to the natural frequency, fn tau_m = %g'
            % fn_tau)
        plots.save_figure(fig, args.png)
    data = {'fn_tau': fn_tau, 'tol': args.tol, 'profiles': results, 'png': args.png}
    text = ('Insensitivity (width of the frequency-ratio band around 1 with a* < %g), '
            'fn tau_m = %g\n\n' % (args.tol, fn_tau))
    text += markdown_table(['profile', 'beta', 'gamma', 'a* at model', 'insensitivity',
                            'band'], rows)
    if args.png:
        text += '\n\nwrote %s' % args.png
    emit(args, data, text)
    return 0


def _linspace(lo, hi, n):
    """Return ``n`` evenly spaced values from ``lo`` to ``hi`` (numpy imported on use)."""
    import numpy as np
    return np.linspace(lo, hi, n)


def add_map_arguments(parser):
    """Declare the arguments of ``ascurve map``."""
    parser.add_argument('--fn-tau', type=float, required=True, metavar='X',
                        help='natural frequency times tau_m (paper: 1.587)')
    parser.add_argument('--png', metavar='FILE', required=True, help='write the map here')
    parser.add_argument('--gamma-range', type=float, nargs=2, default=(0.5, 2.5),
                        metavar=('LO', 'HI'), help='gamma axis (default 0.5 2.5)')
    parser.add_argument('--beta-range', type=float, nargs=2, default=(0.0, 1.0),
                        metavar=('LO', 'HI'), help='beta axis (default 0 1)')
    parser.add_argument('--resolution', type=int, default=401, metavar='N',
                        help='grid points per axis (default 401)')
    parser.add_argument('--chasm-beta', type=float, default=0.75, metavar='B',
                        help='beta of the marked chasm (default 0.75, as in the paper)')
    _add_json(parser)


def run_map(args):
    """Draw the a* contour map with the crater and chasm of S1-S3 marked."""
    from ascurve_ros.core.validation import check_positive, check_range
    fn_tau = check_positive('fn_tau', args.fn_tau)
    if not 2 <= args.resolution <= 4000:
        raise UsageError('--resolution must be in [2, 4000], got %d' % args.resolution)
    g_lo, g_hi = (check_positive('gamma range', g) for g in args.gamma_range)
    b_lo, b_hi = (check_range('beta range', b, 0.0, 1.0) for b in args.beta_range)
    if not g_lo < g_hi:
        raise UsageError('--gamma-range must be increasing, got %r %r' % (g_lo, g_hi))
    if not b_lo < b_hi:
        raise UsageError('--beta-range must be increasing, got %r %r' % (b_lo, b_hi))
    check_output(args.png)
    import numpy as np

    from ascurve_ros.plots import figures as plots
    from ascurve_ros.core import analysis, tuning
    betas = np.linspace(b_lo, b_hi, args.resolution)
    gammas = np.linspace(g_lo, g_hi, args.resolution)
    grid = analysis.contour_map(fn_tau, betas, gammas)
    crater = tuning.tune_crater(fn_tau, 1.0, 1.0)  # tau_m = 1: fn is fn_tau
    chasm = tuning.tune_chasm(fn_tau, 1.0, 1.0, beta=args.chasm_beta)
    # Every crater in view: gamma = m / fn_tau (C2) and beta = k / m (C1), unless the
    # conditions are so dense that they would fill the picture (then neither is drawn).
    m_range = range(max(1, math.ceil(g_lo * fn_tau)), math.floor(g_hi * fn_tau) + 1)
    dense = len(m_range) > MAX_CONDITION_LINES or b_hi * g_hi * fn_tau > MAX_CONDITION_LINES
    others = []
    for m in ([] if dense else m_range):
        for k in range(max(1, math.ceil(b_lo * m)), math.floor(b_hi * m) + 1):
            if not (m == crater.m and k == crater.k):
                others.append({'beta': k / m, 'gamma': m / fn_tau, 'k': k, 'm': m})
    points = [plots.MapPoint('crater (%.3g, %.3g)' % (crater.beta, crater.gamma),
                             crater.beta, crater.gamma, 'crater'),
              plots.MapPoint('chasm (%.3g, %.3g)' % (chasm.beta, chasm.gamma),
                             chasm.beta, chasm.gamma, 'chasm')]
    points += [plots.MapPoint(None, p['beta'], p['gamma'], 'other') for p in others]
    fig = plots.contour_map_figure(betas, gammas, grid, fn_tau, points=points,
                                   conditions=not dense,
                                   title='a* over the gamma-beta plane, fn tau_m = %g' % fn_tau)
    plots.save_figure(fig, args.png)
    data = {'fn_tau': fn_tau, 'png': args.png,
            'beta_range': [b_lo, b_hi], 'gamma_range': [g_lo, g_hi],
            'resolution': args.resolution,
            'a_star_min': float(grid.min()), 'a_star_max': float(grid.max()),
            'crater': crater.as_dict(), 'chasm': chasm.as_dict(),
            'conditions_drawn': not dense, 'other_craters': None if dense else others}
    text = text_table([('crater', '(beta %s, gamma %s), a* %s'
                        % (fmt(crater.beta), fmt(crater.gamma), fmt(crater.a_star))),
                       ('chasm', '(beta %s, gamma %s), a* %s'
                        % (fmt(chasm.beta), fmt(chasm.gamma), fmt(chasm.a_star))),
                       ('other craters', 'too dense to mark' if dense else len(others)),
                       ('wrote', args.png)])
    emit(args, data, text)
    return 0
