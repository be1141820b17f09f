"""``ascurve demo`` runs a case again when its move came back incomplete, at most twice."""

from types import SimpleNamespace

from ascurve_ros.cli.demo import complete_move, DemoError, DISTANCE, MOVE_RETRIES
from ascurve_ros.nodes.runtime import key_values
from diagnostic_msgs.msg import DiagnosticStatus
import pytest

INCOMPLETE = 'incomplete: gap of 0.231 s in the tip samples'


class FakeMoves:
    """``move(target)`` answering with incomplete reports first, then complete ones."""

    def __init__(self, incomplete):
        self.incomplete = incomplete
        self.targets = []

    def __call__(self, target):
        self.targets.append(target)
        move_id = len(self.targets)
        if move_id <= self.incomplete:
            values = {'move_id': move_id, 'complete': False, 'reason': INCOMPLETE}
            report = DiagnosticStatus(level=DiagnosticStatus.WARN, message=INCOMPLETE,
                                      values=key_values(values))
        else:
            values = {'move_id': move_id, 'complete': True, 'settling_time_s': 0.45,
                      'settled_at_s': 2.55, 'settled': True}
            report = DiagnosticStatus(level=DiagnosticStatus.OK, message='settled',
                                      values=key_values(values))
        return SimpleNamespace(move_id=move_id), report


@pytest.mark.parametrize('incomplete', [0, 1, 2])
def test_an_incomplete_move_is_run_again_and_says_why(incomplete):
    moves, lines = FakeMoves(incomplete), []
    plan, report, rv, target = complete_move(moves, DISTANCE, 'crater, true fn 14.28 Hz',
                                             lines.append)
    assert plan.move_id == incomplete + 1 and rv.complete is True and rv.settled_at_s == 2.55
    # Each attempt goes back to where the one before started; the next move goes on from there.
    assert moves.targets == [DISTANCE, 0.0, DISTANCE][:incomplete + 1]
    assert target == (0.0 if moves.targets[-1] == DISTANCE else DISTANCE)
    assert len(lines) == incomplete
    for k, line in enumerate(lines):
        assert line == ('move %d (crater, true fn 14.28 Hz) came back incomplete: %s; running '
                        'the case again (retry %d of 2)' % (k + 1, INCOMPLETE, k + 1))


def test_a_move_still_incomplete_after_two_retries_fails_with_the_reason():
    moves, lines = FakeMoves(MOVE_RETRIES + 1), []
    with pytest.raises(DemoError, match='move 3 \\(S-curve\\) incomplete: %s \\(the case was '
                       'run 3 times\\)' % INCOMPLETE):
        complete_move(moves, 0.0, 'S-curve', lines.append)
    assert len(moves.targets) == 3 and len(lines) == 2
