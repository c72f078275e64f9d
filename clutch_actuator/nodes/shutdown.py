# SPDX-FileCopyrightText: 2026 clutch_actuator contributors
# SPDX-License-Identifier: Apache-2.0
"""
SIGINT and SIGTERM as a stop future, and a bound on the shutdown that follows.

:class:`StopSignals` (used by :func:`clutch_actuator.nodes.common.run_nodes`),
:func:`stop_future_on_signals` for loops of their own, and the shutdown
deadline (:func:`shutdown_timeout`, :data:`SHUTDOWN_TIMEOUT_ENV`).
"""

import faulthandler
import math
import os
import signal
import sys
import threading

from rclpy.task import Future


# A second SIGINT or SIGTERM during the shutdown exits with 128 + its number, the
# status a shell reports for a process the signal killed (130, 143).
EXIT_SHUTDOWN_TIMEOUT = 124          # the shutdown deadline passed (as GNU timeout exits)
DEFAULT_SHUTDOWN_TIMEOUT = 3.0       # [s] from the first signal to the forced exit
SHUTDOWN_TIMEOUT_ENV = 'CLUTCH_ACTUATOR_SHUTDOWN_TIMEOUT'
# faulthandler's watchdog, a C thread, ends the process this long after the deadline
# when Python cannot run at all (the GIL held by a C call that never returns).
BACKSTOP_DELAY = 1.0


def shutdown_timeout(value=None):
    """
    Return the shutdown deadline [s]: ``value``, else the environment's, else 3 s.

    The environment variable is :data:`SHUTDOWN_TIMEOUT_ENV`
    (``CLUTCH_ACTUATOR_SHUTDOWN_TIMEOUT``); empty counts as unset.

    :param value: seconds, or None
    :raises ValueError: the value is not a finite number of seconds > 0
    """
    what = f'shutdown timeout {value!r}'
    if value is None:
        text = os.environ.get(SHUTDOWN_TIMEOUT_ENV, '').strip()
        if not text:
            return DEFAULT_SHUTDOWN_TIMEOUT
        what = f'{SHUTDOWN_TIMEOUT_ENV}={text!r}'
        try:
            value = float(text)
        except ValueError:
            value = None
    if isinstance(value, bool) or not isinstance(value, (int, float)) or \
            not math.isfinite(value) or value <= 0.0:
        raise ValueError(f'{what}: expected a number of seconds > 0')
    return float(value)


