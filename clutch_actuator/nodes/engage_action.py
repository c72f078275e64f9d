# SPDX-FileCopyrightText: 2026 clutch_actuator contributors
# SPDX-License-Identifier: Apache-2.0
"""
The supervisor's ``Engage`` action: a LAUNCH as a ROS 2 action goal, on the topic's path.

The supervisor node serves ``engage`` (``clutch_actuator_interfaces/action/Engage``)
beside ``engagement_command``. One mechanism, not two: a goal is a LAUNCH with the
goal's target torque and engage time handed to the node's command path (the
path of an ``EngagementCommand`` stamped now: the same checks, the same state
machine, the same ``engagement_status`` answer); this module only keeps the
goal's books from the statuses that path computes.

* **Accepted or rejected** at once, by the supervisor's own checks: a goal whose
  LAUNCH the supervisor refuses (target torque above the capacity, engage time
  out of range, a non-finite value, a FAULT latched, a second writer on the
  graph) is rejected. ROS 2's goal response carries no reason: the reason is
  the ``detail`` of the ``engagement_status`` that answers it (``command_accepted``
  false, ``command_count`` one up), and the supervisor logs it.
* **Feedback** rides on ``engagement_status``: with each status published (on
  change and at ``status_rate``) the active goal gets its state, slip speed,
  torque estimate, position error and the time since its acceptance.
* **Result**: SUCCEEDED once ENGAGED; ABORTED on a FAULT (the fault's detail),
  or when the engagement ends otherwise. The result has the final state, the
  kiss time (the first status with the kiss point detected) and the lock-up time
  (:attr:`Supervisor.sync_since`, the start of the synchronization: what the
  analysis finds in a recording), both from the goal's acceptance and NaN when
  not reached, and the reason.
* **Cancel** releases the clutch: a DISENGAGE through the same command path;
  the goal stays CANCELING while the release runs and ends CANCELED at
  DISENGAGED (ABORTED if a FAULT comes first).
* **A goal while another runs** is handled as the topic handles a LAUNCH while
  engaging: the newer command wins. The new goal is accepted (its LAUNCH
  re-targets the engagement) and the previous one ends ABORTED, "replaced by a
  newer Engage goal"; a new goal that is rejected changes nothing, and the
  previous one runs on. Likewise a command on ``engagement_command`` that changes
  the engagement (DISENGAGE, HOLD, LAUNCH) ends the active goal ABORTED,
  "replaced by ... on engagement_command"; one that changes nothing (a RESET
  with no fault latched, a rejected command) leaves it running.
* A supervisor that shuts down ends its active goal ABORTED.

:class:`GoalBook` is the bookkeeping without ROS; :class:`EngageActionServer`
the rclpy adapter around it.
"""

from dataclasses import dataclass
import math

from clutch_actuator.core.supervisor import Command, State
from clutch_actuator_interfaces.action import Engage
from rclpy.action import ActionServer, CancelResponse, GoalResponse
from rclpy.task import Future

SUCCEEDED, ABORTED, CANCELED = 'SUCCEEDED', 'ABORTED', 'CANCELED'

#: States an accepted goal's engagement passes through before it ends.
RUNNING_STATES = (State.APPROACH, State.SLIPPING)

COMMAND_NAMES = {code: code.name for code in Command}


@dataclass(frozen=True)
class Outcome:
    """How a goal ended: SUCCEEDED, ABORTED or CANCELED, the status then, and why."""

    kind: str
    status: object          # core Status at the end
    reason: str
    kiss_time: float        # from the acceptance [s]; NaN: not detected during the goal
    sync_time: float        # from the acceptance [s]; NaN: never synchronized


class GoalBook:
    """
    One accepted goal, followed through the supervisor's statuses; no ROS.

    Feed every status the supervisor computes (every sample, not only those
    published) to :meth:`update`; it returns the :class:`Outcome` once the goal
    has ended (and None before). :meth:`replace` and :meth:`shut_down` end it from
    outside; :meth:`cancel` marks it canceling.
    """

    def __init__(self, t_accept, kiss_known=False):
        """
        Start the books at the goal's acceptance.

        :param t_accept: supervisor time the goal's LAUNCH was carried out at [s]
        :param kiss_known: the kiss point was detected already (a re-target in
            contact): no kiss time for this goal
        """
        self.t_accept = float(t_accept)
        self.kiss_known = bool(kiss_known)
        self.kiss_time = math.nan
        self.canceling = False
        self.outcome = None

    @property
    def active(self):
        """Return True until the goal has ended."""
        return self.outcome is None

    def elapsed(self, t):
        """Return the time since the acceptance [s]."""
        return t - self.t_accept

    def update(self, status, t, sync_since=None):
        """
        Take one status of the supervisor; return the Outcome if the goal ends with it.

        :param status: core :class:`~clutch_actuator.core.supervisor.Status`
        :param t: its time [s]
        :param sync_since: :attr:`Supervisor.sync_since` at that status
        """
        if self.outcome is not None:
            return None
        if status.kiss_point_detected and not self.kiss_known and math.isnan(self.kiss_time):
            self.kiss_time = self.elapsed(t)
        state = status.state
        if state == State.FAULT:
            return self._end(ABORTED, status, status.detail)
        if self.canceling:
            if state == State.DISENGAGED:
                return self._end(CANCELED, status, 'canceled: the clutch is released '
                                                   '(DISENGAGED)')
            if state != State.RELEASING:
                return self._end(ABORTED, status, f'canceled, then {state.name}: '
                                                  f'{status.detail}')
            return None
        if state == State.ENGAGED:
            sync = self.elapsed(sync_since) if sync_since is not None else math.nan
            return self._end(SUCCEEDED, status, status.detail, sync)
        if state not in RUNNING_STATES:
            return self._end(ABORTED, status, f'{state.name}: {status.detail}')
        return None

    def cancel(self):
        """Mark the goal canceling (its release is under way)."""
        self.canceling = True

    def replace(self, status, why):
        """End the goal ABORTED because another command replaced it; return the Outcome."""
        return self._end(ABORTED, status, why) if self.outcome is None else None

    def shut_down(self, status, why='the supervisor shut down'):
        """End the goal ABORTED because the supervisor stops; return the Outcome."""
        return self._end(ABORTED, status, why) if self.outcome is None else None

    def _end(self, kind, status, reason, sync_time=math.nan):
        self.outcome = Outcome(kind, status, reason, self.kiss_time, sync_time)
        return self.outcome


def result_message(outcome):
    """
    Return the ``Engage.Result`` of an :class:`Outcome`.

    :param outcome: the goal's Outcome
    """
    s = outcome.status
    kiss = float(s.kiss_point_position)
    return Engage.Result(
        final_state=int(s.state), final_state_name=s.state_name,
        kiss_point_detected=bool(s.kiss_point_detected),
        kiss_point_position=kiss if s.kiss_point_detected and math.isfinite(kiss) else 0.0,
        kiss_time=float(outcome.kiss_time), sync_time=float(outcome.sync_time),
        slip_speed=float(s.slip_speed), clutch_torque_estimate=float(s.clutch_torque_estimate),
        fault_code=int(s.fault_code), reason=outcome.reason)


def feedback_message(status, elapsed):
    """
    Return the ``Engage.Feedback`` of a status.

    :param status: core Status
    :param elapsed: time since the goal's acceptance [s]
    """
    return Engage.Feedback(state=int(status.state), state_name=status.state_name,
                           slip_speed=float(status.slip_speed),
                           clutch_torque_estimate=float(status.clutch_torque_estimate),
                           position_error=float(status.position_error), elapsed=float(elapsed))