class StopSignals:
    """
    SIGINT and SIGTERM as a stop future, and a bound on the shutdown that follows.

    The signals are watched by a thread of this class through Python's wakeup
    file descriptor (:func:`signal.set_wakeup_fd`), which the interpreter's C
    signal handler writes even while the main thread is stuck in C code, so
    the reaction does not wait for the main thread to run Python again. The
    Python-level handler does nothing; it only has to be there.

    * The first signal completes :attr:`future` (the main loop then stops) and,
      with a ``deadline``, arms it (:meth:`arm`).
    * With ``force_on_repeat``, a second signal ends the process at once:
      ``before_exit()``, one line ``<prog>: second SIGTERM during shutdown:
      exiting now (code 143); <status()>`` on stderr, ``os._exit(128 + signum)``.
    * When the armed deadline passes the same, with code
      :data:`EXIT_SHUTDOWN_TIMEOUT`; :data:`BACKSTOP_DELAY` s later
      ``faulthandler`` ends the process from a C thread (tracebacks of every
      thread on stderr, code 1), for a C call that holds the GIL and never
      returns, in which case no Python thread can run: then a second signal
      too waits for that backstop.

    :meth:`close` cancels the deadline and restores the previous handlers and
    wakeup descriptor; nothing is forced after it.
    """

    def __init__(self, signals=(signal.SIGINT, signal.SIGTERM), deadline=None,
                 force_on_repeat=False, prog=None, before_exit=None, status=None):
        """
        Prepare; :meth:`install` installs the handlers.

        :param signals: signal numbers
        :param deadline: seconds from the first signal (or :meth:`arm`) to the
            forced exit; None: no deadline
        :param force_on_repeat: a second signal forces the exit
        :param prog: program name in the message (default: ``sys.argv[0]``'s name)
        :param before_exit: callable run (by the forcing thread) just before a
            forced exit, e.g. to publish 0 V if that had not happened yet
        :param status: callable returning a short text for the message (what
            the shutdown was doing)
        """
        self.signals = tuple(int(s) for s in signals)
        self.deadline = deadline
        self.force_on_repeat = force_on_repeat
        self.prog = prog or os.path.basename(sys.argv[0] or '') or 'clutch_actuator'
        self.before_exit = before_exit
        self.status = status
        self.future = Future()
        self.previous = {}
        self.received = []              # names of the signals seen, in order
        self._lock = threading.Lock()
        self._closed = False
        self._forcing = False
        self._timer = None
        self._backstop = False
        self._pipe = None
        self._previous_fd = None
        self._watcher = None

    def install(self):
        """Install the handlers and start the watcher; does nothing outside the main thread."""
        if threading.current_thread() is not threading.main_thread():
            return self
        read_fd, write_fd = os.pipe()
        os.set_blocking(write_fd, False)
        self._pipe = (read_fd, write_fd)
        self._previous_fd = signal.set_wakeup_fd(write_fd, warn_on_full_buffer=False)
        for signum in self.signals:
            self.previous[signum] = signal.signal(signum, _ignore_signal)
        self._watcher = threading.Thread(target=self._watch, name='stop-signals', daemon=True)
        self._watcher.start()
        return self

    def _watch(self):
        read_fd = self._pipe[0]
        while True:
            try:
                data = os.read(read_fd, 64)
            except OSError:
                return
            if not data:
                return
            for signum in data:
                if signum == 0:                 # close() writes 0
                    return
                if signum in self.signals:
                    self._on_signal(signum)

    def _on_signal(self, signum):
        name = signal.Signals(signum).name
        self.received.append(name)
        if len(self.received) == 1:
            self.arm(name)
            # From a thread of its own: set_result runs the future's done callbacks
            # (an executor's wake-up), which may wait for a main thread that is stuck,
            # and this watcher must stay free for the next signal.
            threading.Thread(target=self.future.set_result, args=(name,), daemon=True).start()
        elif self.force_on_repeat:
            self.force(f'second {name} during shutdown', 128 + signum)

    def arm(self, cause='shutdown'):
        """
        Start the deadline now, unless it runs already or there is none.

        :param cause: what started the shutdown, for the message
        """
        with self._lock:
            if self.deadline is None or self._timer is not None or self._closed:
                return
            try:
                # To file descriptor 2, whatever sys.stderr is now (a capture, a wrapper).
                faulthandler.dump_traceback_later(self.deadline + BACKSTOP_DELAY, exit=True,
                                                  file=2)
                self._backstop = True
            except (OSError, ValueError) as err:     # the Python deadline still holds
                print(f'{self.prog}: warning: no shutdown backstop: {err}', file=sys.stderr)
            self._timer = threading.Timer(
                self.deadline, self.force,
                args=(f'shutdown not finished {self.deadline:g} s after {cause}',
                      EXIT_SHUTDOWN_TIMEOUT))
            self._timer.daemon = True
            self._timer.start()

    def force(self, reason, code):
        """
        End the process now: ``before_exit()``, one line on stderr, ``os._exit(code)``.

        Does nothing after :meth:`close` or while another thread forces already.

        :param reason: why, for the message
        :param code: exit code
        """
        with self._lock:
            if self._closed or self._forcing:
                return
            self._forcing = True
        if self.before_exit is not None:
            try:
                self.before_exit()
            except Exception as err:  # exiting anyway
                print(f'{self.prog}: error: before exit: {type(err).__name__}: {err}',
                      file=sys.stderr)
        detail = ''
        if self.status is not None:
            try:
                detail = f'; {self.status()}'
            except Exception:  # the message goes out anyway
                detail = ''
        try:
            sys.stderr.write(f'{self.prog}: {reason}: exiting now (code {code}){detail}\n')
            sys.stderr.flush()
            sys.stdout.flush()
        finally:
            os._exit(code)

    def close(self):
        """Cancel the deadline, restore the previous handlers and wakeup descriptor."""
        with self._lock:
            if self._closed:
                return
            self._closed = True
            if self._timer is not None:
                self._timer.cancel()
            if self._backstop:
                faulthandler.cancel_dump_traceback_later()
        if self._pipe is None:
            return
        for signum, handler in self.previous.items():
            signal.signal(signum, handler)
        signal.set_wakeup_fd(self._previous_fd if self._previous_fd is not None else -1)
        read_fd, write_fd = self._pipe
        try:
            os.write(write_fd, b'\0')
        except OSError:
            pass
        self._watcher.join(timeout=1.0)
        os.close(write_fd)
        os.close(read_fd)
        self._pipe = None


def _ignore_signal(signum, frame):
    """Python-level handler of :class:`StopSignals`: its watcher thread does the work."""


def stop_future_on_signals(signals=(signal.SIGINT, signal.SIGTERM)):
    """
    Return (future, previous handlers): the future is completed when one of ``signals`` arrives.

    A :class:`StopSignals` without deadline whose repeated signals change
    nothing; it stays installed for the life of the process (or until the
    caller restores the previous handlers). The future is completed by the
    watcher thread, never by a handler in the main thread: Python runs a
    handler there between two bytecodes, possibly while that thread holds the
    lock of an rclpy Future (``add_done_callback``), which a ``set_result`` in
    the handler itself would wait for forever.

    :param signals: signal numbers; only installed from the main thread
    :return: (rclpy Future, dict signum -> previous handler) to restore later
    """
    guard = StopSignals(signals).install()
    return guard.future, guard.previous


__all__ = ['BACKSTOP_DELAY', 'DEFAULT_SHUTDOWN_TIMEOUT', 'EXIT_SHUTDOWN_TIMEOUT',
           'SHUTDOWN_TIMEOUT_ENV', 'shutdown_timeout', 'StopSignals', 'stop_future_on_signals']