class EngageActionServer:
    """
    The ``Engage`` action of a supervisor node: rclpy's ActionServer around :class:`GoalBook`.

    The node hands in its command path and tells this adapter what happens:

    * ``command(code, target_torque, engage_time, source)`` carries out one
      command as the topic's path does and returns ``(accepted, detail, t)``;
      ``source`` is ``'goal'`` or ``'cancel'`` (so the node does not take the
      goal's own commands for ones that replace it);
    * :meth:`on_command` after every command accepted from elsewhere;
    * :meth:`update` with every status computed, :meth:`feedback` with every
      status published;
    * :meth:`shutdown` on the way out, :meth:`destroy` with the node.
    """

    def __init__(self, node, name, command, guard=None):
        """
        Create the action server on ``node``.

        :param node: the supervisor's rclpy node
        :param name: action name, e.g. ``engage`` (resolved in the node's namespace)
        :param command: the node's command path, see the class docstring
        :param guard: ``guard(callback, where, fallback)`` wrapping a callback (the
            node's :meth:`GuardedNode.guarded`); None: unwrapped
        """
        self.node = node
        self.command = command
        wrap = guard or (lambda callback, where, fallback=None: callback)
        self.book = None            # GoalBook of the active goal (None: no goal active)
        self.handle = None          # its ServerGoalHandle (None until accepted)
        self.last_status = None
        self._books = {}            # goal id (bytes) -> (GoalBook, Future of the Result)
        self._accepted = None       # (GoalBook, Future) of the goal just accepted
        self._in_goal_command = False
        self.goals_accepted = self.goals_rejected = 0
        self.server = ActionServer(
            node, Engage, name, execute_callback=self._execute,
            goal_callback=wrap(self._on_goal, f'action {name} goal',
                               lambda goal: GoalResponse.REJECT),
            handle_accepted_callback=wrap(self._on_accepted, f'action {name} accepted'),
            cancel_callback=wrap(self._on_cancel, f'action {name} cancel',
                                 lambda handle: CancelResponse.REJECT))

    # --- rclpy's callbacks -------------------------------------------------------

    def _on_goal(self, goal):
        previous = self.book
        # While the new goal's LAUNCH runs, the statuses it gives are not the previous
        # goal's to judge (a LAUNCH while its release runs would read as its end).
        self._in_goal_command = True
        try:
            ok, _, t = self.command(Command.LAUNCH, goal.target_torque, goal.engage_time,
                                    'goal')
        finally:
            self._in_goal_command = False
        if not ok:
            self.goals_rejected += 1
            return GoalResponse.REJECT
        self.goals_accepted += 1
        if previous is not None and previous.active:
            self._finish(previous, self._handle_of(previous),
                         previous.replace(self.last_status, 'replaced by a newer Engage goal'))
        status = self.last_status
        book = GoalBook(t, kiss_known=status is not None and status.kiss_point_detected)
        self._accepted = (book, Future())
        self.book, self.handle = book, None
        return GoalResponse.ACCEPT

    def _on_accepted(self, handle):
        book, future = self._accepted
        self._accepted = None
        self._books[bytes(handle.goal_id.uuid)] = (book, future)
        if self.book is book:
            self.handle = handle
        handle.execute()
        if book.outcome is not None:        # ended before its handle existed
            self._finish(book, handle, book.outcome)

    async def _execute(self, handle):
        key = bytes(handle.goal_id.uuid)
        _, future = self._books[key]
        try:
            return await future
        finally:
            del self._books[key]

    def _on_cancel(self, handle):
        entry = self._books.get(bytes(handle.goal_id.uuid))
        if entry is None or not entry[0].active or entry[0].canceling:
            return CancelResponse.REJECT
        book = entry[0]
        book.cancel()
        ok, _, _ = self.command(Command.DISENGAGE, 0.0, 0.0, 'cancel')
        if not ok:
            book.canceling = False
            return CancelResponse.REJECT
        return CancelResponse.ACCEPT

    # --- what the node tells ---------------------------------------------------

    def on_command(self, code, changed):
        """
        Take a command the node accepted from elsewhere (``engagement_command``).

        :param code: its Command
        :param changed: whether it changed the engagement (neither KEEP nor FORGET in
            TRANSITIONS: FORGET clears the learnt state, not the engagement)
        """
        book = self.book
        if changed and book is not None and book.active:
            name = COMMAND_NAMES.get(Command(code), str(code))
            self._finish(book, self.handle,
                         book.replace(self.last_status,
                                      f'replaced by a {name} on engagement_command'))

    def update(self, status, t, sync_since=None):
        """
        Take a status the supervisor computed (every sample); end the goal if it is done.

        :param status: core Status
        :param t: its time [s]
        :param sync_since: :attr:`Supervisor.sync_since`
        """
        self.last_status = status
        book = self.book
        if book is not None and book.active and not self._in_goal_command:
            outcome = book.update(status, t, sync_since)
            if outcome is not None:
                self._finish(book, self.handle, outcome)

    def feedback(self, status, t):
        """Publish the feedback of a published status to the active goal."""
        book, handle = self.book, self.handle
        if book is not None and book.active and handle is not None and handle.is_active:
            # In real time the status right after the acceptance has the last sample's
            # time, a little before it.
            handle.publish_feedback(feedback_message(status, max(0.0, book.elapsed(t))))

    def shutdown(self, why='the supervisor shut down'):
        """End the active goal ABORTED (the node is stopping)."""
        book = self.book
        if book is not None and book.active and self.last_status is not None:
            self._finish(book, self.handle, book.shut_down(self.last_status, why))

    def destroy(self):
        """Destroy the action server."""
        self.server.destroy()

    # --- helpers --------------------------------------------------------------

    def _handle_of(self, book):
        return self.handle if book is self.book else None

    def _finish(self, book, handle, outcome):
        """Put the outcome on the goal's handle and hand its result to the execute callback."""
        if outcome is None or handle is None:
            return                          # no handle yet: _on_accepted finishes it
        entry = self._books.get(bytes(handle.goal_id.uuid))
        if handle.is_active:
            kind = outcome.kind
            if kind == CANCELED and not handle.is_cancel_requested:
                kind = ABORTED
            {SUCCEEDED: handle.succeed, ABORTED: handle.abort, CANCELED: handle.canceled}[kind]()
        if entry is not None and not entry[1].done():
            entry[1].set_result(result_message(outcome))
        if book is self.book:
            self.book, self.handle = None, None

    def diagnostic_values(self):
        """Return the action's figures for ``/diagnostics``."""
        active = self.book is not None and self.book.active
        return {'engage_goal_active': active, 'engage_goals_accepted': self.goals_accepted,
                'engage_goals_rejected': self.goals_rejected}


__all__ = ['ABORTED', 'CANCELED', 'EngageActionServer', 'feedback_message', 'GoalBook',
           'Outcome', 'result_message', 'RUNNING_STATES', 'SUCCEEDED']
